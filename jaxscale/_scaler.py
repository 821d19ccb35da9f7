"""The online scaler: bounds estimator → filter → path generator, one control step.

``scaler_step`` is the whole online algorithm for one sample; ``scale`` is a
``lax.scan`` of it over a horizon, so both uses share one code path. Everything is a pure
function of pytrees: ``jit``, ``vmap`` (over paths, limits, time laws) and ``grad`` apply.

Sample convention: the output of the step at t_k holds the state (u_k, u̇_k, ü_k) the step
started from, the jerk u⃛_k it applied over [t_k, t_k + T), the set-point q_d(t_k) with its
derivatives (q⃛_d uses u⃛_k), and the bounds computed at t_k. Limits are met sample by
sample in this convention: R±, S±, U± at t_k bound u̇_{k+1}, ü_{k+1} and u⃛_k.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from . import _bounds, _loops
from ._bounds import BoundsReport, JointLimits, PathLimits, ToolLimits
from ._filter import Bounds, FilterState, Reference, filter_init, filter_step
from ._path import Path, PathDerivatives, path_derivatives
from ._robot import TorqueTerms
from ._timelaw import TimeLaw, evaluate_time_law
from ._validate import check_finite, check_scaler, check_time_law

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class Scaler:
    """Configuration of the online scaler (a pytree: arrays are leaves, ints are static).

    path: the geometric path q_d = f(u).
    limits: joint limits (velocity, acceleration, jerk, torque, torque rate).
    path_limits: user limits on u̇, ü, u⃛.
    dt: control period T. Limits are met at the samples; between them (a constant jerk over
      each period) the motion can go over by a margin that grows with T: on the RP problem
      in minimum-time use, ≤ 2.3e-6 of a range at 1 ms, ≤ 1.8e-3 at 20 ms, and at 50 ms an
      interval empties (``benchmarks/control_period.py``).
    psi: global factor ψ ∈ (0, 1] on the joint and path velocity limits (thesis ch. 2).
    robot: dynamics model for the torque rows (``None``: kinematic rows only).
    predictive: evaluate the velocity and acceleration rows at the predicted next state
      (u_{k+1}, u̇_{k+1}), the state these bounds actually constrain, instead of at the
      current one (the paper's choice). Removes the O(T) lag between bound and limit.
    lookahead_points: number of preview points of the velocity look-ahead (0: off).
    lookahead_horizon: preview length in seconds at the current speed u̇.
    lookahead_safety: factor ∈ (0, 1] on the braking capability the look-ahead assumes.
    feasibility_margin: κ ∈ [0, 1), or a negative value to switch it off. R⁺ is lowered to
      the largest u̇ at which the acceleration interval [S⁻, S⁺] (joint acceleration,
      torque and path rows along the path, and the jerk-margin rows below) still contains
      [−κ m, κ m], with m the smaller of −S⁻ and S⁺ at u̇ = 0. It is the maximum-velocity
      curve of the acceleration rows, with a margin (the thesis' local bound-scaling R̃⁺,
      FILTER.md §8). Without it, the f''u̇² and Coriolis terms can make S⁻ > 0 at high
      speed: the filter could then only accelerate.
    jerk_margin: κ_j ∈ [0, 1), or negative to switch it off: the fraction of each two-sided
      jerk-level limit (joint jerk, torque rate) kept free at u⃛ = 0, which bounds ü (the
      thesis' thresholds Ũ on the jerk bounds, :func:`_jerk_authority`). Without it, the
      f'''u̇³ and torque-rate terms can make U⁻ > 0: the filter could then not brake.
    tool_limits: limits on the tool's twist, acceleration and jerk (thesis (3.9)–(3.11));
      the path must carry its tool pose (:func:`~jaxscale.ik_path`, :func:`~jaxscale.with_tool`).
      ψ scales the tool velocity limits too.
    velocity_curve: R⁺ (velocity rows lowered to R̃⁺) sampled on a uniform grid of u over
      [0, u_end], set by :func:`with_velocity_curve`; the look-ahead then also brakes to
      every cell of the grid in its horizon (``curve_refine`` samples each), not only to its
      preview points (``None``: off).
    curve_refine: samples of ``velocity_curve`` per braking cell (static): a cell's target is
      the least R⁺ sampled in it, so that dips narrower than a cell are kept.
    """

    path: Path
    limits: JointLimits = JointLimits()
    path_limits: PathLimits = PathLimits()
    dt: Array | float = 1e-3
    psi: Array | float = 1.0
    robot: Any = None
    predictive: bool = True
    lookahead_points: int = 0
    lookahead_horizon: Array | float = 0.5
    lookahead_safety: Array | float = 0.8
    feasibility_margin: Array | float = 0.1
    jerk_margin: Array | float = 0.2
    tool_limits: ToolLimits | None = None
    velocity_curve: Array | None = None
    curve_refine: int = 1


jax.tree_util.register_dataclass(
    Scaler,
    data_fields=["path", "limits", "path_limits", "dt", "psi", "robot", "lookahead_horizon",
                 "lookahead_safety", "feasibility_margin", "jerk_margin", "tool_limits", "velocity_curve"],
    meta_fields=["predictive", "lookahead_points", "curve_refine"],
)


class ScalerState(NamedTuple):
    """Time, filter state, and R⁺ and its rate at the last step (+inf and 0 before the
    first), from which the filter's velocity guard takes the rate of a falling bound; and
    the look-ahead's watch point (+inf: none; ``BoundsReport.watch``); the rounding error of
    the clock t (compensated summation, :func:`advance_clock`)."""

    t: Array
    filter: FilterState
    du_max: Array | float = jnp.inf
    du_max_rate: Array | float = 0.0
    watch: Array | float = jnp.inf
    t_error: Array | float = 0.0


def tied_state(state: ScalerState, tie) -> ScalerState:
    """``state`` passed through ``tie`` (``_loops.tie_to``) for a loop's initial carry, except
    the clock (t, its rounding error), which depends on t0 and dt only: tying it would give
    the time law's evaluation a tangent or a batch axis it does not need."""
    return tie(state._replace(t=None, t_error=None))._replace(t=state.t, t_error=state.t_error)


def advance_clock(state: ScalerState, dt) -> tuple[Array, Array]:
    """(t + dt, its rounding error) of ``state``'s clock, in its dtype: Kahan's compensated
    sum, so that in float32 the clock keeps one rounding of the exact t0 + k·dt instead of k
    of them (plain t + dt is 0.25 ms behind after 6000 periods of 1 ms)."""
    t = state.t
    y = jnp.asarray(dt, t.dtype) - jnp.asarray(state.t_error, t.dtype)
    t_next = t + y
    return t_next, (t_next - t) - y


class Sample(NamedTuple):
    """One sample of the scaled trajectory (see the module's sample convention)."""

    t: Array
    u: Array
    du: Array
    ddu: Array
    dddu: Array
    q: Array
    dq: Array
    ddq: Array
    dddq: Array
    reference: Reference
    bounds: Bounds  # as estimated: an empty pair stays crossed (the filter gets resolve_crossed)
    binding: _bounds.Binding
    empty: Array  # (3,) empty velocity / acceleration / jerk interval at this sample
    done: Array  # u has reached the end of the path
    bad: Array  # (2,) non-finite reference (replaced by a stop at u) / non-finite bounds
    extra: Any  # Torques (τ, τ̇ of the model) when a robot with torque limits is given


def scaler_init(scaler: Scaler, u0=0.0, du0=0.0, ddu0=0.0, t0=0.0) -> ScalerState:
    """Scaler state at time t0 with the filter at (u0, u̇0, ü0)."""
    fs = filter_init(u0, du0, ddu0)
    inf = jnp.full_like(fs.u, jnp.inf)
    t = jnp.asarray(t0, fs.u.dtype)
    return ScalerState(t, fs, inf, jnp.zeros_like(fs.u), inf, jnp.zeros_like(t))


def _scaled(lim: _bounds.Limit | None, psi) -> _bounds.Limit | None:
    if lim is None:
        return None
    # clip first: inf·ψ would give an infinite derivative (and NaN gradients) in ψ
    big = _bounds.BIG
    return _bounds.Limit(jnp.clip(lim.lo, -big, big) * psi, jnp.clip(lim.hi, -big, big) * psi)


def _kinematic_levels(scaler: Scaler, d, du, ddu):
    """(ψ-scaled joint limits, kinematic rows of the three levels) at d and (u̇, ü)."""
    limits = scaler.limits._replace(qd=_scaled(scaler.limits.qd, scaler.psi))
    pl = scaler.path_limits._replace(du=_scaled(scaler.path_limits.du, scaler.psi))
    vel, acc, jerk = _bounds.kinematic_rows(d.f1, d.f2, d.f3, du, ddu, limits, pl)
    if scaler.tool_limits is not None:
        tl = scaler.tool_limits._replace(v=_scaled(scaler.tool_limits.v, scaler.psi))
        t = d.tool
        tv, ta, tj = _bounds.tool_rows(t.g1, t.g2, t.g3, du, ddu, tl)
        vel, acc, jerk = vel + tv, acc + ta, jerk + tj
    return limits, vel, acc, jerk


def _model_levels(scaler: Scaler, d, du, ddu, st):
    """:func:`_levels` in model-based mode, from the speed terms at d: τ = a1·ü + a2(u̇) and
    τ̇ = a1·u⃛ + β(u̇)·ü + γ(u̇) in closed form (:meth:`Robot.torque_at_speed`,
    :meth:`Robot.rate_at_speed`), the a1, a2, b2 of (22)–(31) without an MJX evaluation."""
    _, vel, acc, jerk = _kinematic_levels(scaler, d, du, ddu)
    if st is None:
        return vel, acc, jerk, None
    robot, taud = scaler.robot, scaler.limits.taud
    a2 = robot.torque_at_speed(st, d, du)
    acc = acc + _torque_rows(scaler, d, du, st)
    b2 = jnp.zeros_like(a2)
    if st.da1 is not None:
        beta, gamma = robot.rate_at_speed(st, d, du)
        b2 = beta * ddu[..., None] + gamma
        jerk = jerk + [_bounds.Rows(_bounds.Kind.TORQUE_RATE, st.a1, b2, taud.lo, taud.hi)]
    return vel, acc, jerk, TorqueTerms(st.a1, a2, b2)


def _levels(scaler: Scaler, d, du, ddu, measurement, rate: bool = True):
    """Rows of the three levels at path derivatives d and state (u̇, ü).

    ``rate=False``: the caller discards the jerk level; the torque-rate jvp is skipped.
    """
    limits, vel, acc, jerk = _kinematic_levels(scaler, d, du, ddu)
    extra = None
    if scaler.robot is not None:
        rows_acc, rows_jerk, extra = scaler.robot.rows(d, du, ddu, limits, measurement, rate=rate)
        acc, jerk = acc + rows_acc, jerk + rows_jerk
    return vel, acc, jerk, extra


def estimate_bounds(scaler: Scaler, u, du, ddu, measurement=None, watch=None):
    """Bounds estimator at the state (u, u̇, ü): (BoundsReport, PathDerivatives, extras).

    Velocity and acceleration rows are taken at the predicted next state when
    ``scaler.predictive``; jerk rows at the current state, where the jerk is applied, and
    (predictive) also at the end of the period (:func:`_end_rows`).
    In controller mode (``measurement`` given) the predicted rows keep the measurement:
    they describe the torque the controller commands at t_k for the set-point u_{k+1}
    (see :mod:`jaxscale._simulate`). ``watch``: the look-ahead's watch point from the
    last step's report (``BoundsReport.watch``; None: none).
    """
    discrete = (scaler.predictive and measurement is not None and measurement.tau_prev is not None
                and scaler.robot is not None and scaler.limits.taud is not None)
    d = path_derivatives(scaler.path, u)
    d_vel = d  # path derivatives where the velocity and acceleration rows are taken
    if scaler.predictive:
        T = scaler.dt
        d_vel = path_derivatives(scaler.path, u + T * du + T * T / 2.0 * ddu)
        du_p = du + T * ddu
    if measurement is None and scaler.predictive:
        # model-based: the speed terms at t_k and t_{k+1} in one batched evaluation; every row
        # at t_k (τ, τ̇ and their ü-slopes for the jerk margin) follows in closed form
        st_k, st = _speed_terms_pair(scaler, d, d_vel)
    else:
        st = st_k = _speed_terms(scaler, d_vel)

    def levels_k(a):  # the rows at t_k as functions of ü
        if measurement is None:
            return _model_levels(scaler, d, du, a, st_k)
        return _levels(scaler, d, du, a, measurement, rate=not discrete)

    vel, acc, jerk, extra = levels_k(ddu)
    if scaler.predictive:

        def pred_levels(v):
            if measurement is None:  # model-based: τ at speed v in closed form from the speed terms
                _, vel_v, acc_v, _ = _kinematic_levels(scaler, d_vel, v, ddu)
                return vel_v, acc_v + _torque_rows(scaler, d_vel, v, st), None
            vel_v, acc_v, _, pred_v = _levels(scaler, d_vel, v, ddu, measurement, rate=False)
            return vel_v, acc_v, pred_v

        vel, acc, pred = pred_levels(du_p)

        # u̇_{k+1} = u̇ + T·ü + T/2·(ü_{k+1} − ü) depends on ü_{k+1}, the variable these rows
        # bound: linearise each row's d in it (∂d/∂u̇ by one jvp), so the rows are exact to
        # first order even when the jerk is large (as with torque-only limits).
        def acc_d(v):
            _, acc_v, pred_v = pred_levels(v)
            return [r.d for r in acc_v], (pred_v.a2 if discrete else None)

        _, (dd, da2) = jax.jvp(acc_d, (du_p,), (jnp.ones_like(du_p),))
        h = 0.5 * T
        acc = [r._replace(c=r.c + h * g, d=r.d - h * g * ddu[..., None]) for r, g in zip(acc, dd, strict=True)]
        if discrete:
            # (τ_k − τ_{k−1})/T with τ_k = a1·(ü_k + T·u⃛) + a2(u̇_p + T²/2·u⃛), linear in u⃛
            taud = scaler.limits.taud
            c = pred.a1 + h * da2
            d_rate = (pred.a1 * ddu[..., None] + pred.a2 - measurement.tau_prev) / T
            jerk = jerk + [_bounds.Rows(_bounds.Kind.TORQUE_RATE, c, d_rate, taud.lo, taud.hi)]
    jerk_end = []
    if scaler.predictive:
        # model-based torque-rate row at t_{k+1}; in controller mode only the kinematic one
        st_end = st if measurement is None else None
        jerk_end = _end_rows(scaler, d_vel, du_p, ddu, st_end, T)
        terms = (extra, st) if measurement is None else None
        jerk_end = jerk_end + _crossed_rows(scaler, d, d_vel, du, du_p, ddu, terms, T)
    report = _bounds.estimate(vel, acc, jerk + jerk_end)
    report = _jerk_authority(scaler, levels_k, du, ddu, discrete, jerk, report, d_vel, st)
    v_feas = _feasible_speed(scaler, d_vel, report.bounds.du_max, st=st)
    report = _lower_du_max(report, v_feas, _bounds.Kind.FEASIBILITY)
    if scaler.lookahead_points > 0:
        report = _lookahead(scaler, u, du, ddu, report, d_vel, st, watch)
    return report, d, extra


_EXP_ROUNDS = 6  # of the feasibility search's rounds, those on the exponent (:func:`_feasible_speed`)
_CREEP = 1e-3  # u/s: the feasibility bound R̃⁺ is not lowered below this where the rows admit ü = 0
_ANTICIPATION_MAX = 0.5  # s: the longest ramp-down the anticipated margin rows look at
_RAMP_POINTS = 4  # the look-ahead reads the ramp ü → 0 at 4 points: 3 inside it (velocity, S⁺, jerk), its end (jerk)


def _end_rows(scaler: Scaler, d, v, ddu, st, T):
    """Jerk-level rows at the end of the period, t_{k+1}, where ü_{k+1} = ü + T·u⃛ (T = 0: at t_k).

    The jerk u⃛ is held over the period while u, u̇, ü move; the joint jerk and the torque
    rate at its end differ from their values at t_k by O(T·u⃛), and by a jump where f'''
    jumps (a spline knot). These rows, at the predicted (u_{k+1}, u̇_{k+1}) with u⃛ = 0 and
    exact in ü_{k+1}, bound them there too (closed form, :func:`_jerk_rows_at`)."""
    rows, betas = _jerk_rows_at(scaler, d, v, st)
    a = ddu[..., None]
    return [r._replace(c=r.c + T * bt, d=r.d + bt * a) for r, bt in zip(rows[1:], betas[1:], strict=True)]


def _with_f3_of(d: PathDerivatives, other: PathDerivatives) -> PathDerivatives:
    """d with the third derivative (f''', and the tool's g3) of ``other``."""
    tool = d.tool if d.tool is None else d.tool._replace(g3=other.tool.g3)
    return d._replace(f3=other.f3, tool=tool)


def _crossed_rows(scaler: Scaler, d, d_p, du, du_p, ddu, terms, T):
    """Jerk-level rows at each end of the period with the other end's f''' (and g3).

    A C² path's f''' may jump inside the period (a cubic spline's knot): the joint jerk
    f'·u⃛ + 3f''u̇ü + f'''u̇³ and the torque rate then follow one expression before the jump
    and another after it, and the rows at t_k (this end's f''') and at t_{k+1} (that end's)
    check each expression at one end only. Measured on a random RP spline (seed-16 case
    24521 of the property suite): in the period holding the knot, q⃛ ran from 158.6 down to
    149.4 for a limit of 149.4, while both end rows held. Each expression is linear in t to
    O(T²) over the period, so checking both at both ends bounds it throughout. Off the jumps
    the other end's f''' differs by O(u̇T·f⁗): the rows nearly repeat the end rows.

    The torque-rate rows (model-based mode only, ``terms`` = (torque terms at t_k, speed
    terms at t_{k+1}), as ``_end_rows``): f''' enters τ̇ only through M(q)·f'''·u̇³ (in b2 at
    t_k, in the speed terms' db at t_{k+1}), so each end's row is its own row plus
    M(q)·Δf'''·u̇³ — one product M(q)·x per end, both in one batched pass.
    """
    d_back, d_fwd = _with_f3_of(d, d_p), _with_f3_of(d_p, d)
    # at t_k: the end rows of a period of length 0 (the state (u̇, ü) itself)
    back = _end_rows(scaler, d_back, du, ddu, None, 0.0)
    taud = scaler.limits.taud
    if terms is None or terms[1] is None or terms[1].db is None or taud is None:
        return back + _end_rows(scaler, d_fwd, du_p, ddu, None, T)
    tt, st = terms
    delta = d_p.f3 - d.f3
    m_x = jax.vmap(scaler.robot.mass_times)(jnp.stack([d.f, d_p.f]), jnp.stack([delta, -delta]))
    back_rate = _bounds.Rows(_bounds.Kind.TORQUE_RATE, tt.a1, tt.b2 + m_x[0] * du[..., None] ** 3, taud.lo, taud.hi)
    # _jerk_rows_at puts the torque-rate row last
    *fwd, fwd_rate = _end_rows(scaler, d_fwd, du_p, ddu, st._replace(db=st.db + m_x[1]), T)
    return back + fwd + [back_rate, fwd_rate]


def _margin_rows(rows, betas, gammas, k):
    """Jerk-level rows lo ≤ c·u⃛ + β·ü + γ ≤ hi as rows on ü at u⃛ = 0 that keep a fraction
    k of each two-sided limit free: lo + k|lo| ≤ β·ü + γ ≤ hi − k|hi| (one-sided: no row)."""
    out = []
    for r, beta, gamma in zip(rows, betas, gammas, strict=True):
        lo, hi = jnp.broadcast_to(r.lo, gamma.shape), jnp.broadcast_to(r.hi, gamma.shape)
        two_sided = (lo < 0) & (hi > 0) & (jnp.abs(lo) < _bounds.BIG) & (hi < _bounds.BIG)
        lo_m = jnp.where(two_sided, lo + k * jnp.abs(lo), -jnp.inf)
        hi_m = jnp.where(two_sided, hi - k * jnp.abs(hi), jnp.inf)
        out.append(_bounds.Rows(r.kind, beta, gamma, lo_m, hi_m))
    return out


def _jerk_authority(scaler: Scaler, levels_k, du, ddu, discrete, jerk, report, d_p, st_p):
    """Acceleration bounds that keep jerk authority of both signs (thesis ch. 2 thresholds).

    Each jerk-level row reads lo ≤ c·u⃛ + β·ü + γ ≤ hi: its offset is affine in ü (kinematic
    rows: β = 3f''u̇; torque-rate rows: the ü-terms of Ṁq̈ and d(Cq̇)/dt). When a row's
    offset nears one of its limits, every admissible jerk has one sign — with torque-rate
    limits at speed, U⁻ > 0: ü can only grow and the motion runs away (measured on random
    RP splines). ü is therefore also bounded so that each row keeps a fraction κ
    (``jerk_margin``) of its limit free on both sides at u⃛ = 0:
    lo + κ|lo| ≤ β·ü + γ ≤ hi − κ|hi|, intersected into [S̃⁻, S̃⁺] and applied to S± (binding
    kind JERK_MARGIN). β comes from one jvp of the rows in ü (exact: the offsets are affine).
    The same rows at speed v, in closed form (:func:`_authority_rows`), enter the
    feasibility bound R̃⁺, so that the speed is lowered before they close.
    """
    def jerk_d(a):
        _, _, rows, _ = levels_k(a)
        return [r.d for r in rows]

    # In controller mode the discrete torque-rate row, (a1·ü + a2 − τ_{k−1})/T, is left out:
    # its β = a1/T would turn the margin into a rate limiter on ü tied to the measured torque
    # (measured: it made the closed loop's gain sensitivities 20× off their differences).
    n_cont = len(jerk) - (1 if discrete else 0)
    _, betas = jax.jvp(jerk_d, (ddu,), (jnp.ones_like(ddu),))
    k = jnp.maximum(scaler.jerk_margin, 0.0)
    rows, betas = jerk[:n_cont], betas[:n_cont]
    gammas = [r.d - beta * ddu[..., None] for r, beta in zip(rows, betas, strict=True)]
    margin = _margin_rows(rows, betas, gammas, k)
    b = report.bounds
    iv = _bounds.intersect(margin)  # margin always holds the path row
    lo, hi = iv.lo, iv.hi
    jm = int(_bounds.Kind.JERK_MARGIN)
    report = _ramp_jerk(scaler, report, ddu, rows, gammas, d_p, du + scaler.dt * ddu, st_p)
    b = report.bounds
    # The rows move with u̇: while ü is ramped to 0 with the jerk now available, h = |ü|/J,
    # the speed reaches u̇ + ü·h/2. The acceleration interval there (joint acceleration,
    # torque, path and jerk-margin rows, closed form at the predicted point d_p with its speed
    # terms st_p) bounds ü as well, so that ü is lowered before the rows close. Measured on
    # random RP splines: the torque-rate offset β(u̇)·ü grew faster than the margin's jerk
    # could follow, until U⁻ > 0 (a runaway); and S⁺ of a torque row fell with u̇ faster than
    # the jerk-limited ü, τ 2.4 % over. Only towards ü = 0: S⁺ is lowered while ü > 0 (S⁻
    # raised while ü < 0), never below 0 (above 0): no acceleration is forced.
    h = _ramp_duration(ddu, report.ramp_jerk.lo, report.ramp_jerk.hi)
    # the ramp starts at the predicted state (speed u̇ + T·ü, where the rows of S± are taken)
    v0 = du + scaler.dt * ddu if scaler.predictive else du
    v_h = jnp.maximum(v0 + 0.5 * ddu * h, 0.0)
    ant = _acc_interval(scaler, d_p, v_h, st_p)
    feas = int(_bounds.Kind.FEASIBILITY)
    # An empty interval there (the speed v_h is above the maximum-velocity curve) bounds
    # nothing: the velocity bound must be met first (measured on a Panda spline with a soft
    # jerk limit: S⁻ raised to 0 above R⁺ kept the filter from braking, q̈ 118 % over).
    use_hi = (ddu > 0) & (jnp.maximum(ant.hi, 0.0) < hi) & ~ant.empty
    use_lo = (ddu < 0) & (jnp.minimum(ant.lo, 0.0) > lo) & ~ant.empty
    hi = jnp.where(use_hi, jnp.maximum(ant.hi, 0.0), hi)
    lo = jnp.where(use_lo, jnp.minimum(ant.lo, 0.0), lo)
    k_hi, j_hi = jnp.where(use_hi, feas, jm), jnp.where(use_hi, ant.joint_hi, iv.joint_hi)
    k_lo, j_lo = jnp.where(use_lo, feas, jm), jnp.where(use_lo, ant.joint_lo, iv.joint_lo)
    on = scaler.jerk_margin >= 0
    lo_new = jnp.where(on & (lo > b.ddu_min), lo, b.ddu_min)
    hi_new = jnp.where(on & (hi < b.ddu_max), hi, b.ddu_max)
    binding = _tag(report.binding, 2, lo_new != b.ddu_min, k_lo, j_lo)
    binding = _tag(binding, 3, hi_new != b.ddu_max, k_hi, j_hi)
    empty = report.empty.at[..., 1].set(report.empty[..., 1] | (lo_new > hi_new))
    return report._replace(bounds=b._replace(ddu_min=lo_new, ddu_max=hi_new), binding=binding, empty=empty)


def _ramp_duration(ddu, jerk_lo, jerk_hi):
    """Duration of the ramp ü → 0 with the jerk (jerk_lo, jerk_hi), at most _ANTICIPATION_MAX."""
    J = jnp.where(ddu > 0, -jerk_lo, jerk_hi)
    return jnp.minimum(jnp.abs(ddu) / jnp.maximum(J, 1e-9), _ANTICIPATION_MAX)


def _ramp_jerk(scaler: Scaler, report: BoundsReport, ddu, rows, gammas, d_p, v_p, st_p) -> BoundsReport:
    """The jerk a ramp of ü to 0 can count on: ``BoundsReport.ramp_jerk``.

    The jerk-level rows are affine in ü, so the jerk interval is a concave function of ü
    (a max of affine lower ends, a min of upper ones) and its smallest authority over the
    ramp ü → 0 lies at one of its ends: now, or at ü = 0 — taken at the current state
    (offsets γ at ü = 0), at the predicted one (speed v_p, closed form) and at the speed the
    ramp ends with (v_p + ü·h/2, h = |ü|/J with the jerk J now). Measured on
    random RP splines: a joint-jerk row's U⁻ shrank from −26 to −18 while ü fell from 1.1 to
    0.2; the velocity guard, planning with U⁻ now, ran q̇ 0.9 % over its limit. The ramp
    jerk keeps at least a tenth of the jerk bound, so that a closing row slows the ramp
    but does not stall it. The speed changes during the ramp, and the least authority can
    then lie inside it (seed-7 case 83, docs/design.md). Reading the rows along the ramp
    fixed that case but was reverted: it moved the float32 test trajectory to where the
    float32 gradient is 12 % off its differences (docs/design.md).
    """
    b = report.bounds
    now = _bounds.intersect([r._replace(d=g) for r, g in zip(rows, gammas, strict=True)])
    ahead, _ = _jerk_rows_at(scaler, d_p, jnp.maximum(v_p, 0.0), st_p)
    pred = _bounds.intersect(ahead)
    # ... and at the speed the ramp ends with, ü·|ü|/(2J) on from v_p with the jerk J now
    # (seed-13 case 41927: a torque-rate row's U⁻ fell from −70 to −34 while ü fell from 3 to 0
    # and u̇ rose from 0.51 to 0.65; planned with U⁻ now, u̇ overshot R⁺ by 4 %)
    v_end = jnp.maximum(v_p + 0.5 * ddu * _ramp_duration(ddu, b.dddu_min, b.dddu_max), 0.0)
    at_end, _ = _jerk_rows_at(scaler, d_p, v_end, st_p)
    end = _bounds.intersect(at_end)
    lo, hi = b.dddu_min, b.dddu_max
    for iv in (now, pred, end):
        lo = jnp.where(iv.empty, lo, jnp.maximum(lo, iv.lo))
        hi = jnp.where(iv.empty, hi, jnp.minimum(hi, iv.hi))
    lo = jnp.where(ddu > 0, jnp.minimum(lo, 0.1 * b.dddu_min), b.dddu_min)
    hi = jnp.where(ddu < 0, jnp.maximum(hi, 0.1 * b.dddu_max), b.dddu_max)
    return report._replace(ramp_jerk=_bounds.Limit(lo, hi))


def resolve_crossed(bounds: Bounds) -> Bounds:
    """Safe behaviour on an empty acceleration interval (S⁻ > S⁺): some row is violated
    whatever the filter does, so it brakes: both sides become min(S⁺, 0) (the smaller bound,
    and never a forced acceleration, which made the motion run away when S⁺ > 0). Velocity
    and jerk pairs are resolved by the filter (midpoint)."""
    crossed = bounds.ddu_min > bounds.ddu_max
    s = jnp.minimum(bounds.ddu_max, 0.0)
    return bounds._replace(ddu_min=jnp.where(crossed, s, bounds.ddu_min),
                           ddu_max=jnp.where(crossed, s, bounds.ddu_max))


def _jerk_rows_at(scaler: Scaler, d, v, st):
    """Jerk-level rows at speed v as affine functions of ü, in closed form: (rows with their
    offset at ü = 0, the offsets' slopes β). Path rows lo ≤ u⃛ ≤ hi (β = 0), joint jerk
    f'·u⃛ + 3f''v·ü + f'''v³, tool jerk (the same with f' → g1), and (model-based, ``st``
    with rate terms) torque rate
    a1·u⃛ + β(v)·ü + γ(v) (:meth:`Robot.rate_at_speed`)."""
    lim, pl = scaler.limits, scaler.path_limits
    v_ = v[..., None]
    one = jnp.ones_like(v_)
    rows = [_bounds.Rows(_bounds.Kind.PATH, one, 0.0 * one, jnp.asarray(pl.dddu.lo)[..., None],
                         jnp.asarray(pl.dddu.hi)[..., None])]
    betas = [0.0 * one]
    if lim.qddd is not None:
        rows.append(_bounds.Rows(_bounds.Kind.JERK, d.f1, d.f3 * v_**3, lim.qddd.lo, lim.qddd.hi))
        betas.append(3.0 * d.f2 * v_)
    tl = scaler.tool_limits
    if tl is not None and tl.j is not None:
        t = d.tool
        rows.append(_bounds.Rows(_bounds.Kind.TOOL, t.g1, t.g3 * v_**3, tl.j.lo, tl.j.hi))
        betas.append(3.0 * t.g2 * v_)
    if st is not None and st.da1 is not None and lim.taud is not None:
        beta, gamma = scaler.robot.rate_at_speed(st, d, v)
        rows.append(_bounds.Rows(_bounds.Kind.TORQUE_RATE, st.a1, gamma, lim.taud.lo, lim.taud.hi))
        betas.append(beta)
    return rows, betas


def _authority_rows(scaler: Scaler, d, v, st):
    """The rows of :func:`_jerk_authority` at speed v (closed form, :func:`_jerk_rows_at`)."""
    rows, betas = _jerk_rows_at(scaler, d, v, st)
    k = jnp.maximum(scaler.jerk_margin, 0.0)
    margin = _margin_rows(rows[1:], betas[1:], [r.d for r in rows[1:]], k)
    off = scaler.jerk_margin < 0
    return [r._replace(lo=jnp.where(off, -jnp.inf, r.lo), hi=jnp.where(off, jnp.inf, r.hi)) for r in margin]


def _torque_rows(scaler: Scaler, d, v, st) -> list:
    """Model-based torque rows at speed v, τ = a1·ü + a2(v), in closed form from the speed
    terms (the a1, a2 of (22) that :meth:`Robot.terms` gives by two MJX evaluations)."""
    tau = scaler.limits.tau
    if st is None or tau is None:
        return []
    return [_bounds.Rows(_bounds.Kind.TORQUE, st.a1, scaler.robot.torque_at_speed(st, d, v), tau.lo, tau.hi)]


def _acc_interval(scaler: Scaler, d, v, st):
    """Acceleration interval along the path at speed v (model-based), for the feasibility test:
    joint acceleration, path and torque rows, and the jerk-margin rows."""
    _, _, acc, _ = _kinematic_levels(scaler, d, v, jnp.zeros_like(v))
    return _bounds.intersect(acc + _torque_rows(scaler, d, v, st) + _authority_rows(scaler, d, v, st))


def _speed_terms_pair(scaler: Scaler, d0, d1):
    """The speed terms at d0 and at d1, in one batched evaluation (one copy in the program)."""
    if not _has_speed_terms(scaler):
        return None, None
    both = jax.tree.map(lambda a, b: jnp.stack([a, b]), d0, d1)
    st = jax.vmap(lambda x: _speed_terms(scaler, x))(both)
    return jax.tree.map(lambda x: x[0], st), jax.tree.map(lambda x: x[1], st)


def _has_speed_terms(scaler: Scaler) -> bool:
    lim = scaler.limits
    return scaler.robot is not None and (lim.tau is not None or lim.taud is not None)


def _speed_terms(scaler: Scaler, d):
    if _has_speed_terms(scaler):
        return scaler.robot.speed_terms(d, rate=scaler.limits.taud is not None)
    return None


def _feasible_speed(scaler: Scaler, d, v_max, iters: int = 40, st=None):
    """Largest u̇ ≤ v_max keeping [−κm, κm] ⊂ [S⁻, S⁺] (see ``Scaler.feasibility_margin``).

    ``iters`` rounds in all: _EXP_ROUNDS on the exponent (u̇ = v_max·2^e, e ∈ [−2^_EXP_ROUNDS, 0])
    bracket the answer within a factor 2, the rest halve that bracket, so its relative
    error is at most 2^(_EXP_ROUNDS − iters) ≈ 5.8e-11 whatever v_max is (for answers above
    v_max·2^−64). A plain bisection of [0, v_max] errs by v_max·2^−iters: with torque limits
    and no velocity rows v_max is ``BIG`` = 1e10, and R̃⁺ of the paper's torque-only scaler
    came out up to 0.009 (0.39 %) low. Either way the result is on the feasible side.
    """
    v_max = jnp.clip(v_max, 0.0, _bounds.BIG)
    st = _speed_terms(scaler, d) if st is None else st
    zero = jnp.zeros_like(v_max)
    iv0 = _acc_interval(scaler, d, zero, st)
    m = scaler.feasibility_margin * jnp.maximum(jnp.minimum(-iv0.lo, iv0.hi), 0.0)

    def ok(v):
        iv = _acc_interval(scaler, d, v, st)
        return (iv.lo <= -m) & (iv.hi >= m) & ~iv.empty

    def halve_exponent(c):
        e_lo, e_hi = c
        e = (e_lo + e_hi) // 2
        good = ok(jnp.ldexp(v_max, e))
        return jnp.where(good, e, e_lo), jnp.where(good, e_hi, e)

    def body(c):
        lo, hi = c
        mid = 0.5 * (lo + hi)
        good = ok(mid)
        return jnp.where(good, mid, lo), jnp.where(good, hi, mid)

    n_exp = min(_EXP_ROUNDS, iters)
    floor = -(2**_EXP_ROUNDS)  # not tested: below v_max·2^floor nothing is known to be feasible
    e0 = jnp.zeros(jnp.shape(v_max), jnp.int32)
    e_lo, e_hi = _loops.rounds(n_exp, halve_exponent, (e0 + floor, e0))
    lo = jnp.where(e_lo > floor, jnp.ldexp(v_max, e_lo), zero)
    lo, _ = _loops.rounds(iters - n_exp, body, (lo, jnp.ldexp(v_max, e_hi)), unroll=4)
    v = jnp.where(ok(v_max), v_max, lo)
    # A near-stop point of the path (f' → 0 for every joint at one u): m grows like 1/|f'|
    # (the torque rows allow any ü when M f' → 0) while the torque-rate margin rows at speed
    # v allow ü only up to ~lim/((a1' + 2b)v), so the margin drives R̃⁺ to 0 at the point
    # and u stalls there (seed-16 cases 49822, 27188 of the property suite: u̇ = 0 for the
    # last 4.8 s, 4e-5 short of the point). The margin is then waived down to a creep speed,
    # where the rows themselves still admit ü = 0 (a nonempty interval holding 0).
    v_c = jnp.minimum(v_max, _CREEP)
    iv_c = _acc_interval(scaler, d, v_c, st)
    creep = (iv_c.lo <= 0.0) & (iv_c.hi >= 0.0) & ~iv_c.empty
    v = jnp.where(creep, jnp.maximum(v, v_c), v)
    return jnp.where(scaler.feasibility_margin < 0, v_max, v)


def _tag(binding: _bounds.Binding, i: int, where, kind, joint) -> _bounds.Binding:
    """Binding with bound i (the order of Bounds' fields) set to (kind, joint) where ``where``."""
    return _bounds.Binding(binding.kind.at[..., i].set(jnp.where(where, kind, binding.kind[..., i])),
                           binding.joint.at[..., i].set(jnp.where(where, joint, binding.joint[..., i])))


def _lower_du_max(report: BoundsReport, v, kind) -> BoundsReport:
    """R⁺ ← min(R⁺, v), tagging the binding kind where v is the smaller."""
    b = report.bounds
    return report._replace(bounds=b._replace(du_max=jnp.minimum(b.du_max, v)),
                           binding=_tag(report.binding, 1, v < b.du_max, int(kind), -1))


def _velocity_bound(scaler: Scaler, d, du, st):
    """R⁺ at path derivatives d: the velocity rows (kinematic, so the speed du only sets
    the shapes), lowered to the feasibility bound R̃⁺ (speed terms ``st``)."""
    _, vel, _, _ = _kinematic_levels(scaler, d, du, jnp.zeros_like(du))
    return _feasible_speed(scaler, d, _bounds.intersect(vel).hi, st=st)


def with_velocity_curve(scaler: Scaler, n: int = 512, refine: int = 8) -> Scaler:
    """``scaler`` with its ``velocity_curve``: R⁺ on a grid of n − 1 braking cells over
    [0, u_end], ``refine`` evenly spaced samples each ((n − 1)·refine + 1 values).

    The look-ahead's preview points lie at u + u̇·τ·(i/N)²: a dip of R⁺ narrower than their
    spacing is seen only when it is near, too late to brake for, and is found and lost
    again as the points slide (measured on a random RP spline: a feasibility dip 0.008
    wide in u, R⁺ 0.56 → 0.34, made the look-ahead's R⁺ jump between 0.34 and 0.50 from
    one step to the next; the motion ran into it at 0.46 and τ̇ went 12 % over). With the
    curve, every cell within the horizon is a braking target too, its value the least R⁺
    sampled on the part of it ahead. Dips narrower than a cell exist: where a joint
    reverses (f'ⱼ = 0), its acceleration row no longer depends on ü and bounds f''ⱼu̇² alone;
    in seed-18 case 53738 of the property suite, that and a torque-rate margin row just
    before a spline knot made R⁺ 0.608 over 0.001 of u, between two grid points 0.002
    apart where it was 0.642, and q̈ went 0.14 % of its range over. ``refine`` samples per
    cell find such dips without adding braking targets. Jittable and differentiable;
    compute it again (inside the traced function) when the limits, ψ or the model change.
    Cost: (n − 1)·refine + 1 feasibility searches once; per step, a minimum over each
    cell's samples and 3 × (128 + ⌈(n − 1)/8⌉) closed-form braking speeds (3(n − 1) for
    n ≤ 148): the 128 cells from u_{k+1} on one by one, those beyond in conservative
    blocks of 8 (``_curve_targets``).
    """
    if n < 2:
        raise ValueError(f"n: the velocity curve needs at least 2 points, got {n}")
    if not isinstance(refine, int) or refine < 1:
        raise ValueError(f"refine: expected an integer >= 1 (samples per cell), got {refine!r}")
    if jnp.ndim(scaler.path.u_end) != 0:
        raise ValueError("scaler: its path is a batch (u_end has shape "
                         f"{jnp.shape(scaler.path.u_end)}); call with_velocity_curve inside jax.vmap")
    u = _curve_grid(scaler, (n - 1) * refine + 1, jnp.result_type(scaler.path.u_end, float))

    def at(u_):
        d = path_derivatives(scaler.path, u_)
        return _velocity_bound(scaler, d, jnp.zeros_like(u_), _speed_terms(scaler, d))

    return dataclasses.replace(scaler, velocity_curve=jax.vmap(at)(u), curve_refine=refine)


def _curve_grid(scaler: Scaler, n: int, dtype):
    """The u of ``velocity_curve``'s samples: n evenly spaced in [0, u_end]."""
    return jnp.linspace(0.0, 1.0, n, dtype=dtype) * scaler.path.u_end


_CURVE_WINDOW = 128  # braking cells taken one by one from the cell holding u_{k+1} on
_CURVE_BLOCK = 8  # cells beyond the window: one conservative target per block of this many


def _curve_targets(scaler: Scaler, u_next, u_last):
    """Braking targets of ``scaler.velocity_curve``: each cell [u_j, u_{j+1}] (``curve_refine``
    samples apart) ahead of u_{k+1} and starting before u_last gives (position
    max(u_j, u_{k+1}), the position whose preview-point authority applies, the least R⁺
    sampled in it ahead of u_{k+1} — and, in the cell holding u_{k+1}, R⁺ interpolated
    there —, active). With one sample per cell: the smaller end.

    On a grid of more than ``_CURVE_WINDOW`` + ⌈cells/``_CURVE_BLOCK``⌉ cells, only the
    ``_CURVE_WINDOW`` cells from the one holding u_{k+1} on are targets one by one; the
    active cells beyond form one target per block of ``_CURVE_BLOCK``: the least of their
    values, at the nearest of their positions, with the authority of the farthest. Braking
    to it is then no faster than braking to each of them (the braking speed grows with the
    target, the distance and the authority, and the authority is a prefix minimum along the
    preview points). So the targets are exact while the horizon ends inside the window
    (~60 of the 511 cells of a 512-point curve on the RP ellipse), conservative beyond; and
    a step evaluates 128 + 64 braking speeds per plan instead of 511.
    """
    c, k = scaler.velocity_curve, scaler.curve_refine
    uf = _curve_grid(scaler, c.shape[-1], c.dtype)
    ug = uf[::k]
    m = ug.shape[0] - 1
    # A cell wholly ahead of u_{k+1} targets its least sample (independent of the state);
    # only the cell holding u_{k+1} is masked, on its k + 1 samples, and takes R⁺
    # interpolated at u_{k+1} (the same pair of samples as on the whole grid). Cells wholly
    # behind u_{k+1} have no sample ahead: +inf (and not active).
    cells = jnp.minimum(jnp.min(c[:-1].reshape(-1, k), axis=1), c[k::k])
    j = jnp.sum(ug[1:-1] <= u_next)  # the cell holding u_{k+1} (or the last cell)
    uc, cc = lax.dynamic_slice_in_dim(uf, j * k, k + 1), lax.dynamic_slice_in_dim(c, j * k, k + 1)
    mine = jnp.minimum(jnp.min(jnp.where(uc > u_next, cc, jnp.inf)), jnp.interp(u_next, uc, cc))
    n_blocks = -(-m // _CURVE_BLOCK)
    windowed = m > _CURVE_WINDOW + n_blocks
    s = jnp.minimum(j, m - _CURVE_WINDOW) if windowed else 0  # the window's first cell
    width = _CURVE_WINDOW if windowed else m
    lo, hi = lax.dynamic_slice_in_dim(ug, s, width), lax.dynamic_slice_in_dim(ug, s + 1, width)
    val = lax.dynamic_slice_in_dim(cells, s, width)
    here = (lo <= u_next) & (hi > u_next)
    val = jnp.where(here, mine, jnp.where(hi > u_next, val, jnp.inf))
    active = (hi > u_next) & (lo <= u_last)
    pos = jnp.maximum(lo, u_next)
    if not windowed:
        return pos, pos, val, active
    e = s + _CURVE_WINDOW  # the first cell beyond the window (> j: wholly ahead of u_{k+1})
    pad = n_blocks * _CURVE_BLOCK - m
    blocks = lambda x, fill: jnp.concatenate([x, jnp.full((pad,), fill, x.dtype)]).reshape(n_blocks, -1)  # noqa: E731
    start = blocks(ug[:-1], jnp.inf)
    ok = (jnp.arange(n_blocks * _CURVE_BLOCK).reshape(n_blocks, -1) >= e) & (start <= u_last)
    b_val = jnp.min(jnp.where(ok, blocks(cells, jnp.inf), jnp.inf), axis=1)
    b_active = jnp.any(ok, axis=1)
    b_pos = jnp.min(jnp.where(ok, start, u_last), axis=1)  # the nearest of its cells
    b_auth = jnp.max(jnp.where(ok, start, b_pos[:, None]), axis=1)  # the farthest
    return (jnp.concatenate([pos, b_pos]), jnp.concatenate([pos, b_auth]),
            jnp.concatenate([val, b_val]), jnp.concatenate([active, b_active]))


def _brake_distance(v, w, A, J):
    """Distance of the minimum-time jerk-limited velocity change v → w ≤ v, a = 0 at ends."""
    x = jnp.maximum(v - w, 0.0)
    plateau = x >= A * A / J
    ramp = (x > 0) & ~plateau
    t_ramp = jnp.where(ramp, 2.0 * jnp.sqrt(jnp.where(ramp, x, 1.0) / J), 0.0)  # finite derivatives
    t = jnp.where(plateau, x / A + A / J, t_ramp)
    return 0.5 * (v + w) * t


def _brake_speed(w, delta, A, J):
    """The v ≥ w with _brake_distance(v, w; A, J) = delta ≥ 0, in closed form (x = v − w).

    Plateau (x ≥ A²/J, i.e. delta ≥ (2w + A²/J)·A/J): (2w + x)(x/A + A/J)/2 = delta, a
    quadratic in x (its positive root, in the cancellation-free form). Ramp: with y = √x,
    y³ + 2w·y − delta·√J = 0, a depressed cubic with one real root (Cardano, then two Newton
    steps against the cancellation of its two terms when w ≫ delta).
    """
    d = jnp.maximum(delta, 0.0)
    a2 = 0.5 / A
    b = 0.5 * A / J + w / A
    c = w * A / J - d
    x_plateau = 2.0 * -c / (b + jnp.sqrt(jnp.maximum(b * b - 4.0 * a2 * c, 0.0)))
    p, s = 2.0 * w, 0.5 * d * jnp.sqrt(J)
    r = jnp.cbrt(s + jnp.sqrt(s * s + (p / 3.0) ** 3))
    y = jnp.where(r > 0, r - p / (3.0 * jnp.where(r > 0, r, 1.0)), 0.0)
    for _ in range(2):
        den = 3.0 * y * y + p
        y = jnp.where(den > 0, y - (y * y * y + p * y - 2.0 * s) / jnp.where(den > 0, den, 1.0), y)
    plateau = d >= (2.0 * w + A * A / J) * A / J
    return w + jnp.where(plateau, x_plateau, jnp.maximum(y, 0.0) ** 2)


@jax.custom_jvp
def _max_speed_to_brake(w, delta, A, J):
    """Largest v with _brake_distance(v, w) ≤ delta (:func:`_brake_speed`; the distance is
    monotone in v).

    Its derivative (the rule below) is the implicit one of D(v, w; A, J) = delta at the
    root, and dv = dw where the root is v = w (delta = 0, where D's derivative in v is
    infinite). A custom rule, so that the value alone (no derivative asked) costs only the
    closed form.
    """
    return _brake_speed(w, delta, A, J)


@_max_speed_to_brake.defjvp
def _max_speed_to_brake_jvp(primals, tangents):
    w, delta, A, J = primals
    dw, d_delta, dA, dJ = tangents
    v = _brake_speed(w, delta, A, J)
    active = v - w > 1e-9 * jnp.maximum(1.0, w)
    v_eval = jnp.where(active, v, w + 1.0)  # keeps D's derivatives finite where unused
    _, d_rest = jax.jvp(lambda w_, A_, J_: _brake_distance(v_eval, w_, A_, J_), (w, A, J), (dw, dA, dJ))
    _, d_v = jax.jvp(lambda v_: _brake_distance(v_, w, A, J), (v_eval,), (jnp.ones_like(v_eval),))
    dv = (d_delta - d_rest) / jnp.where(active, d_v, 1.0)
    return v, jnp.where(active, dv, jnp.broadcast_to(dw, jnp.shape(dv)))


def _lookahead(scaler: Scaler, u, du, ddu, report: BoundsReport, d_now, st_now, watch=None) -> BoundsReport:
    """Lower R⁺ so that braking can still meet the velocity bound ahead (preview).

    The velocity bound w_i = R⁺(u_i) is evaluated at N preview points u_i = u + u̇·τ·(i/N)²
    (w = 0 at the path end u_end, where the motion must stop).
    With a braking deceleration A and jerk J, times ``lookahead_safety``, the distance to
    brake from v to w (acceleration 0 at both ends) is (v + w)/2·t with t the duration of
    the symmetric jerk-limited velocity change; R⁺ is lowered to the largest v that brakes
    to every w_i within u_i − u. A is the smallest −S⁻ found now and at the preview points,
    at the speed braking passes them with (≤ min(w_i, u̇)): acceleration, torque and
    jerk-margin rows. J is the smallest jerk authority of both signs now and at the preview
    points with ü at 0 and at −A (the jerk-level rows are affine in ü, so these are the
    extremes): joint jerk, path and, in closed form from the speed terms, torque-rate rows.
    Where deep braking leaves little jerk, plans with A/2 and A/4 are tried too.

    The filter may raise u̇ up to the bound found, and braking that starts faster passes
    the points faster, where near the maximum-velocity curve the authority is smaller: a
    bound v found with the authorities taken at speeds up to a cap c holds for every speed
    up to min(c, v). The cap is therefore searched: the braking bound v(c) is found at
    c = the peak speed, then at c = that bound (both on the preview points only), a secant
    step between the two estimates the c where v(c) = c, and the bound returned is
    min(c, v(c)) there, the velocity curve's targets included.

    A positive acceleration ü cannot be removed at once: braking can only start after the
    ramp ü → 0 (t₀ = ü/J), over which u advances by s₀ = u̇t₀ + üt₀²/2. The braking
    distances are therefore measured from u + s₀, and the bound at u + s₀ itself is one more
    preview point: the filter's velocity guard assumes a constant R⁺, so a falling R⁺ is
    handed to it at the value it will have when braking can begin.

    ``watch``: the u where the ramp's anticipated S⁺ was tightest at the last step, read
    again with the ramp's points while it lies inside the ramp (see below); the report's
    ``watch`` is where it is tightest now.
    """
    n = scaler.lookahead_points
    b = report.bounds
    # The preview geometry (where the points lie, the ramp shift s₀) depends on the current
    # u̇, ü; that dependence is cut from the gradient: through the filter's velocity guard
    # (∂ü_{k+1}/∂R⁺ = 1/(5T)-like gains) it forms a tangent feedback loop that grows without
    # bound along a trajectory (measured: d mean(u)/dψ = −291 against +0.51 by differences
    # over 1200 steps) although the value itself is stable. Gradients in ψ, the limits and
    # the path still flow through the bounds at the preview points (a relaxation, see docs).
    du, ddu = lax.stop_gradient(du), lax.stop_gradient(ddu)
    u_end = jnp.asarray(scaler.path.u_end, u.dtype)
    tiny = jnp.asarray(1e-6, u.dtype)
    a_pos, v0 = jnp.maximum(ddu, 0.0), jnp.maximum(du, 0.0)

    def ramp(jerk_lo):  # the ramp ü → 0: jerk (times the safety), duration, distance, peak speed
        J = jnp.maximum(scaler.lookahead_safety * -jerk_lo, tiny)
        t = a_pos / J
        return J, t, v0 * t + 0.5 * a_pos * t * t, v0 + 0.5 * a_pos * t

    J_now, t0, s0, v_peak = ramp(report.ramp_jerk.lo)
    # R⁺ bounds u̇_{k+1}, the speed at u_{k+1}: distances are measured from there (predictive)
    u_next = u + scaler.dt * du + 0.5 * scaler.dt**2 * ddu if scaler.predictive else u

    # The ramp ü → 0 itself crosses [u_{k+1}, u + s₀] at speeds up to the peak the guard
    # plans to reach at R⁺: the velocity bound there caps R⁺ too (measured on a random RP
    # spline: the minimum of a joint-velocity R⁺ lay inside the ramp, between the preview
    # points, and q̇ went 0.13 % over).
    # The acceleration interval there (at the peak speed) bounds ü now as at the preview
    # points below: S⁺ can fall within the ramp, before the first preview point at u + s₀
    # (seed-11 case 8008: S⁺ of a torque-rate margin row fell 3.38 → 2.58 within 0.01 of u
    # while s₀ ≈ 0.06; ü, braked with U⁻ ≈ −66, lagged, U⁻ turned positive and τ̇ went 14 % over).
    # And the jerk the ramp can count on: the jerk interval at each point, at the ü and speed
    # the ramp has there, and at its end (ü = 0, the peak speed). Along the ramp u̇ rises
    # while ü falls, so the least authority can lie inside it, and past a spline knot the
    # rows change (f''' jumps). Measured on random RP splines (seed 16): a torque-rate row's
    # U⁻ went −78 → −73 → −99 over a ramp from ü = 5.9, and in another case fell from −68
    # to −46 at a knot the ramp crossed; planned with the jerk now, q̇ went 0.18 % and 0.62 %
    # over. The ramp is then planned with the least of them (``ramp_jerk``, also the
    # filter's velocity guard's), and its length and the preview points follow.
    def terms_at(ui_):
        d = path_derivatives(scaler.path, ui_)
        return d, _speed_terms(scaler, d)

    def jerk_at(d, st, v_, a_):
        rows, betas = _jerk_rows_at(scaler, d, v_, st)
        return _bounds.intersect([r._replace(d=r.d + bt * a_) for r, bt in zip(rows, betas, strict=True)])

    def speed_at(d, st):
        iv = _acc_interval(scaler, d, v_peak, st)
        return _velocity_bound(scaler, d, du, st), iv.hi, iv.empty, iv.joint_hi

    ramp_frac = jnp.arange(1, _RAMP_POINTS + 1, dtype=u.dtype) / _RAMP_POINTS  # the last: the ramp's end
    u_ramp = jnp.minimum(u_next + jnp.maximum(u + s0 - u_next, 0.0) * ramp_frac, u_end)
    a_ramp = a_pos * (1.0 - ramp_frac)
    v_ramp = v0 + a_pos * t0 * (ramp_frac - 0.5 * ramp_frac**2)
    # The ramp's points lie at fixed fractions of [u_{k+1}, u + s₀] and slide with u and s₀:
    # a dip of S⁺ between u_{k+1} and the first of them is lost once that point has slid
    # past it, and S⁺ rises back before u gets there (seed-18 cases 20891, 34144 of the
    # property suite: a torque-rate margin row's S⁺ along the path dipped to 1.0 about 0.01
    # ahead while the first point, 0.014 ahead, moved on; S⁺ rose 1.7 → 2.7 within two
    # periods, the filter raised ü with U⁺ ≈ 108 and could bring it down with U⁻ ≈ −41 only,
    # the row's offset passed its limit at the dip and τ̇ went 4–6 % over). The point where
    # S⁺ was tightest at the last step (``watch``) is read again until u passes it.
    if watch is not None:
        w_u = lax.stop_gradient(jnp.asarray(watch, u.dtype))
        live = (w_u > u_next) & (w_u < u + s0)
        u_ramp = jnp.concatenate([u_ramp, jnp.where(live, w_u, u_ramp[:1])])
    d_all, st_all = jax.vmap(terms_at)(u_ramp)
    ends = lambda x: x[:_RAMP_POINTS]  # noqa: E731
    d_ramp, st_ramp = jax.tree.map(ends, d_all), jax.tree.map(ends, st_all)
    r_jerk = jax.vmap(jerk_at)(d_ramp, st_ramp, v_ramp, a_ramp)
    # velocity and S⁺ at the 3 points inside the ramp (and S⁺ at the watch point, at the peak
    # speed as inside the ramp); at its end the jerk only
    inner = lambda x: jnp.concatenate([x[:_RAMP_POINTS - 1], x[_RAMP_POINTS:]])  # noqa: E731
    w_ramp, r_hi, r_empty, r_jhi = jax.vmap(speed_at)(jax.tree.map(inner, d_all), jax.tree.map(inner, st_all))
    u_ramp = inner(u_ramp)
    if watch is not None:
        w_ramp, r_empty = w_ramp[:-1], r_empty.at[-1].set(r_empty[-1] | ~live)
    w_ramp = jnp.min(w_ramp)
    rj = report.ramp_jerk
    inside = jnp.max(jnp.where(r_jerk.empty, -jnp.inf, r_jerk.lo))
    ramp_lo = jnp.where(ddu > 0, jnp.minimum(jnp.maximum(rj.lo, inside), 0.1 * b.dddu_min), rj.lo)
    report = report._replace(ramp_jerk=rj._replace(lo=ramp_lo))
    J_now, t0, s0, v_peak = ramp(ramp_lo)

    frac = (jnp.arange(0, n + 1, dtype=u.dtype) / n) ** 2  # dense near u: a falling bound
    delta = s0 + jnp.maximum(du, 1e-3) * scaler.lookahead_horizon * frac
    ui = jnp.minimum(u + delta, u_end)
    delta = jnp.maximum(ui - u_next - s0, 0.0)

    def point_terms(ui_):  # what does not depend on the speed braking passes a point with
        d = path_derivatives(scaler.path, ui_)
        st = _speed_terms(scaler, d)
        # acceleration interval at the peak speed: at point 0 (u + s₀) it is where ü > 0
        # will have been ramped to 0
        peak = _acc_interval(scaler, d, v_peak, st)
        return d, st, _velocity_bound(scaler, d, du, st), (peak.hi, peak.joint_hi)

    d_pts, st_pts, w, (peak_hi, peak_joint) = jax.vmap(point_terms)(ui)
    w = jnp.where(ui >= u_end, 0.0, w)  # the path ends: the motion must stop at u_end
    w = jnp.maximum(w, 0.0)
    rows_now, betas_now = _jerk_rows_at(scaler, d_now, jnp.maximum(du, 0.0), st_now)
    safety = scaler.lookahead_safety
    per_point = jnp.ones(ui.shape + (1,), du.dtype)
    curve = scaler.velocity_curve is not None
    if curve:  # the grid segments in the horizon, each with the authority of the preview points before it
        pos, pos_auth, w_g, on = _curve_targets(scaler, u_next, ui[-1])
        idx = jnp.clip(jnp.searchsorted(ui, pos_auth, method="compare_all"), 0, n)
        d_g = jnp.where(on, jnp.maximum(pos - u_next - s0, 0.0), 0.0)  # in the ramp: distance 0
        w_g = jnp.where(on, jnp.maximum(w_g, 0.0), 1.0)

    def braking(v_cap, with_curve):
        """The largest speed at u_{k+1} that brakes to every target, with the authorities
        at the preview points taken at the speed braking passes them with: at most their
        w and ``v_cap``, the highest speed the motion can have when braking starts."""
        def at(d, st, w_):
            # joint acceleration, path and torque rows (speed terms already evaluated) and
            # the jerk-level rows as affine functions of ü
            s = jnp.minimum(w_, v_cap)
            rows, betas = _jerk_rows_at(scaler, d, s, st)
            iv = _acc_interval(scaler, d, s, st)
            return iv.lo, [tuple(r[1:]) for r in rows], betas, (iv.hi, iv.empty, iv.joint_lo, iv.joint_hi)

        s_lo, arrays, betas, acc = jax.vmap(at)(d_pts, st_pts, w)
        rows = [_bounds.Rows(r.kind, *a) for r, a in zip(rows_now, arrays, strict=True)]
        # Braking to point i crosses only the points before it: its deceleration A_i and jerk
        # J_i are the smallest authorities now and over points 0…i (prefix minima).
        A = jnp.maximum(safety * jnp.minimum(-b.ddu_min, lax.cummin(-s_lo, axis=0)), tiny)

        # Jerk authority of both signs while ü runs between 0 and −A: the rows are affine in
        # ü, so the interval's ends are extreme at ü = 0 or ü = −A (now and at the preview
        # points; point j ≤ i evaluated at its own A_j ≥ A_i covers [−A_i, 0]). A deep
        # deceleration can leave little jerk (a torque-rate row's β·ü term): plans with A/2
        # and A/4 are tried too, and the fastest kept.
        def authority(a):  # a: (n + 1,) accelerations, one per preview point
            a_ = a[:, None]
            ahead = [r._replace(d=r.d + bt * a_) for r, bt in zip(rows, betas, strict=True)]
            now = [r._replace(c=r.c * per_point, d=r.d + bt * a_)
                   for r, bt in zip(rows_now, betas_now, strict=True)]
            iv, iv_now = _bounds.intersect(ahead), _bounds.intersect(now)
            return jnp.minimum(jnp.minimum(-iv.lo, iv.hi), jnp.minimum(-iv_now.lo, iv_now.hi))

        j0 = authority(jnp.zeros_like(A))
        v = jnp.zeros_like(du)
        for frac in (1.0, 0.5, 0.25):
            A_c = frac * A
            J_c = jnp.minimum(-b.dddu_min, lax.cummin(jnp.minimum(j0, authority(-A_c)), axis=0))
            J_c = jnp.maximum(safety * J_c, tiny)
            v_c = jnp.min(_max_speed_to_brake(w, delta, A_c, J_c))
            if with_curve:
                v_g = _max_speed_to_brake(w_g, d_g, A_c[idx], J_c[idx])
                v_c = jnp.minimum(v_c, jnp.min(jnp.where(on, v_g, jnp.inf)))
            v = jnp.maximum(v, v_c)
        return v, s_lo, acc

    # The cap of the speeds braking passes the points with (see the docstring). With the
    # authorities at the speed now alone, the bound fell from 0.79 to 0.70 as u̇ rose from
    # 0.748 to 0.754 on a Panda spline (jerk not binding); the filter, free to switch ü
    # every period, chattered about u̇ = 0.75 above it, crossed the maximum-velocity curve
    # and q̈ went 2.7 × its range over. Capped at the first bound (two passes), the row
    # took 1.111 × TOPP-RA's time; with the secant step, 1.055. The first two passes leave
    # out the curve's targets (most of a pass's cost): they only place the cap.
    v1, _, _ = braking(v_peak, False)
    c1 = jnp.maximum(v_peak, v1)
    v2, _, _ = braking(c1, False)
    g0, g1 = v1 - v_peak, jnp.minimum(v2, c1) - c1
    den = g0 - g1
    # within [v_peak, c₁] (den > 0 only when g₀ ≥ 0 ≥ g₁); the clip only guards rounding
    c2 = jnp.where(den > 1e-12, v_peak + g0 * (c1 - v_peak) / jnp.where(den > 1e-12, den, 1.0), c1)
    c2 = jnp.clip(c2, v_peak, c1)
    v3, s_lo, (s_hi_i, s_empty, s_jlo, s_jhi) = braking(c2, curve)
    v = jnp.minimum(c2, v3)
    v = jnp.where(s0 > 0, jnp.minimum(v, w_ramp), v)
    # Anticipation along the path (cf. _jerk_authority, which anticipates in u̇ only): while
    # ü > 0 is ramped to 0, u reaches u + s₀ at the peak speed; the acceleration rows there
    # bound ü now (never below 0). Measured on random RP splines: a torque row's S⁺ fell
    # with u faster than the torque-rate-limited ü could follow, τ 2 % over its limit.
    s_hi = jnp.maximum(peak_hi[0], 0.0)
    use = (ddu > 0) & (s_hi < b.ddu_max) & (scaler.jerk_margin >= 0)
    s_hi, j_hi = jnp.where(use, s_hi, b.ddu_max), jnp.where(use, peak_joint[0], -1)
    # ... and at every preview point: the acceleration interval there (at the speed braking
    # passes it with), widened by what the ramp jerk can change ü by before u gets there,
    # bounds ü now, again only towards 0. Its jerk-margin rows jump where f''' jumps (a
    # spline knot): measured on random RP splines, a joint-jerk row's U⁺ fell from +29 to
    # −12 at a knot while ü sat at −3.9 near S⁻, and q⃛ went 3.8 % over.
    reach = (ui - u_next) / jnp.maximum(du, 1e-3)  # time to reach each point at the current speed
    # The bound at a point may hold from just past the point before it on (a spline knot
    # between two points: the margin rows jump with f'''), so each point's interval is widened
    # by the ramp jerk over the time to reach the point before it (seed-16 case 41162: a knot
    # 0.0056–0.0127 ahead, between points 2 and 3, raised S⁻ from −2.2 to −1.0; seen by point
    # 2 only 7 periods before the knot, ü could not be raised in time, q⃛ 1.2 % over).
    # Point 0 lies at u + s₀, behind u_{k+1} when s₀ = 0: its reach is negative, and a negative
    # slack moved S⁻ there above the point's own value (seed-21 case 57 of the Panda suite:
    # U⁺ ≈ 800 raised S⁻ to 0 while R⁺ fell below u̇; braking was blocked, the interval
    # emptied at a joint reversal and q̈ went 46 % of its range over). Reach is never negative.
    reach = jnp.maximum(jnp.concatenate([reach[:1], reach[:-1]]), 0.0)
    slack = safety * reach
    ok = ~s_empty & (scaler.jerk_margin >= 0)
    cap_lo = jnp.where(ok, s_lo - slack * report.ramp_jerk.hi, -jnp.inf)
    # S⁺ also at the points inside the ramp, reached no sooner than at the peak speed
    r_slack = safety * (u_ramp - u_next) / jnp.maximum(v_peak, 1e-3)
    r_ok = ~r_empty & (scaler.jerk_margin >= 0) & (s0 > 0)
    hi_all, slack_all = jnp.concatenate([s_hi_i, r_hi]), jnp.concatenate([slack, r_slack])
    cap_hi = jnp.where(jnp.concatenate([ok, r_ok]), hi_all + slack_all * -report.ramp_jerk.lo, jnp.inf)
    s_jhi = jnp.concatenate([s_jhi, r_jhi])
    i_hi, i_lo = jnp.argmin(cap_hi), jnp.argmax(cap_lo)
    if watch is not None:  # where the ramp's S⁺ (its points and the watch point) is tightest now
        cap_r = cap_hi[n + 1:]
        i_r = jnp.argmin(cap_r)
        report = report._replace(watch=lax.stop_gradient(jnp.where(cap_r[i_r] < jnp.inf, u_ramp[i_r], jnp.inf)))
    ant_hi = jnp.maximum(cap_hi[i_hi], jnp.maximum(b.ddu_min, 0.0))
    ant_lo = jnp.minimum(cap_lo[i_lo], jnp.minimum(b.ddu_max, 0.0))
    use_hi = ant_hi < s_hi
    s_hi, j_hi = jnp.where(use_hi, ant_hi, s_hi), jnp.where(use_hi, s_jhi[i_hi], j_hi)
    use_lo = ant_lo > b.ddu_min
    s_lo_new = jnp.where(use_lo, ant_lo, b.ddu_min)
    feas = int(_bounds.Kind.FEASIBILITY)
    binding = _tag(_tag(report.binding, 3, use | use_hi, feas, j_hi), 2, use_lo, feas, s_jlo[i_lo])
    report = report._replace(bounds=b._replace(ddu_max=s_hi, ddu_min=s_lo_new), binding=binding)
    return _lower_du_max(report, v, _bounds.Kind.LOOKAHEAD)


def reference_at(time_law: TimeLaw, t, u_end) -> Reference:
    """Reference sample of the time law, saturated at the path end u_end."""
    r = evaluate_time_law(time_law, t)
    past = r.u >= u_end
    zero = jnp.zeros_like(r.u)
    return Reference(
        jnp.where(past, u_end, r.u),
        jnp.where(past, zero, r.du),
        jnp.where(past, zero, r.ddu),
        jnp.where(past, zero, r.dddu),
    )


def scaler_step(scaler: Scaler, state: ScalerState, reference: Reference, measurement=None):
    """One online scaling step: bounds at the current state, filter, path generator.

    Returns (next state, :class:`Sample` at the current time).
    """
    fs = state.filter
    report: BoundsReport
    report, d, extra = estimate_bounds(scaler, fs.u, fs.du, fs.ddu, measurement,
                                     jnp.asarray(state.watch, fs.u.dtype))
    # The filter state's dtype is the scaler's working precision.
    cast = lambda tree: jax.tree.map(lambda x: jnp.asarray(x, fs.u.dtype), tree)  # noqa: E731
    reference = cast(reference)
    # A non-finite reference (a time-law generator fault) is replaced by a stop at the
    # current u (u_d = u, derivatives 0): the filter brakes within its bounds. Flagged.
    finite = lambda tree: jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in tree]))  # noqa: E731
    ref_ok = finite(reference)
    zero = jnp.zeros_like(fs.u)
    reference = jax.tree.map(lambda r, h: jnp.where(ref_ok, r, h), reference, Reference(fs.u, zero, zero, zero))
    bounds_ok = finite(report.bounds)
    T = jnp.asarray(scaler.dt, fs.u.dtype)
    bounds = cast(resolve_crossed(report.bounds))
    # Ṙ⁺ for the velocity guard: the fall of R⁺ over the last step, no faster than S⁻ allows
    # (the guard could not follow it anyway), and only where it also fell the step before
    # (the smaller of the two falls): a single-step drop or a bound that jitters is not
    # extrapolated (measured: extrapolating every fall stalled a random RP case 1.5e-7 short
    # of the path end under an R⁺ alternating 0 / 4e-4).
    r_now, r_prev = bounds.du_max, jnp.asarray(state.du_max, fs.u.dtype)
    known = (r_prev < _bounds.BIG) & (r_now < _bounds.BIG)
    fall = jnp.where(known, (jnp.minimum(r_now, _bounds.BIG) - jnp.minimum(r_prev, _bounds.BIG)) / T, 0.0)
    fall = jnp.clip(fall, jnp.minimum(jnp.maximum(bounds.ddu_min, -_bounds.BIG), 0.0), 0.0)
    rate = jnp.maximum(fall, jnp.asarray(state.du_max_rate, fs.u.dtype))
    # Whatever binds R⁺, the look-ahead's braking curve included (64 random RP cases, median
    # traversal time 2.459 s against 2.357 s without the rate: the lag had let the motion
    # ride above R⁺; leaving the look-ahead's R⁺ out gave back 2.357 s with a q̇ excess of
    # 1.1e-3 and a q⃛ excess of 3.9e-3 of the range, using the rate only while u̇ is above R⁺
    # gave the q̇ excess back at 2.458 s).
    nxt = filter_step(fs, reference, bounds, T, du_max_rate=rate, ramp_jerk=cast(report.ramp_jerk))
    watch = state.watch if report.watch is None else report.watch
    j = nxt.dddu
    u_end = jnp.asarray(scaler.path.u_end, fs.u.dtype)
    du_, ddu_, j_ = fs.du[..., None], fs.ddu[..., None], j[..., None]
    tol = 1e-9 if fs.u.dtype == jnp.float64 else 1e-5
    sample = Sample(
        t=state.t,
        u=fs.u,
        du=fs.du,
        ddu=fs.ddu,
        dddu=j,
        q=d.f,
        dq=d.f1 * du_,
        ddq=d.f2 * du_**2 + d.f1 * ddu_,
        dddq=d.f3 * du_**3 + 3.0 * d.f2 * du_ * ddu_ + d.f1 * j_,
        reference=reference,
        bounds=report.bounds,
        binding=report.binding,
        empty=report.empty,
        done=fs.u >= u_end - tol * jnp.maximum(1.0, jnp.abs(u_end)),
        bad=jnp.stack([~ref_ok, ~bounds_ok]),
        extra=None if extra is None else Torques(extra.a1 * ddu_ + extra.a2, extra.a1 * j_ + extra.b2),
    )
    t_next, t_error = advance_clock(state, scaler.dt)
    return ScalerState(t_next, nxt, r_now, fall, watch, t_error), sample


class Torques(NamedTuple):
    """Generalised force τ and its rate τ̇ at a sample (robot given, torque rows active)."""

    tau: Array
    dtau: Array


class Trajectory(NamedTuple):
    """A scaled trajectory: :class:`Sample` fields stacked along time, plus summaries."""

    samples: Sample
    traversal_time: Array  # first t at which u reached u_end (inf if never)
    any_empty: Array  # some bound interval was empty somewhere
    any_bad: Array  # some sample had a non-finite reference or bound (Sample.bad)


def compile_step(scaler: Scaler, state: ScalerState | None = None, measurement=None):
    """:func:`scaler_step` for a control loop: the scaler checked once and closed over, the
    step compiled ahead of time (``jax.jit(...).lower(...).compile()``).

    Returns ``step(state, reference)`` (or ``step(state, reference, measurement)`` when an
    example ``measurement`` is given) → (next state, :class:`Sample`). A call neither
    flattens the scaler's pytree nor looks up a jit cache: 1.7× (7-DOF arm) to 3.1× (RP
    robot) faster per call than ``jax.jit(scaler_step)(scaler, state, reference)`` on a
    2-core CPU (docs/benchmarks.md, "Online step latency"). ``state`` is the example the
    program is compiled for (default ``scaler_init(scaler)``; pass
    ``scaler_init(scaler, jnp.float32(0))`` for float32); later states must have its dtypes,
    and ``reference`` is a :class:`Reference` of scalars (Python or NumPy floats, or arrays).
    """
    check_scaler(scaler)
    state = scaler_init(scaler) if state is None else state
    ref = Reference(*(jnp.zeros((), state.filter.u.dtype) for _ in range(4)))
    args = (state, ref) if measurement is None else (state, ref, measurement)
    return jax.jit(lambda s, r, *m: scaler_step(scaler, s, r, *m)).lower(*args).compile()


def scale(scaler: Scaler, time_law: TimeLaw, n_steps: int, u0=0.0, t0=0.0) -> Trajectory:
    """Scale ``time_law`` along ``scaler.path`` for ``n_steps`` control periods.

    A ``lax.scan`` of :func:`scaler_step`; the reference is the time law saturated at the
    path end. Jit with ``n_steps`` static: ``jax.jit(scale, static_argnums=2)``.
    """
    check_scaler(scaler)
    check_time_law(time_law)
    check_finite("u0", u0)
    check_finite("t0", t0)
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ValueError(f"n_steps: must be a positive int (static under jit), got {n_steps!r}")
    dtype = jnp.result_type(u0, float)
    state = tied_state(scaler_init(scaler, jnp.asarray(u0, dtype), t0=t0), _loops.tie_to(scaler, time_law, u0))
    u_end = scaler.path.u_end

    def body(st, _):
        ref = reference_at(time_law, st.t, u_end)
        return scaler_step(scaler, st, ref)

    _, samples = lax.scan(body, state, None, length=n_steps)
    t_done = jnp.where(samples.done, samples.t, jnp.inf)
    return Trajectory(samples, jnp.min(t_done, axis=0), jnp.any(samples.empty, axis=(0, -1)),
                      jnp.any(samples.bad, axis=(0, -1)))
