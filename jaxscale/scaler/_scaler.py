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
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._util import loops
from .._util.checks import check_finite
from ..bounds import (
    BIG,
    Binding,
    Bounds,
    BoundsReport,
    JointLimits,
    PathLimits,
    ToolLimits,
    estimate_bounds,
    resolve_crossed,
)
from ..filter import FilterState, filter_init, filter_step
from ..path import Path
from ..timelaw import Reference, TimeLaw, check_time_law, reference_at
from ._validate import check_scaler

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class Scaler:
    """Configuration of the online scaler (a pytree: arrays are leaves, ints are static).

    Attributes:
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
        docs/theory/bounds.md §5). Without it, the f''u̇² and Coriolis terms can make S⁻ > 0 at high
        speed: the filter could then only accelerate.
      jerk_margin: κ_j ∈ [0, 1), or negative to switch it off: the fraction of each two-sided
        jerk-level limit (joint jerk, torque rate) kept free at u⃛ = 0, which bounds ü (the
        thesis' thresholds Ũ on the jerk bounds, :func:`~jaxscale.bounds._authority.jerk_authority`). Without it, the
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
      curve_terms: the speed terms on the velocity curve's cell ends
        (:class:`~jaxscale.bounds._curve.TermTable`), set with it where torque rows are on:
        the look-ahead reads R⁺ and the speed terms at its preview and ramp points from the
        two (the per-path plan) instead of searching and evaluating the dynamics there. Build
        both again (:func:`with_velocity_curve`, inside the traced function) when the path,
        the limits, ψ or the model change.
      curve_psi: the ψ the plan was built for (set by :func:`with_velocity_curve`; None: the
        scaler's own). Where ψ is lowered below it online, the look-ahead reads the curve times
        ψ/curve_psi, a lower bound of the curve at the new ψ (R⁺ = min(ψ·R_vel, R̃⁺) with R̃⁺
        independent of ψ): it brakes for the new velocity limits without a new plan
        (docs/guide/online.md#limits-online).
      constraints: further constraint sources (:class:`~jaxscale.bounds.Source`, each a
        pytree), after the built-in ones (``js.bounds.sources``): a limit type of your own.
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
    curve_terms: Any = None
    curve_psi: Array | float | None = None
    constraints: tuple = ()


jax.tree_util.register_dataclass(
    Scaler,
    data_fields=["path", "limits", "path_limits", "dt", "psi", "robot", "lookahead_horizon",
                 "lookahead_safety", "feasibility_margin", "jerk_margin", "tool_limits", "velocity_curve",
                 "curve_terms", "curve_psi", "constraints"],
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
    """``state`` passed through ``tie`` (``loops.tie_to``) for a loop's initial carry, except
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
    binding: Binding
    empty: Array  # (3,) empty velocity / acceleration / jerk interval at this sample
    done: Array  # u has reached the end of the path
    bad: Array  # (2,) non-finite reference (replaced by a stop at u) / non-finite bounds
    extra: Any  # Torques (τ, τ̇ of the model) when a robot with torque limits is given


def scaler_init(scaler: Scaler, u0=0.0, du0=0.0, ddu0=0.0, t0=0.0) -> ScalerState:
    """Scaler state at time t0 with the filter at (u0, u̇0, ü0).

    Called outside a trace, the state is committed to the default device, as the states that
    a jitted :func:`scaler_step` returns are, so that the step's second call reuses the
    program its first call compiled.
    """
    fs = filter_init(u0, du0, ddu0)
    inf = jnp.full_like(fs.u, jnp.inf)
    t = jnp.asarray(t0, fs.u.dtype)
    state = ScalerState(t, fs, inf, jnp.zeros_like(fs.u), inf, jnp.zeros_like(t))
    if any(isinstance(x, loops.TRACER) for x in jax.tree.leaves(state)):
        return state
    return jax.device_put(state, jax.devices()[0])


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
    known = (r_prev < BIG) & (r_now < BIG)
    fall = jnp.where(known, (jnp.minimum(r_now, BIG) - jnp.minimum(r_prev, BIG)) / T, 0.0)
    fall = jnp.clip(fall, jnp.minimum(jnp.maximum(bounds.ddu_min, -BIG), 0.0), 0.0)
    rate = jnp.maximum(fall, jnp.asarray(state.du_max_rate, fs.u.dtype))
    # Whatever binds R⁺, the look-ahead's braking curve included (64 random RP cases, median
    # traversal time 2.459 s against 2.357 s without the rate: the lag had let the motion
    # ride above R⁺; leaving the look-ahead's R⁺ out gave back 2.357 s with a q̇ excess of
    # 1.1e-3 and a q⃛ excess of 3.9e-3 of the range, using the rate only while u̇ is above R⁺
    # gave the q̇ excess back at 2.458 s).
    nxt = filter_step(fs, reference, bounds, T, du_max_rate=rate, ramp_jerk=cast(report.ramp_jerk))
    watch = state.watch if report.watch is None else jnp.asarray(report.watch, fs.u.dtype)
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

    @property
    def ok(self) -> Array:
        """The run's verdict, that of the command line's exit status: no bound interval was
        empty and every reference and bound was finite (False: a limit may not have held;
        :func:`~jaxscale.diagnose` says where). Batched runs give one flag per run."""
        return ~(jnp.asarray(self.any_empty) | jnp.asarray(self.any_bad))


def scale(scaler: Scaler, time_law: TimeLaw, n_steps: int, u0=0.0, t0=0.0) -> Trajectory:
    """Scale ``time_law`` along ``scaler.path`` for ``n_steps`` control periods.

    A ``lax.scan`` of :func:`scaler_step`; the reference is the time law saturated at the
    path end. Jit with ``n_steps`` static: ``jax.jit(scale, static_argnums=2)``.
    """
    _check_run(scaler, time_law, u0, t0)
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ValueError(f"n_steps: must be a positive int (static under jit), got {n_steps!r}")
    dtype = jnp.result_type(u0, float)
    state = tied_state(scaler_init(scaler, jnp.asarray(u0, dtype), t0=t0), loops.tie_to(scaler, time_law, u0))
    _, samples = _scan_chunk(scaler, time_law, state, n_steps)
    return _trajectory(jnp, samples)


def _check_run(scaler: Scaler, time_law: TimeLaw, u0, t0) -> None:
    """The checks of :func:`scale` and :func:`scale_to_end` on their common arguments."""
    check_scaler(scaler)
    check_time_law(time_law)
    check_finite("u0", u0)
    check_finite("t0", t0)


def _trajectory(xp, samples: Sample) -> Trajectory:
    """The :class:`Trajectory` of a horizon's samples (``xp``: jax.numpy or numpy)."""
    t_done = xp.where(samples.done, samples.t, xp.inf)
    return Trajectory(samples, xp.min(t_done, axis=0), xp.any(samples.empty, axis=(0, -1)),
                      xp.any(samples.bad, axis=(0, -1)))


def _scan_chunk(scaler: Scaler, time_law: TimeLaw, state: ScalerState, length: int):
    """``length`` periods of the scan of :func:`scaler_step` from ``state``, the reference the
    time law saturated at the path end: (state after, samples)."""
    u_end = scaler.path.u_end

    def body(st, _):
        return scaler_step(scaler, st, reference_at(time_law, st.t, u_end))

    return lax.scan(body, state, None, length=length)


_scan_chunk_jit = jax.jit(_scan_chunk, static_argnums=3)


def scale_to_end(scaler: Scaler, time_law: TimeLaw, max_steps: int, u0=0.0, t0=0.0, *, chunk: int = 1000,
                 progress: Callable[[int, int, float], None] | None = None) -> Trajectory:
    """:func:`scale`, computed in chunks of ``chunk`` periods that stop once the path end is
    reached: for a horizon chosen long enough, only the periods up to the end are paid for.

    One program (``chunk`` periods of the scan) is compiled and called from Python until a
    chunk's samples reach the path end (``Sample.done``) or ``max_steps`` periods are done;
    not jittable or differentiable (use :func:`scale`). The samples are those :func:`scale`
    gives with the same arguments, period by period.

    Args:
      scaler: as for :func:`scale`.
      time_law: as for :func:`scale`.
      u0: as for :func:`scale`.
      t0: as for :func:`scale`.
      max_steps: the horizon's length at most, in periods.
      chunk: periods per call (positive).
      progress: called after each chunk with (periods done, max_steps, u reached).
    Returns:
      A :class:`Trajectory` of NumPy arrays whose samples run to the end of the chunk in which
      the end was reached (at most ``max_steps``).
    """
    _check_run(scaler, time_law, u0, t0)
    for name, v in (("max_steps", max_steps), ("chunk", chunk)):
        if not isinstance(v, int) or isinstance(v, bool) or v < 1:
            raise ValueError(f"{name}: must be a positive int, got {v!r}")
    dtype = jnp.result_type(u0, float)
    state = scaler_init(scaler, jnp.asarray(u0, dtype), t0=t0)  # committed: chunks reuse one program
    parts, done = [], 0
    while done < max_steps:
        state, samples = _scan_chunk_jit(scaler, time_law, state, chunk)
        samples = jax.tree.map(np.asarray, samples)
        parts.append(samples)
        done += chunk
        if progress is not None:
            progress(min(done, max_steps), max_steps, float(samples.u[-1]))
        if np.any(samples.done):
            break
    samples = jax.tree.map(lambda *xs: np.concatenate(xs)[:max_steps], *parts)
    return _trajectory(np, samples)
