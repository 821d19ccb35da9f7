"""Pictures of a scaled trajectory (``jaxscale scale … --plot OUT.png``, ``jaxscale plot OUT.npz``).

One figure, in the manner of the paper's Figs. 5–6: the path scalar's u̇, ü, u⃛ against the
bounds R±, S±, U± the estimator gave at each period, and every joint's q̇, q̈, q⃛, τ, τ̇
against its limits. The joint signals are drawn as their place in the limit band,
(x − mid)/half-width, so that −1 and +1 are the lower and the upper limit for every joint
and limit at once (a 7-DOF arm would otherwise need 35 panels).
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping

import numpy as np

PATH_LEVELS = (("du", "u̇", "R"), ("ddu", "ü", "S"), ("dddu", "u⃛", "U"))
JOINT_SIGNALS = (("dq", "qd", "q̇"), ("ddq", "qdd", "q̈"), ("dddq", "qddd", "q⃛"), ("tau", "tau", "τ"),
                 ("dtau", "taud", "τ̇"))


def _pyplot():
    try:
        import matplotlib
    except ImportError as err:
        raise ImportError("plot: needs matplotlib; install it with pip install 'jaxscale[plot]'") from err
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def band(x: np.ndarray, lim: np.ndarray) -> np.ndarray:
    """x as its place in the band [lo, hi] of each joint: −1 at lo, +1 at hi.

    Args:
      x: samples, shape (n, n_joints); lim: [lo, hi], shape (2, n_joints), finite.
    Returns:
      (x − (lo + hi)/2) / ((hi − lo)/2), shape (n, n_joints).
    """
    lo, hi = np.asarray(lim[0], float), np.asarray(lim[1], float)
    return (np.asarray(x, float) - (lo + hi) / 2) / ((hi - lo) / 2)


def plot_result(data: Mapping[str, np.ndarray], out: str | pathlib.Path, title: str | None = None) -> pathlib.Path:
    """Draw a scaled trajectory (the arrays of ``jaxscale scale``'s .npz) into a PNG.

    Args:
      data: the .npz's arrays: ``t``, ``u``, ``du``…``dddu``, the bounds ``du_min``…
        ``dddu_max``, ``dq``…``dddq``, ``tau``/``dtau`` with a robot, ``limit_<name>`` (lo and
        hi per joint) for each limit of the problem, ``joint_names``.
      out: the PNG file to write.
      title: the figure's title (default: none).
    Returns:
      the path written.
    """
    plt = _pyplot()
    t = np.asarray(data["t"])
    n = np.asarray(data["dq"]).shape[-1]
    names = [str(x) for x in data["joint_names"]] if "joint_names" in data else [f"joint {k}" for k in range(n)]
    signals = [(key, lim, lab) for key, lim, lab in JOINT_SIGNALS if key in data and f"limit_{lim}" in data]
    rows = 2 + (len(signals) + 1) // 2
    fig, ax = plt.subplots(rows, 2, figsize=(13, 2.6 * rows), sharex=True, squeeze=False)
    ax[0, 0].plot(t, data["u"], color="tab:blue", lw=1)
    ax[0, 0].set_ylabel("u")
    panels = [ax[0, 1], ax[1, 0], ax[1, 1]]
    for axis, (key, lab, sym) in zip(panels, PATH_LEVELS, strict=True):
        x = np.asarray(data[key])
        axis.plot(t, x, color="tab:blue", lw=1, label=lab)
        axis.plot(t, data[f"{key}_max"], ":", color="tab:red", lw=1, label=f"{sym}⁺")
        axis.plot(t, data[f"{key}_min"], ":", color="tab:green", lw=1, label=f"{sym}⁻")
        lo, hi = (min(float(np.min(x)), 0.0), max(float(np.max(x)), 0.0)) if x.size else (0.0, 1.0)
        pad = 0.25 * (hi - lo) + 1e-12
        axis.set_ylim(lo - pad, hi + pad)  # the signal's range: bounds far outside it would flatten it
        axis.set_ylabel(lab)
        axis.legend(fontsize=7, loc="upper right")
    colours = plt.get_cmap("tab10")
    free = []
    for i, (key, lim_key, lab) in enumerate(signals):
        axis = ax[2 + i // 2, i % 2]
        lim = np.asarray(data[f"limit_{lim_key}"], float)
        x = np.asarray(data[key], float)
        finite = np.all(np.isfinite(lim), axis=0)
        y = band(x, np.where(finite, lim, [[-1.0], [1.0]]))  # a joint without a limit is not drawn
        for k in range(n):
            if not finite[k]:
                free.append(f"{lab} of {names[k]}")
                continue
            axis.plot(t, y[:, k], lw=0.9, color=colours(k % 10), label=names[k])
        for y in (-1.0, 1.0):
            axis.axhline(y, color="k", ls="--", lw=0.8)
        axis.set_ylim(-1.25, 1.25)
        axis.set_ylabel(f"{lab} in its limits")
    if signals:
        ax[2, 0].legend(fontsize=7, loc="upper right", ncol=min(n, 4))
    if len(signals) % 2:
        ax[-1, 1].set_axis_off()
        ax[-2, 1].tick_params(labelbottom=True)
        ax[-2, 1].set_xlabel("t [s]")
    for axis in ax[-1]:
        axis.set_xlabel("t [s]")
    note = "joint signals: −1 = lower limit, +1 = upper limit"
    if free:
        note += f"; not drawn (no limit): {', '.join(free)}"
    fig.suptitle((f"{title}\n" if title else "") + note, fontsize=10)
    fig.tight_layout()
    out = pathlib.Path(out)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
