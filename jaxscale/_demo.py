"""The demo: the paper's RP path (41) and time law (42) under the kinematic limits of §V.

Three runs, side by side: the time law applied directly (no scaling), the online scaler
as in the paper (bounds at the current state), and the scaler with the velocity
look-ahead. Writes ``report.md`` and PNG figures into the output folder.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from . import _bounds
from ._path import rp_ellipse
from ._scaler import Scaler, scale
from ._timelaw import evaluate_time_law, paper_time_law

RP_KINEMATIC_LIMITS = _bounds.JointLimits(
    qd=_bounds.limit([-0.8, -0.8], [2.5, 2.5]),
    qdd=_bounds.limit([-8.0, -8.0], [10.0, 10.0]),
    qddd=_bounds.limit([-110.0, -110.0], [180.0, 180.0]),
)
DT = 1e-3
N_STEPS = 7000


def _unscaled(path, law, n):
    """q_d and its derivatives when u = u_d is applied directly (u_d stops at 2π)."""
    t = jnp.arange(n) * DT
    r = jax.vmap(lambda x: evaluate_time_law(law, x))(t)
    past = r.u >= path.u_end
    u = jnp.where(past, path.u_end, r.u)
    du, ddu = (jnp.where(past, 0.0, x) for x in (r.du, r.ddu))
    d = jax.vmap(path.derivatives)(u)
    dq = d.f1 * du[:, None]
    ddq = d.f2 * du[:, None] ** 2 + d.f1 * ddu[:, None]
    # u̇_d, ü_d jump: the jerk is a Dirac there; report third differences of the samples.
    q = np.asarray(d.f)
    return dict(t=np.asarray(t), u=np.asarray(u), dq=np.asarray(dq), ddq=np.asarray(ddq),
                dddq=np.diff(q, 3, axis=0) / DT**3)


def _violation(x, lim):
    lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
    return float(np.max(np.maximum(x - hi, lo - x) / (hi - lo)).clip(min=0.0))


def run(out: str, progress: Callable[[str], None] = print) -> pathlib.Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = pathlib.Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    path, law, lim = rp_ellipse(), paper_time_law(), RP_KINEMATIC_LIMITS
    f = jax.jit(scale, static_argnums=2)
    runs = {}
    progress("[1/3] time law (42) applied directly")
    runs["direct"] = _unscaled(path, law, N_STEPS)
    for i, (name, la) in enumerate((("scaled", 0), ("scaled + look-ahead", 16)), start=2):
        progress(f"[{i}/3] {name}: compiling and scanning {N_STEPS} steps")
        tr = f(Scaler(path, lim, dt=DT, lookahead_points=la), law, N_STEPS)
        s = jax.tree.map(np.asarray, tr.samples)
        runs[name] = dict(t=s.t, u=s.u, du=s.du, ddu=s.ddu, dddu=s.dddu, dq=s.dq, ddq=s.ddq, dddq=s.dddq,
                          bounds=s.bounds)

    rows = []
    for name, r in runs.items():
        t_end = float(r["t"][np.argmax(r["u"] >= path.u_end - 1e-9)])
        rows.append((name, t_end, _violation(r["dq"], lim.qd), _violation(r["ddq"], lim.qdd),
                     _violation(r["dddq"], lim.qddd), float(r["u"][-1] - path.u_end)))

    fig, ax = plt.subplots(3, 2, figsize=(12, 10), sharex=True)
    colors = {"direct": "tab:gray", "scaled": "tab:orange", "scaled + look-ahead": "tab:blue"}
    for name, r in runs.items():
        for j, (key, lim_, lab) in enumerate((("dq", lim.qd, "q̇"), ("ddq", lim.qdd, "q̈"),
                                               ("dddq", lim.qddd, "q⃛"))):
            y = r[key]
            tt = r["t"][: len(y)]
            for k in range(2):
                ax[j, k].plot(tt, y[:, k], color=colors[name], lw=1, label=name)
                ax[j, k].axhline(float(lim_.hi[k]), color="k", ls="--", lw=0.8)
                ax[j, k].axhline(float(lim_.lo[k]), color="k", ls="--", lw=0.8)
                ax[j, k].set_ylabel(f"{lab}{k + 1}")
                lo, hi = float(lim_.lo[k]), float(lim_.hi[k])
                ax[j, k].set_ylim(lo - 0.6 * (hi - lo), hi + 0.6 * (hi - lo))
    ax[0, 0].legend(loc="upper right", fontsize=8)
    ax[2, 0].set_xlabel("t [s]")
    ax[2, 1].set_xlabel("t [s]")
    fig.suptitle("RP robot, path (41), time law (42): joint velocity, acceleration, jerk vs limits (dashed)")
    fig.tight_layout()
    fig.savefig(out_dir / "joints.png", dpi=110)
    plt.close(fig)

    r = runs["scaled + look-ahead"]
    b = r["bounds"]
    fig, ax = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax[0].plot(runs["direct"]["t"], runs["direct"]["u"], color="tab:gray", label="u_d (42)")
    ax[0].plot(r["t"], r["u"], color="tab:blue", label="u (scaled + look-ahead)")
    ax[0].plot(runs["scaled"]["t"], runs["scaled"]["u"], color="tab:orange", ls=":", label="u (scaled)")
    ax[0].set_ylabel("u")
    ax[0].legend(fontsize=8)
    for i, (key, lo, hi, lab) in enumerate((("du", b.du_min, b.du_max, "u̇"), ("ddu", b.ddu_min, b.ddu_max, "ü"),
                                             ("dddu", b.dddu_min, b.dddu_max, "u⃛")), start=1):
        ax[i].plot(r["t"], r[key], color="tab:blue", lw=1, label=lab)
        ax[i].plot(r["t"], hi, color="tab:red", lw=0.8, label="upper bound")
        ax[i].plot(r["t"], lo, color="tab:green", lw=0.8, label="lower bound")
        ax[i].set_ylabel(lab)
        ax[i].legend(fontsize=8, loc="upper right")
    ax[3].set_xlabel("t [s]")
    fig.suptitle("Scaler with look-ahead: u̇, ü, u⃛ against their online bounds R±, S±, U±")
    fig.tight_layout()
    fig.savefig(out_dir / "bounds.png", dpi=110)
    plt.close(fig)

    lines = [
        "# jaxscale demo: the paper's RP problem with kinematic limits",
        "",
        "Path (41) (tool on the ellipse 0.4 cos u, 0.8 sin u), time law (42) (third piece",
        "corrected to t + 1), limits of §V on both joints: q̇ ∈ [−0.8, 2.5], q̈ ∈ [−8, 10],",
        f"q⃛ ∈ [−110, 180]. Control period T = {DT * 1e3:g} ms, float64. Produced by `jaxscale demo`.",
        "",
        "Violations are the largest excess over a limit as a fraction of the limit's range",
        "(0 = met). For the unscaled law the jerk is from third differences of the samples",
        "(u̇_d and ü_d jump, so the true jerk is unbounded).",
        "",
        "| run | time to reach u = 2π [s] | q̇ violation | q̈ violation | q⃛ violation | final u − 2π |",
        "|---|---|---|---|---|---|",
    ]
    for name, t_end, v1, v2, v3, over in rows:
        lines.append(f"| {name} | {t_end:.3f} | {v1:.3g} | {v2:.3g} | {v3:.3g} | {over:.3g} |")
    lines += [
        "",
        "The scaler as in the paper evaluates R⁺ at the current u only; along this path R⁺",
        "drops quickly (θ̇₁ = f'₁ u̇ with f'₁ = ab/r² rising from 0.5 to 2 as the tool nears the",
        "minor axis), faster than the filter can brake, so q̇₁ overshoots its limit briefly.",
        "For the same reason it cannot stop exactly at the path end: u_d stops abruptly at 2π,",
        "and the braking authority S⁻ shrinks while it brakes, so u overshoots 2π (last column).",
        "The look-ahead (16 preview points over 0.5 s, the path end counting as a velocity",
        "bound of 0) lowers R⁺ in time: every limit is met and u stops exactly at 2π, at the",
        "price of a later arrival.",
        "",
        "![joints](joints.png)",
        "",
        "![bounds](bounds.png)",
        "",
    ]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines))
    for name, t_end, v1, v2, v3, _ in rows:
        progress(f"  {name:22s} T={t_end:.3f} s  violations: q̇ {v1:.3g}  q̈ {v2:.3g}  q⃛ {v3:.3g}")
    return report
