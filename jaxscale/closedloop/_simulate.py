"""Closed loop (paper Fig. 2): time law → scaler → path generator → controller → plant → sensor.

One ``lax.scan`` over control periods T. At t_k:

1. the sensor returns q_k, q̇_k (+ noise) and the q̈ estimate;
2. the scaler (bounds in controller mode, from that measurement and the controller's gains
   and model, then the filter) steps from (u_k, u̇_k, ü_k) to (u_{k+1}, u̇_{k+1}, ü_{k+1});
   with ``direct=True`` the time law is applied as it is (u = u_d, no scaling);
3. the path generator gives the set-point q_d = f(u_{k+1}) with q̇_d, q̈_d — the state the
   torque bounds S± were computed for, so the commanded torque is the one they bound;
4. the controller commands τ_k; the plant saturates it and integrates over [t_k, t_{k+1}).

Everything is a pure function of pytrees: ``jit``, ``vmap`` (over paths, gains, perturbed
plant or controller models, noise keys) and ``grad`` apply.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .._util.checks import check_finite
from .._util.loops import tie_to
from ..bounds import Bounds, Limit
from ..filter import FilterState
from ..path import Path, path_derivatives
from ..scaler import (
    Scaler,
    ScalerState,
    advance_clock,
    check_scaler,
    planned_step,
    scaler_init,
    tied_state,
    without_plan,
)
from ..timelaw import TimeLaw, check_time_law, reference_at
from ._controller import Controller
from ._faults import OK, Faults, inject, verdict
from ._plant import Plant, PlantState, Sensor, SensorState, measure, plant_init, plant_step, sensor_init

Array = jax.Array


class Signals(NamedTuple):
    """Signals of one control period t_k (stacked along time by :func:`simulate`)."""

    t: Array
    u: Array  # filter state u_k (u_d itself when ``direct``)
    du: Array
    ddu: Array
    dddu: Array  # jerk applied over [t_k, t_{k+1})
    u_d: Array  # reference u_d(t_k) (saturated at the path end)
    bounds: Bounds  # R±, S±, U± computed at t_k (NaN when ``direct``)
    empty: Array  # (3,) empty velocity / acceleration / jerk interval
    q: Array  # plant position at t_k
    dq: Array  # plant velocity at t_k
    dq_meas: Array  # measured q̇
    ddq_est: Array  # estimated q̈
    q_d: Array  # set-point commanded at t_k, and its derivatives
    dq_d: Array
    ddq_d: Array
    dddq_d: Array
    tau_cmd: Array  # commanded torque
    tau: Array  # applied torque (after saturation)
    dtau_cmd: Array  # (τ_cmd,k − τ_cmd,k−1)/T
    tool: Array  # plant tool position at t_k
    error_curve: Array  # distance of the tool from the reference curve FK(f(·))
    error_point: Array  # distance from the moving reference point FK(q_d) (the set-point)
    fault: Array  # the guard's verdict on the measurement (0 ok, 1 lost, 2 frozen; 0 without faults)


CLIP_TOL = 1e-4  # of the torque range: the least clipping counted (Metrics.clipped, diagnose_loop)


def clipped_torque(tau, tau_cmd, tau_limit: Limit | None, xp=jnp):
    """Per joint, whether the applied torque differs from the commanded one by more than
    :data:`CLIP_TOL` of the torque limit's range (1e-9 without a torque limit): the torque
    rows' prediction of u̇_{k+1} neglects the T²/2·u⃛ term, so the commanded torque can exceed
    its limit by ~3e-5 of the range, which is not counted. ``xp``: ``jnp`` or ``numpy``."""
    tol = CLIP_TOL * (xp.asarray(tau_limit.hi) - xp.asarray(tau_limit.lo)) if tau_limit is not None else 1e-9
    return xp.abs(xp.asarray(tau) - xp.asarray(tau_cmd)) > tol


class Metrics(NamedTuple):
    """Per-run summary (maxima over the run; violations as fractions of each limit's range).

    Path errors are maxima over the traversal (u_k < u_end, the paper's measure);
    ``error_stop`` is the largest distance from the curve after u reached the end (the stop).
    """

    error_curve: Array  # max tool distance from the reference curve during the traversal
    error_point: Array  # max tool distance from the moving reference point during it
    error_stop: Array  # max tool distance from the curve once u = u_end
    viol_qd: Array  # set-point joint velocity, acceleration, jerk
    viol_qdd: Array
    viol_qddd: Array
    viol_tau: Array  # commanded torque and torque rate
    viol_taud: Array
    clipped: Array  # number of periods in which the plant saturated the commanded torque
    traversal_time: Array  # first t_k with u_k at the path end (inf: never)
    delay: Array  # traversal_time − the time u_d reaches the path end
    any_empty: Array
    any_nan: Array
    fault_periods: Array  # periods whose measurement the guard rejected (ClosedLoop.faults)


@dataclasses.dataclass(frozen=True)
class ClosedLoop:
    """Closed-loop configuration (a pytree; ``direct`` and ``curve_iterations`` are static).

    Attributes:
      scaler: path, limits, T and scaler options; its ``robot`` must be the controller's model
        when torque limits are given (the torque rows describe the controller's law).
      controller: IDC or FCPV with its estimated model and gains.
      plant: the true robot and its actuator saturation.
      sensor: velocity noise and q̈ estimation.
      q0: initial plant position (None: on the path at u = 0).
      direct: apply the time law without scaling (scenario (a)).
      discrete_rate: the torque-rate rows bound (τ_k − τ_{k−1})/T of the commanded torque
        (see :class:`~jaxscale.Measurement`); False: the continuous form (31) of the paper.
      faults: sensor faults injected into the measurements (:class:`Faults`), with the guard
        that rejects a lost or frozen measurement: the period then runs on the model and
        the scaler brakes (:mod:`jaxscale.closedloop._faults`). None: neither.
    """

    scaler: Scaler
    controller: Controller
    plant: Plant
    sensor: Sensor = Sensor()
    q0: Array | None = None
    direct: bool = False
    discrete_rate: bool = True
    curve_iterations: int = 3
    faults: Faults | None = None


jax.tree_util.register_dataclass(
    ClosedLoop, data_fields=["scaler", "controller", "plant", "sensor", "q0", "faults"],
    meta_fields=["direct", "discrete_rate", "curve_iterations"],
)


def _violation(x, lim: Limit | None):
    if lim is None:
        return jnp.zeros(x.shape[:-1], x.dtype)
    lo, hi = jnp.asarray(lim.lo, x.dtype), jnp.asarray(lim.hi, x.dtype)
    return jnp.max(jnp.maximum(jnp.maximum(x - hi, lo - x), 0.0) / (hi - lo), axis=-1)


def _norm(x):
    """Euclidean norm with a finite gradient at 0 (the tool starts exactly on the path)."""
    sq = jnp.sum(x * x, axis=-1)
    safe = jnp.where(sq > 0, sq, 1.0)
    return jnp.where(sq > 0, jnp.sqrt(safe), 0.0)


def _tool_curve(cl: ClosedLoop):
    robot, path = cl.plant.robot, cl.scaler.path
    return lambda u: robot.tool_position(path(u))


def distance_to_curve(cl: ClosedLoop, p, u0):
    """Distance from p to the tool-space curve c(u) = FK(f(u)), by Newton from u0.

    Newton on φ(u) = (c(u) − p)·c'(u) (the foot of the perpendicular), u kept in [0, u_end];
    the foot moves little between samples, so a few iterations from the commanded u suffice.
    """
    c = _tool_curve(cl)
    u_end = jnp.asarray(cl.scaler.path.u_end, p.dtype)

    def newton(u, _):
        one = jnp.ones_like(u)
        (x, dx), (_, ddx) = jax.jvp(lambda s: jax.jvp(c, (s,), (one,)), (u,), (one,))
        r = x - p
        phi, dphi = r @ dx, dx @ dx + r @ ddx
        step = phi / jnp.where(dphi > 0, dphi, dx @ dx)  # Gauss–Newton when not convex
        step = jnp.clip(step, -0.1, 0.1)  # the foot is near u0: never jump along the curve
        return jnp.clip(u - step, 0.0, u_end), None

    u, _ = lax.scan(newton, u0, None, length=cl.curve_iterations)
    # the distance to the curve is at most the distance to c(u0), whatever Newton did
    return jnp.minimum(_norm(c(u) - p), _norm(c(u0) - p))


class _Carry(NamedTuple):
    scaler: ScalerState
    plant: PlantState
    sensor: SensorState
    tau_cmd: Array
    k: Array  # the period's index
    last: tuple  # the measurement delivered at k − 1 (q, q̇, q̈), for the frozen-sensor test
    setpoint: tuple  # the set-point commanded at k − 1 (q_d, q̇_d, q̈_d): the state expected at k
    error: tuple  # set-point − measurement at the last accepted measurement (held while rejected)


def _step(cl: ClosedLoop, time_law: TimeLaw, carry: _Carry, plan=None) -> tuple[_Carry, Signals]:
    """One period of the loop; ``carry.scaler`` without its plan, which is ``plan``."""
    sc, ctrl = cl.scaler, cl.controller
    T = jnp.asarray(sc.dt, carry.plant.q.dtype)
    path: Path = sc.path
    sn, meas = measure(cl.sensor, carry.sensor, carry.plant.q, carry.plant.dq, T)
    ref = reference_at(time_law, carry.scaler.t, path.u_end)
    fs = carry.scaler.filter
    delivered, fault, error = meas, jnp.zeros((), jnp.int32), carry.error
    if cl.faults is not None:
        delivered = inject(cl.faults, carry.k, meas, carry.last)
        fault = verdict(delivered, carry.last, jnp.any(carry.setpoint[1] != 0))
        bad = fault != OK
        # a rejected measurement: the last set-point less the last accepted tracking error
        # (the controller's feedback held, not switched off), and a stop
        error = tuple(jnp.where(bad, e, x - m) for e, x, m in zip(carry.error, carry.setpoint, delivered, strict=True))
        meas = tuple(jnp.where(bad, x - e, m) for m, x, e in zip(delivered, carry.setpoint, error, strict=True))
        zero = jnp.zeros_like(fs.u)
        ref = jax.tree.map(lambda r, h: jnp.where(bad, h, r), ref, type(ref)(fs.u, zero, zero, zero))
    q_m, dq_m, ddq_m = meas
    if cl.direct:
        nxt = FilterState(ref.u, ref.du, ref.ddu, ref.dddu)
        t_next, t_error = advance_clock(carry.scaler, T)
        ss = carry.scaler._replace(t=t_next, filter=nxt, t_error=t_error)
        state_k = nxt  # applied at once: the set-point is u_d(t_k)
        nan = jnp.full_like(ref.u, jnp.nan)
        bounds, empty, jerk = Bounds(nan, nan, nan, nan, nan, nan), jnp.zeros(3, bool), ref.dddu
    else:
        tau_prev = carry.tau_cmd if cl.discrete_rate else None
        ss, sample = planned_step(sc, plan, carry.scaler, ref, ctrl.measurement(q_m, dq_m, ddq_m, tau_prev))
        state_k, bounds, empty, jerk = fs, sample.bounds, sample.empty, sample.dddu
        nxt = ss.filter
    d = path_derivatives(path, nxt.u)
    du, ddu = nxt.du, nxt.ddu
    q_d, dq_d = d.f, d.f1 * du
    ddq_d = d.f2 * du**2 + d.f1 * ddu
    if cl.direct:
        dddq_d = d.f3 * du**3 + 3.0 * d.f2 * du * ddu + d.f1 * nxt.dddu
    else:  # the jerk u⃛_k acts over [t_k, t_{k+1}) from the state at t_k (where U± bound it)
        dddq_d = sample.dddq
    tau_cmd = ctrl.torque(q_d, dq_d, ddq_d, q_m, dq_m)
    ps, tau = plant_step(cl.plant, carry.plant, tau_cmd, T)
    p = cl.plant.robot.tool_position(carry.plant.q)
    sig = Signals(
        t=carry.scaler.t, u=state_k.u, du=state_k.du, ddu=state_k.ddu, dddu=jerk, u_d=ref.u,
        bounds=bounds, empty=empty, q=carry.plant.q, dq=carry.plant.dq, dq_meas=dq_m, ddq_est=ddq_m,
        q_d=q_d, dq_d=dq_d, ddq_d=ddq_d, dddq_d=dddq_d, tau_cmd=tau_cmd, tau=tau,
        dtau_cmd=(tau_cmd - carry.tau_cmd) / T, tool=p,
        error_curve=distance_to_curve(cl, p, nxt.u),
        error_point=_norm(p - cl.plant.robot.tool_position(q_d)), fault=fault,
    )
    return _Carry(ss, ps, sn, tau_cmd, carry.k + 1, delivered, (q_d, dq_d, ddq_d), error), sig


def _step_metrics(cl: ClosedLoop, s: Signals, u_end, first: Array) -> Metrics:
    """Metrics of one period (reduced over time by max/sum/min); ``first`` masks τ̇ at k = 0."""
    lim = cl.scaler.estimator.limits
    tol = 1e-9 if s.u.dtype == jnp.float64 else 1e-5
    done = s.u >= u_end - tol * jnp.maximum(1.0, jnp.abs(u_end))
    ref_done = s.u_d >= u_end - tol * jnp.maximum(1.0, jnp.abs(u_end))
    inf = jnp.asarray(jnp.inf, s.t.dtype)
    finite = [jnp.all(jnp.isfinite(x)) for x in (s.u, s.q, s.dq, s.tau_cmd)]
    zero = jnp.zeros_like(s.error_curve)
    return Metrics(
        error_curve=jnp.where(done, zero, s.error_curve), error_point=jnp.where(done, zero, s.error_point),
        error_stop=jnp.where(done, s.error_curve, zero),
        viol_qd=_violation(s.dq_d, lim.qd), viol_qdd=_violation(s.ddq_d, lim.qdd),
        viol_qddd=_violation(s.dddq_d, lim.qddd), viol_tau=_violation(s.tau_cmd, lim.tau),
        viol_taud=jnp.where(first, 0.0, _violation(s.dtau_cmd, lim.taud)),
        clipped=jnp.any(clipped_torque(s.tau, s.tau_cmd, lim.tau, jnp), axis=-1).astype(jnp.int32),
        traversal_time=jnp.where(done, s.t, inf), delay=jnp.where(ref_done, s.t, inf),
        any_empty=jnp.any(s.empty), any_nan=~(finite[0] & finite[1] & finite[2] & finite[3]),
        fault_periods=(s.fault != OK).astype(jnp.int32),
    )


_MAX = ("error_curve", "error_point", "error_stop", "viol_qd", "viol_qdd", "viol_qddd", "viol_tau", "viol_taud")


def _reduce(a: Metrics, b: Metrics) -> Metrics:
    out = {k: jnp.maximum(getattr(a, k), getattr(b, k)) for k in _MAX}
    return Metrics(**out, clipped=a.clipped + b.clipped,
                   traversal_time=jnp.minimum(a.traversal_time, b.traversal_time),
                   delay=jnp.minimum(a.delay, b.delay), any_empty=a.any_empty | b.any_empty,
                   any_nan=a.any_nan | b.any_nan, fault_periods=a.fault_periods + b.fault_periods)


def _finish(m: Metrics) -> Metrics:
    # m.delay holds the time u_d reached the end; report the traversal delay against it
    never = jnp.isinf(m.traversal_time) | jnp.isinf(m.delay)
    return m._replace(delay=jnp.where(never, jnp.inf, m.traversal_time - jnp.where(never, 0.0, m.delay)))


def simulate(cl: ClosedLoop, time_law: TimeLaw, n_steps: int, key=None, record: bool = True):
    """Run the closed loop for ``n_steps`` periods from rest at u = 0.

    Returns (:class:`Signals` stacked along time, :class:`Metrics`) if ``record``, else
    only the metrics, accumulated inside the scan (memory independent of ``n_steps``).
    ``key``: PRNG key of the velocity noise. Jit with ``n_steps`` and ``record`` static.
    """
    check_scaler(cl.scaler)
    check_time_law(time_law)
    if cl.q0 is not None:
        check_finite("q0", cl.q0)
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ValueError(f"n_steps: must be a positive int (static under jit), got {n_steps!r}")
    path = cl.scaler.path
    dtype = jnp.result_type(float)
    u_end = jnp.asarray(path.u_end, dtype)
    q0 = path(jnp.zeros((), dtype)) if cl.q0 is None else jnp.asarray(cl.q0, dtype)
    rest = (q0, jnp.zeros_like(q0), jnp.zeros_like(q0))
    carry = _Carry(scaler_init(cl.scaler, jnp.zeros((), dtype)), plant_init(cl.plant, q0),
                   sensor_init(q0, key), jnp.zeros_like(q0), jnp.zeros((), jnp.int32), rest, rest,
                   (jnp.zeros_like(q0),) * 3)
    carry = carry._replace(tau_cmd=cl.controller.model.inverse_dynamics(q0, 0 * q0, 0 * q0))
    # tied to the inputs: one pass of scan's fixpoint under vmap and jvp (``tie_to``)
    tie = tie_to(cl, time_law)
    carry = tie(carry._replace(scaler=None))._replace(scaler=tied_state(carry.scaler, tie))
    scaler_state, plan = without_plan(carry.scaler)  # the plan: a constant of the loop
    carry = carry._replace(scaler=scaler_state)

    if record:
        def body(c, _):
            return _step(cl, time_law, c, plan)

        _, sig = lax.scan(body, carry, None, length=n_steps)
        first = jnp.arange(n_steps) == 0
        per = jax.vmap(lambda s, f: _step_metrics(cl, s, u_end, f))(sig, first)
        m = Metrics(**{k: jnp.max(getattr(per, k), 0) for k in _MAX}, clipped=jnp.sum(per.clipped),
                    traversal_time=jnp.min(per.traversal_time), delay=jnp.min(per.delay),
                    any_empty=jnp.any(per.any_empty), any_nan=jnp.any(per.any_nan),
                    fault_periods=jnp.sum(per.fault_periods))
        return sig, _finish(m)

    def body_r(c, _):
        state, acc = c
        state, sig = _step(cl, time_law, state, plan)
        m = _step_metrics(cl, sig, u_end, sig.t <= carry.scaler.t)
        return (state, _reduce(acc, m)), None

    zero = jnp.zeros((), dtype)
    inf = jnp.asarray(jnp.inf, dtype)
    init = Metrics(*(zero,) * len(_MAX), jnp.zeros((), jnp.int32), inf, inf, jnp.zeros((), bool), jnp.zeros((), bool),
                   jnp.zeros((), jnp.int32))
    init = tie(init)
    (_, m), _ = lax.scan(body_r, (carry, init), None, length=n_steps)
    return _finish(m)
