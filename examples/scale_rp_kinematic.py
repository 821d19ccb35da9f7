"""Scale the paper's time law (42) along the RP ellipse (41) under the kinematic limits of §V.

    python examples/scale_rp_kinematic.py
"""

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402

limits = js.JointLimits(
    qd=js.limit([-0.8, -0.8], [2.5, 2.5]),
    qdd=js.limit([-8.0, -8.0], [10.0, 10.0]),
    qddd=js.limit([-110.0, -110.0], [180.0, 180.0]),
)
scaler = js.Scaler(js.paper.rp_ellipse(), limits, dt=1e-3, lookahead_points=16)
traj = jax.jit(js.scale, static_argnums=2)(scaler, js.paper.paper_time_law(), 7000)
s = traj.samples
print(f"traversal time {float(traj.traversal_time):.3f} s (u_d reaches 2π at 4.522 s)")
for name, x, lim in (("q̇", s.dq, limits.qd), ("q̈", s.ddq, limits.qdd), ("q⃛", s.dddq, limits.qddd)):
    x = np.asarray(x)
    print(f"{name}: min {x.min(0)} max {x.max(0)}  limits [{np.asarray(lim.lo)}, {np.asarray(lim.hi)}]")
kinds = np.asarray(s.binding.kind[:, 1])
print("R⁺ bound by:", {js.Kind(k).name: int((kinds == k).sum()) for k in np.unique(kinds)})
