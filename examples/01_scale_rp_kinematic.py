"""Scale the paper's time law (42) along the RP ellipse (41) under the kinematic limits of §V.

    python examples/01_scale_rp_kinematic.py [--plot 01_scale_rp_kinematic.png]

Prints the traversal time, each joint's extremes against its limits and which limit bound
R⁺; with matplotlib (the ``plot`` extra) it draws u̇ against R⁺ and the joints' velocity,
acceleration and jerk within their limits.
"""

import argparse

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--plot", default="01_scale_rp_kinematic.png", help="PNG to write ('' for none)")
args = parser.parse_args()

limits = js.JointLimits(
    qd=js.limit([-0.8, -0.8], [2.5, 2.5]),
    qdd=js.limit([-8.0, -8.0], [10.0, 10.0]),
    qddd=js.limit([-110.0, -110.0], [180.0, 180.0]),
)
scaler = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(limits, lookahead=js.Lookahead(16)), dt=1e-3)
traj = jax.jit(js.scale, static_argnums=2)(scaler, js.paper.paper_time_law(), 7000)
s = traj.samples
print(f"traversal time {float(traj.traversal_time):.3f} s (u_d reaches 2π at 4.522 s)")
for name, x, lim in (("q̇", s.dq, limits.qd), ("q̈", s.ddq, limits.qdd), ("q⃛", s.dddq, limits.qddd)):
    x = np.asarray(x)
    print(f"{name}: min {x.min(0)} max {x.max(0)}  limits [{np.asarray(lim.lo)}, {np.asarray(lim.hi)}]")
kinds = np.asarray(s.binding.kind[:, 1])
print("R⁺ bound by:", {js.Kind(k).name: int((kinds == k).sum()) for k in np.unique(kinds)})

if args.plot:
    try:
        import matplotlib
    except ImportError:
        raise SystemExit("--plot needs matplotlib: pip install 'jaxscale[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(s.t)
    moving = t <= float(traj.traversal_time) + 0.05
    fig, ax = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    ax[0, 0].plot(t[moving], np.asarray(s.du)[moving], label="u̇")
    ax[0, 0].plot(t[moving], np.minimum(np.asarray(s.bounds.du_max), 5.0)[moving], ":", label="R⁺")
    ref = js.reference_at(js.paper.paper_time_law(), t, float(js.paper.rp_ellipse().u_end))
    ax[0, 0].plot(t[moving], np.asarray(ref.du)[moving], "--", lw=0.8, label="u̇_d")
    ax[0, 0].set_ylabel("u̇ [1/s]")
    ax[0, 0].legend(fontsize=8)
    for axis, (name, x, lim) in zip(ax.flat[1:], (("q̇", s.dq, limits.qd), ("q̈", s.ddq, limits.qdd),
                                                  ("q⃛", s.dddq, limits.qddd)), strict=True):
        lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
        band = (np.asarray(x) - (lo + hi) / 2) / ((hi - lo) / 2)  # −1: lower limit, +1: upper
        for j in range(band.shape[1]):
            axis.plot(t[moving], band[moving, j], lw=1, label=f"joint {j + 1}")
        axis.axhline(1, color="k", lw=0.6)
        axis.axhline(-1, color="k", lw=0.6)
        axis.set_ylabel(f"{name} in its limit band")
        axis.legend(fontsize=8)
    for axis in ax[1]:
        axis.set_xlabel("t [s]")
    fig.suptitle("RP ellipse (41), time law (42), kinematic limits of §V")
    fig.tight_layout()
    fig.savefig(args.plot, dpi=110)
    print(f"wrote {args.plot}")
