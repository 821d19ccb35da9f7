"""Bound-scaling on the thesis' joint-space Paths 2 and 3.

    python examples/04_thesis_bound_scaling.py [--speed 1.5] [--cycles 12] [--plot F.png]

Kinematic limits only (the thesis does not print its limits; these are ours:
q̇ ∈ ±3 rad/s, q̈ ∈ ±30 rad/s², q⃛ ∈ ±150 rad/s³ on both joints), reference
u_d = min(speed·t, 1) from rest — faster than the limits allow, as in the thesis. Six
variants per path:

- ``none``: no bound-scaling (feasibility and jerk margins off, ψ = 1);
- ``psi``: ψ adapted over executions, local mechanism off;
- ``local``: the local mechanism only (R̃⁺ and the jerk margin), ψ = 1;
- ``local+lookahead``: the local mechanism with the velocity look-ahead (16 points), ψ = 1;
- ``psi+local+lookahead``: the same with ψ adapted;
- ``local+lookahead, thesis thresholds``: the look-ahead with a jerk margin of 0.05 (the
  thesis keeps Ũ/Ū = 20/500 = 4 % of the jerk free), κ = 0.02 and the look-ahead's full
  braking capability (safety 1), ψ = 1.

``--paths panda-0 panda-1`` runs the same variants on random splines for the 7-DOF arm with
all five of its limits (model-based torque rows; speed in path lengths per second).

Each run is re-checked outside the scaler: joint velocity, acceleration and jerk by finite
differences of the sampled q (fraction of the limit's range), and empty bound intervals;
for the arm also the scaler's own τ and τ̇ at the samples.
"""

from __future__ import annotations

import argparse

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402

LIMITS = js.JointLimits(qd=js.limit([-3.0, -3.0], [3.0, 3.0]), qdd=js.limit([-30.0, -30.0], [30.0, 30.0]),
                        qddd=js.limit([-150.0, -150.0], [150.0, 150.0]))
DT = 1e-3


def fd_excess(q: np.ndarray, n: int, lim: js.JointLimits) -> dict[str, float]:
    """Worst excess of the finite-difference q̇, q̈, q⃛ of the samples before the end (fraction of range)."""
    q = q[: n + 1]
    out = {}
    for k, (name, l) in enumerate((("qd", lim.qd), ("qdd", lim.qdd), ("qddd", lim.qddd)), start=1):
        x = np.diff(q, n=k, axis=0) / DT**k
        lo, hi = np.asarray(l.lo), np.asarray(l.hi)
        out[name] = float(np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0) / (hi - lo), initial=0.0))
    return out


def variants(path: js.Path, limits: js.JointLimits, robot=None) -> dict[str, tuple[js.Scaler, bool]]:
    """name → (scaler, adapt ψ?)."""
    base = js.Scaler(path, js.BoundsEstimator(limits, robot=robot), dt=DT)
    off = js.scaler.with_estimator(base, feasibility_margin=-1.0, jerk_margin=-1.0)
    ahead = js.scaler.with_estimator(base, lookahead=js.Lookahead(16))
    # the thesis' thresholds keep ~4 % of the jerk free (Ũ = 20 of Ū = 500): jerk margin 0.05,
    # with the look-ahead's full braking capability and κ = 0.02
    thesis = js.scaler.with_estimator(ahead, jerk_margin=0.05, feasibility_margin=0.02,
                                      lookahead=js.Lookahead(16, safety=1.0))
    return {"none": (off, False), "psi": (off, True), "local": (base, False), "local+lookahead": (ahead, False),
            "psi+local+lookahead": (ahead, True), "local+lookahead, thesis thresholds": (thesis, False)}


def run(path_name: str, speed: float, cycles: int, n_steps: int, jerk_threshold: float = 0.0,
        acc_threshold: float = 0.0, log=print, only: list[str] | None = None) -> list[dict]:
    robot, limits = None, LIMITS
    if path_name.startswith("panda"):  # a random spline for the 7-DOF arm, all five limits
        robot, limits = js.load_robot("panda7"), js.paper.panda_limits()
        rng = np.random.default_rng(int(path_name.split("-")[1]))
        home = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])
        path = js.spline_path(home + rng.uniform(-0.5, 0.5, (5, 7)))
    else:
        path = {"path2": js.paper.thesis_path2(), "path3": js.paper.thesis_path3()}[path_name]
    law = js.constant_speed(speed)
    rows = []
    for name, (sc, adapt) in variants(path, limits, robot).items():
        if only and name not in only:
            continue
        psi, hist = 1.0, None
        if adapt:
            log(f"{path_name} {name}: adapting ψ")
            hist = js.studies.adapt_psi(sc, law, n_steps, cycles=cycles, jerk_threshold=jerk_threshold,
                                acc_threshold=acc_threshold, log=log)
            psi = hist.converged if hist.converged > 0 else hist.psi[-1]
        sc = js.scaler.with_estimator(sc, psi=psi)
        tr = jax.jit(js.scale, static_argnums=2)(sc, law, n_steps)
        s = jax.tree.map(np.asarray, tr.samples)
        n = int(np.argmax(s.done)) if s.done.any() else n_steps - 1
        ex = fd_excess(s.q, n, limits)
        if s.extra is not None:  # the scaler's own τ, τ̇ at the samples
            for k, x, lim in (("tau", s.extra.tau, limits.tau), ("taud", s.extra.dtau, limits.taud)):
                lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
                ex[k] = float(np.max(np.maximum(np.maximum(x[:n] - hi, lo - x[:n]), 0.0) / (hi - lo)))
        row = {"path": path_name, "variant": name, "psi": psi, "cycles": 0 if hist is None else len(hist.psi),
               "T": float(tr.traversal_time), "empty": int(np.sum(s.empty[:n].any(-1))), **ex}
        log(f"{path_name} {name}: ψ = {psi:.3f}, T = {row['T']:.3f} s, empty samples {row['empty']}, "
            f"FD excess q̇ {ex['qd']:.2e} q̈ {ex['qdd']:.2e} q⃛ {ex['qddd']:.2e}")
        rows.append(row)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--speed", type=float, default=1.5, help="reference speed in revolutions per second")
    ap.add_argument("--cycles", type=int, default=12)
    ap.add_argument("--steps", type=int, default=8000)
    ap.add_argument("--paths", nargs="*", default=["path2", "path3"],
                    help="path2, path3, or panda-SEED (a random spline for the 7-DOF arm, all five limits)")
    ap.add_argument("--variants", nargs="*", help="run only these variants (names as in the table)")
    ap.add_argument("--plot", default="04_thesis_bound_scaling.png", help="PNG to write ('' for none; matplotlib)")
    a = ap.parse_args()
    rows = [r for p in a.paths for r in run(p, a.speed, a.cycles, a.steps, only=a.variants)]
    print("| path | variant | ψ | executions | T [s] | empty samples | FD excess q̇ | q̈ | q⃛ | τ | τ̇ |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        extra = " | ".join(f"{r[k]:.1e}" if k in r else "–" for k in ("tau", "taud"))
        print(f"| {r['path']} | {r['variant']} | {r['psi']:.3f} | {r['cycles']} | {r['T']:.3f} | {r['empty']} | "
              f"{r['qd']:.1e} | {r['qdd']:.1e} | {r['qddd']:.1e} | {extra} |")
    if a.plot:
        draw(a.plot, rows)


def draw(path: str, rows: list[dict]) -> None:
    """Traversal time of each variant on each path; hatched where a limit or an interval failed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = list(dict.fromkeys(r["path"] for r in rows))
    names = list(dict.fromkeys(r["variant"] for r in rows))
    fig, ax = plt.subplots(figsize=(8, 3.6))
    width = 0.8 / len(names)
    for j, name in enumerate(names):
        for i, p in enumerate(paths):
            r = next((r for r in rows if r["path"] == p and r["variant"] == name), None)
            if r is None:
                continue
            bad = r["empty"] > 0 or max(r["qd"], r["qdd"], r["qddd"]) > 1e-6
            ax.bar(i + (j - (len(names) - 1) / 2) * width, r["T"], width, color=f"C{j}", hatch="//" if bad else None,
                   label=name if i == 0 else None)
    ax.set_xticks(range(len(paths)), paths)
    ax.set_ylabel("traversal time [s]")
    ax.set_title("bound-scaling variants (hatched: a limit or an interval failed)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
