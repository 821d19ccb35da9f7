"""jaxscale's minimum-time use against TOPP-RA (``jaxscale.testing.peers``): the problems, both
methods' runs and the re-check outside either; ``benchmarks/toppra_compare.py`` is its command
line. Needs the ``peers`` extra (toppra).

Problems: the paper's RP ellipse (its five limits) and random 5-waypoint splines for the
Panda-like arm (Franka's limits). Both methods get the same path (TOPP-RA evaluates
jaxscale's path and its derivatives) and, for torque limits, the same rigid-body inverse
dynamics (MuJoCo's C ``mj_inverse`` for TOPP-RA, MJX inside jaxscale; viscous and Coulomb
friction removed from both, since TOPP-RA's torque constraint takes τ = a·s̈ + b·ṡ² + c only).

Limit sets: "va" (q̇, q̈), "vt" (q̇, τ), "all" (q̇, q̈, q⃛, τ, τ̇). jaxscale in minimum-time use:
reference u_d = u_end from t = 0 (far ahead), the filter shapes the motion; in "va" and "vt"
its jerk limit is set to 100× the real one so that it does not bind. jaxscale's scaler has
its 512-point velocity curve (``--curve``; the property suite's setting). TOPP-RA in "all"
gets q̇, q̈, τ (it cannot limit jerk or torque rate).

Every output is re-checked outside the method: sampled at 1 kHz (TOPP-RA's spline at
10 kHz, 10× denser), q̇, q̈ from the method's own derivatives, q⃛ and τ̇ by finite differences,
τ by ``mj_inverse``. Violations are max (x − hi)⁺, (lo − x)⁺ over the run as a fraction of
the limit's range.

"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

import jaxscale as js

from .cases import range_excess
from .friction import inverse

DT = 1e-3


HOME = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])


class JaxscalePath(toppra.interpolator.AbstractGeometricPath):
    """jaxscale's path as a TOPP-RA geometric path (f, f', f'' by autodiff)."""

    def __init__(self, path: js.Path):
        self._path = path
        self._eval = jax.jit(jax.vmap(lambda u: js.path_derivatives(path, u)[:3]))
        self._dof = int(np.shape(path(0.0))[0])

    def __call__(self, ss, order=0):
        ss = np.atleast_1d(np.asarray(ss, float))
        out = np.asarray(self._eval(jnp.asarray(ss))[order])
        return out

    @property
    def dof(self):
        return self._dof

    @property
    def path_interval(self):
        return np.array([0.0, float(self._path.u_end)])


def rigid(robot: js.Robot) -> js.Robot:
    """``robot`` without friction (TOPP-RA's torque constraint has no friction model)."""
    return js.perturb_robot(robot, damping=0.0, coulomb=0.0)


def c_model(name: str) -> mujoco.MjModel:
    """The C model of a built-in robot, damping off (as :func:`rigid`)."""
    m = js.mj_model(name)
    m.dof_damping[:] = 0.0
    return m


def c_inverse(m, d, q, dq, ddq):
    """τ of every sample (rows) by MuJoCo's C API (:func:`jaxscale.testing.friction.inverse`)."""
    return inverse(m, d, q, dq, ddq)


def excess(x, lim) -> float:
    """Worst excess of samples ``x`` over ``lim``, as a fraction of the range (0: within)."""
    return range_excess(x, lim.lo, lim.hi)


def recheck(m, d, q, dq, ddq, dt, lim) -> dict:
    """Violations of the five limits of a sampled trajectory (fractions of each range)."""
    tau = c_inverse(m, d, q, dq, ddq)
    dddq = np.diff(ddq, axis=0) / dt
    dtau = np.diff(tau, axis=0) / dt
    return {"qd": excess(dq, lim.qd), "qdd": excess(ddq, lim.qdd), "qddd": excess(dddq, lim.qddd),
            "tau": excess(tau, lim.tau), "taud": excess(dtau, lim.taud)}


def problems(n_panda: int):
    """The comparison's problems: the RP ellipse and ``n_panda`` random 7-DOF splines, each
    with its limits, its friction-free robot and the C model the re-checks use."""
    rp = {"name": "rp", "paths": [js.paper.rp_ellipse()], "robot": rigid(js.load_robot("rp")),
          "limits": js.paper.rp_limits(), "c": c_model("rp")}
    rng = np.random.default_rng(0)
    panda_paths = [js.spline_path(HOME + rng.uniform(-0.5, 0.5, (5, 7))) for _ in range(n_panda)]
    panda = {"name": "panda7", "paths": panda_paths, "robot": rigid(js.load_robot("panda7")),
             "limits": js.paper.panda_limits(), "c": c_model("panda7")}
    return [rp, panda]


def subset(lim: js.JointLimits, which: str) -> js.JointLimits:
    """The limit set ``which``: ``va`` velocity and acceleration, ``vt`` velocity and torque
    (each with the jerk ×100, so that it does not bind), ``all`` the five."""
    soft = lambda x: js.Limit(100 * x.lo, 100 * x.hi)  # noqa: E731  jerk that does not bind
    if which == "va":
        return js.JointLimits(qd=lim.qd, qdd=lim.qdd, qddd=soft(lim.qddd))
    if which == "vt":
        return js.JointLimits(qd=lim.qd, qddd=soft(lim.qddd), tau=lim.tau)
    return lim


_TP: dict = {}


def toppra_path(path: js.Path, grid: int) -> JaxscalePath:
    """Cached and warmed (its jitted evaluation compiled for the grid) outside the timing."""
    key = id(path)
    if key not in _TP:
        tp = JaxscalePath(path)
        for order in (0, 1, 2):
            tp(np.linspace(0.0, float(path.u_end), grid + 1), order)
        _TP[key] = (path, tp)
    return _TP[key][1]


def run_toppra(path: js.Path, prob: dict, which: str, grid: int):
    """TOPP-RA on ``path`` with the limit set ``which`` on a grid of ``grid`` intervals:
    (duration or None if it failed, seconds, violations re-checked on 0.1 ms samples)."""
    lim = prob["limits"]
    tp = toppra_path(path, grid)
    cons = [toppra.constraint.JointVelocityConstraint(np.stack([lim.qd.lo, lim.qd.hi], 1))]
    if which in ("va", "all"):
        cons.append(toppra.constraint.JointAccelerationConstraint(np.stack([lim.qdd.lo, lim.qdd.hi], 1)))
    if which in ("vt", "all"):
        m, d = prob["c"], mujoco.MjData(prob["c"])

        def inv_dyn(q, dq, ddq):
            q, dq, ddq = (np.atleast_2d(x) for x in (q, dq, ddq))
            tau = c_inverse(m, d, q, dq, ddq)
            return tau[0] if tau.shape[0] == 1 else tau

        cons.append(toppra.constraint.JointTorqueConstraint(inv_dyn, np.stack([lim.tau.lo, lim.tau.hi], 1),
                                                            np.zeros(tp.dof)))
    gridpoints = np.linspace(0.0, float(path.u_end), grid + 1)
    t0 = time.perf_counter()
    algo = toppra.algorithm.TOPPRA(cons, tp, gridpoints=gridpoints, parametrizer="ParametrizeConstAccel")
    traj = algo.compute_trajectory(0.0, 0.0)
    seconds = time.perf_counter() - t0
    if traj is None:
        return None, seconds, None
    fine = DT / 10
    ts = np.arange(0.0, traj.duration + fine / 2, fine)
    q, dq, ddq = traj(ts), traj(ts, 1), traj(ts, 2)
    viol = recheck(prob["c"], mujoco.MjData(prob["c"]), q, dq, ddq, fine, lim)
    return float(traj.duration), seconds, viol


SAFETY = 1.0


CURVE = 512  # points of the path's plan (js.Lookahead.curve_points), as in the property suite; 0: none


def make_scaler(path, prob, which, margin):
    """One path's scaler (its plan is built by js.scaler_init: inside vmap for a batch)."""
    lim = subset(prob["limits"], which)
    robot = prob["robot"] if lim.tau is not None else None
    la = js.Lookahead(16, safety=SAFETY, curve_points=CURVE)
    return js.Scaler(path, js.BoundsEstimator(lim, robot=robot, feasibility_margin=margin, lookahead=la), dt=DT)


def run_jaxscale(path, prob, which, n_steps, margin):
    """jaxscale in minimum-time use on ``path`` (u_d = u_end from t = 0): (traversal time,
    violations re-checked outside jaxscale, with the finite-difference check of q̇)."""
    sc = make_scaler(path, prob, which, margin)
    law = js.constant_speed(0.0, u0=float(path.u_end))  # u_d = u_end: a reference far ahead
    fn = jax.jit(js.scale, static_argnums=2)
    tr = jax.block_until_ready(fn(sc, law, n_steps))
    s = tr.samples
    n = int(np.argmax(np.asarray(s.done))) + 1 if bool(np.any(np.asarray(s.done))) else n_steps
    q, dq, ddq = (np.asarray(x)[:n] for x in (s.q, s.dq, s.ddq))
    viol = recheck(prob["c"], mujoco.MjData(prob["c"]), q, dq, ddq, DT, prob["limits"])
    # also the FD of q against the reported q̇ (the output itself, not the scaler's own numbers)
    fd = np.diff(q, axis=0) / DT
    viol["fd_qd"] = float(np.max(np.abs(fd - 0.5 * (dq[1:] + dq[:-1]))))
    return float(tr.traversal_time), viol


def rp_batch(batch: int) -> js.Path:
    """The throughput batch of the RP problem: ``batch`` ellipses, each axis ×U(0.95, 1.05), stacked."""
    rng = np.random.default_rng(1)
    return js.stack_paths([js.paper.rp_ellipse(0.4 * f, 0.8 * g) for f, g in rng.uniform(0.95, 1.05, (batch, 2))])
