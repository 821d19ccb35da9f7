"""Checks of a scaler's configuration at the Python boundary: errors name the offending argument.

``check_scaler`` runs shape checks always (they hold for tracers too) and value checks
(finite numbers, lo ≤ hi, dt > 0, no stop point f'(u) = 0, inside the robot's joint range)
when the values are concrete, i.e. when it is called outside ``jit``. Under ``jit`` the value
problems that remain are reported in the returned flags (``Sample.empty``, ``Sample.bad``,
``Trajectory.any_empty``/``any_bad``) and the scaler follows its defined safe behaviour.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._util.checks import check_finite, concrete
from ..bounds import BoundsEstimator, Limit, check_lookahead
from ..path import path_derivatives

_GRID = 257  # samples of the path for the stop-point and joint-range checks


def _check_limit(name: str, lim: Limit | None, n: int, allow_inf: bool) -> None:
    if lim is None:
        return
    if not isinstance(lim, Limit):
        raise TypeError(f"{name}: expected a jaxscale.Limit (js.limit(lo, hi)), got {type(lim).__name__}")
    for side in ("lo", "hi"):
        shape = np.shape(getattr(lim, side))
        if shape not in ((), (n,)):
            what = "tool twist components" if name.startswith("tool_limits") else f"{n}-joint path"
            raise ValueError(f"{name}.{side}: expected shape () or ({n},) for the {what}, got {shape}")
    if concrete(lim):
        lo, hi = np.asarray(lim.lo, float), np.asarray(lim.hi, float)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ValueError(f"{name}: contains NaN")
        if not allow_inf and not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError(f"{name}: contains inf")
        if np.any(lo > hi):
            raise ValueError(f"{name}: lower limit above upper limit (lo={lo}, hi={hi})")


def check_scaler(scaler) -> None:
    """Validate a :class:`~jaxscale.Scaler` (see the module docstring); errors name the field
    by its place in the scaler (``estimator.limits.qd.hi``, ``estimator.lookahead.points``)."""
    from ._scaler import Scaler  # (the scaler module imports this one)

    if not isinstance(scaler, Scaler):
        raise TypeError(f"scaler: expected a jaxscale.Scaler, got {type(scaler).__name__}")
    est = scaler.estimator
    if not isinstance(est, BoundsEstimator):
        raise TypeError(f"estimator: expected a jaxscale.BoundsEstimator, got {type(est).__name__}")
    la = est.lookahead
    check_lookahead(la)
    path = scaler.path
    try:
        q0 = jax.eval_shape(path, jnp.zeros(np.shape(path.u_end), float)) if not np.ndim(path.u_end) else None
    except Exception as err:  # the path function itself fails
        raise ValueError(f"path: evaluating f(u) failed: {err}") from err
    batched = np.ndim(path.u_end) > 0
    if q0 is not None:
        if len(q0.shape) != 1:
            raise ValueError(f"path: f(u) must be a vector of joint positions, got shape {q0.shape}")
        n = q0.shape[0]
        for field in ("qd", "qdd", "qddd", "tau", "taud"):
            _check_limit(f"estimator.limits.{field}", getattr(est.limits, field), n, allow_inf=True)
        if est.robot is not None and est.robot.n_dof != n:
            raise ValueError(f"estimator.robot: the model has {est.robot.n_dof} joints but the path has {n}")
        if est.robot is None and (est.limits.tau is not None or est.limits.taud is not None):
            raise ValueError("estimator.robot: torque or torque-rate limits need a robot model "
                             "(BoundsEstimator(robot=...))")
    for field in ("du", "ddu", "dddu"):
        _check_limit(f"estimator.path_limits.{field}", getattr(est.path_limits, field), 1, allow_inf=True)
    if not isinstance(est.constraints, tuple):
        raise TypeError("estimator.constraints: expected a tuple of constraint sources, got "
                        f"{type(est.constraints).__name__}")
    for i, src in enumerate(est.constraints):
        missing = [m for m in ("rows", "jerk_rows_at_speed", "needs_terms", "needs_rate") if not hasattr(src, m)]
        if missing:
            raise TypeError(f"estimator.constraints[{i}]: a {type(src).__name__} is no constraint source "
                            f"(js.bounds.Source); it lacks {', '.join(missing)}")
        if getattr(src, "needs_terms", False) and est.robot is None:
            raise ValueError(f"estimator.constraints[{i}]: {type(src).__name__} reads torque terms and needs a "
                             "robot model")
    if est.tool_limits is not None:
        if path.tool is None:
            raise ValueError("estimator.tool_limits: the path has no tool pose; build it with js.ik_path(...) "
                             "or attach the forward kinematics with js.with_tool(path, robot)")
        for field in ("v", "a", "j"):
            _check_limit(f"estimator.tool_limits.{field}", getattr(est.tool_limits, field), 6, allow_inf=True)
    if la.curve_points and not la.points:
        raise ValueError("estimator.lookahead.curve_points: only the look-ahead reads the plan; set "
                         "estimator.lookahead.points > 0")
    if not concrete((scaler.dt, est.psi, la.horizon, la.safety, path.u_end)):
        return
    dt = np.asarray(scaler.dt, float)
    if not (np.all(np.isfinite(dt)) and np.all(dt > 0)):
        raise ValueError(f"dt: the control period must be finite and > 0, got {dt}")
    psi = np.asarray(est.psi, float)
    if not (np.all(np.isfinite(psi)) and np.all(psi > 0) and np.all(psi <= 1)):
        raise ValueError(f"estimator.psi: must be in (0, 1], got {psi}")
    safety = np.asarray(la.safety, float)
    if not (np.all(safety > 0) and np.all(safety <= 1)):
        raise ValueError(f"estimator.lookahead.safety: must be in (0, 1], got {safety}")
    if not np.all(np.asarray(la.horizon, float) > 0):
        raise ValueError(f"estimator.lookahead.horizon: must be > 0, got {la.horizon}")
    u_end = np.asarray(path.u_end, float)
    if not (np.all(np.isfinite(u_end)) and np.all(u_end > 0)):
        raise ValueError(f"path: u_end must be finite and > 0, got {u_end}")
    if batched or not concrete(path.params):
        return
    check_finite("path", path.params)
    with jax.ensure_compile_time_eval():  # concrete values, even when called inside a jit trace
        u = jnp.linspace(0.0, float(u_end), _GRID)
        d = jax.vmap(lambda x: path_derivatives(path, x))(u)
    f, f1 = np.asarray(d.f), np.asarray(d.f1)
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(f1))):
        raise ValueError("path: f(u) or f'(u) is NaN or inf somewhere on [0, u_end]")
    speed = np.max(np.abs(f1), axis=1)
    scale = max(float(np.max(speed)), 1e-300)
    stop = np.flatnonzero(speed <= 1e-9 * scale)
    if stop.size:
        raise ValueError(f"path: f'(u) = 0 at u = {float(u[stop[0]]):.6g} (a stop point: the scaling of "
                         "u cannot bound the joint motion there); split the path at that point")
    if est.robot is not None:
        with jax.ensure_compile_time_eval():
            lo, hi = (np.asarray(x) for x in est.robot.joint_range())
        out = (f < lo - 1e-9) | (f > hi + 1e-9)
        if np.any(out):
            k, j = np.argwhere(out)[0]
            raise ValueError(f"path: leaves the joint range of joint {j} at u = {float(u[k]):.6g} "
                             f"(q = {f[k, j]:.6g}, range [{lo[j]:.6g}, {hi[j]:.6g}])")
