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
    BoundsEstimator,
    BoundsReport,
    LookaheadState,
    build_plan,
    check_plan,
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
    """Configuration of the online scaler (paper Fig. 2; a pytree: arrays are leaves, the
    integers that set shapes are static).

    Attributes:
      path: the geometric path q_d = f(u).
      estimator: the bounds estimator (:class:`~jaxscale.BoundsEstimator`): the limits, ψ,
        the robot model, the options of each stage and the look-ahead
        (:class:`~jaxscale.Lookahead`).
      dt: control period T. Limits are met at the samples; between them (a constant jerk over
        each period) the motion can go over by a margin that grows with T: on the RP problem
        in minimum-time use, ≤ 2.3e-6 of a range at 1 ms, ≤ 1.8e-3 at 20 ms, and at 50 ms an
        interval empties (``benchmarks/control_period.py``).

    Nothing derived is stored here: the path's plan (``Lookahead.curve_points``) is built
    by :func:`scaler_init` into the state, from the configuration it is given.
    """

    path: Path
    estimator: BoundsEstimator = BoundsEstimator()
    dt: Array | float = 1e-3


jax.tree_util.register_dataclass(Scaler, data_fields=["path", "estimator", "dt"], meta_fields=[])


def with_estimator(scaler: Scaler, **changes) -> Scaler:
    """``scaler`` with these fields of its estimator replaced, e.g. ``with_estimator(scaler,
    psi=0.5)`` (``dataclasses.replace`` one level down; traced values welcome).

    Args:
      scaler: the configuration.
      **changes: :class:`~jaxscale.BoundsEstimator` fields and their new values.
    Returns:
      A new :class:`Scaler`.
    """
    return dataclasses.replace(scaler, estimator=dataclasses.replace(scaler.estimator, **changes))


class Guard(NamedTuple):
    """What the filter's velocity guard carries from one step to the next: R⁺ at the last
    step (+inf before the first) and the rate Ṙ⁺ it was falling with (0), from which the
    guard takes the rate of a falling bound."""

    du_max: Array | float = jnp.inf
    du_max_rate: Array | float = 0.0


class ScalerState(NamedTuple):
    """The scaler's state between two steps.

    Attributes:
      t: the time t_k of the next step.
      filter: the filter's state (u, u̇, ü) (:class:`~jaxscale.filter.FilterState`).
      guard: the velocity guard's memory (:class:`Guard`).
      lookahead: the look-ahead's watch point and the path's plan
        (:class:`~jaxscale.bounds.LookaheadState`).
      t_error: the rounding error of the clock t (compensated summation, :func:`advance_clock`).
    """

    t: Array
    filter: FilterState
    guard: Guard = Guard()
    lookahead: LookaheadState = LookaheadState()
    t_error: Array | float = 0.0


def tied_state(state: ScalerState, tie) -> ScalerState:
    """``state`` passed through ``tie`` (``loops.tie_to``) for a loop's initial carry, except
    the clock (t, its rounding error), which depends on t0 and dt only, and the plan, which
    depends on the scaler alone: tying them would give the time law's evaluation or the
    plan a tangent or a batch axis they do not need."""
    rest, plan = without_plan(state)
    tied = tie(rest._replace(t=None, t_error=None))
    return with_plan(tied._replace(t=state.t, t_error=state.t_error), plan)


def without_plan(state: ScalerState) -> tuple[ScalerState, Any]:
    """(``state`` without its plan, the plan): a loop over steps carries the first and
    closes over the second, which does not change from step to step (:func:`planned_step`
    in its body). The plan is then a constant of the loop, as it was when the scaler held
    it, and the carry holds only what a step changes."""
    return state._replace(lookahead=state.lookahead._replace(plan=None)), state.lookahead.plan


def with_plan(state: ScalerState, plan) -> ScalerState:
    """``state`` with the plan ``plan`` (the inverse of :func:`without_plan`)."""
    return state._replace(lookahead=state.lookahead._replace(plan=plan))


def planned_step(scaler: Scaler, plan, state: ScalerState, reference: Reference, measurement=None):
    """:func:`scaler_step` on a state carried without its plan (:func:`without_plan`), the
    plan given apart: the body of a loop that closes over the plan.

    Returns:
      (next state without its plan, :class:`Sample`).
    """
    nxt, sample = scaler_step(scaler, with_plan(state, plan), reference, measurement)
    return without_plan(nxt)[0], sample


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
    """Scaler state at time t0 with the filter at (u0, u̇0, ü0), and the path's plan where
    the look-ahead has one (``Lookahead.curve_points``; :func:`~jaxscale.bounds.build_plan`).

    Call it where the configuration is: inside the traced function when the path, the
    limits, ψ or the model are traced, so that the plan is built from them. Called outside a
    trace, the state is committed to the default device, as the states that a jitted
    :func:`scaler_step` returns are, so that the step's second call reuses the program its
    first call compiled.

    Args:
      scaler: the configuration.
      u0: the path parameter u at t0 (its dtype, or float, is the scaler's working precision).
      du0: u̇ at t0.
      ddu0: ü at t0.
      t0: the time of the first step.
    Returns:
      :class:`ScalerState`.
    """
    fs = filter_init(u0, du0, ddu0)
    inf = jnp.full_like(fs.u, jnp.inf)
    t = jnp.asarray(t0, fs.u.dtype)
    plan = build_plan(scaler) if scaler.estimator.lookahead.curve_points else None
    state = ScalerState(t, fs, Guard(inf, jnp.zeros_like(fs.u)), LookaheadState(inf, plan), jnp.zeros_like(t))
    if any(isinstance(x, loops.TRACER) for x in jax.tree.leaves(state)):
        return state
    return jax.device_put(state, jax.devices()[0])


def scaler_step(scaler: Scaler, state: ScalerState, reference: Reference, measurement=None):
    """One online scaling step: bounds at the current state, filter, path generator.

    Args:
      scaler: the configuration.
      state: the state at t_k (from :func:`scaler_init` or the last step).
      reference: the time law's (u_d, u̇_d, ü_d, u⃛_d) at t_k (:func:`~jaxscale.reference_at`).
      measurement: controller mode (:class:`~jaxscale.dynamics.Measurement`; None: model-based).
    Returns:
      (next state, :class:`Sample` at t_k).
    """
    fs = state.filter
    check_plan(scaler, state.lookahead.plan)
    report: BoundsReport
    watch = jnp.asarray(state.lookahead.watch, fs.u.dtype)
    report, d, extra = estimate_bounds(scaler, fs.u, fs.du, fs.ddu, measurement,
                                       state.lookahead._replace(watch=watch))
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
    r_now, r_prev = bounds.du_max, jnp.asarray(state.guard.du_max, fs.u.dtype)
    known = (r_prev < BIG) & (r_now < BIG)
    fall = jnp.where(known, (jnp.minimum(r_now, BIG) - jnp.minimum(r_prev, BIG)) / T, 0.0)
    fall = jnp.clip(fall, jnp.minimum(jnp.maximum(bounds.ddu_min, -BIG), 0.0), 0.0)
    rate = jnp.maximum(fall, jnp.asarray(state.guard.du_max_rate, fs.u.dtype))
    # Whatever binds R⁺, the look-ahead's braking curve included (64 random RP cases, median
    # traversal time 2.459 s against 2.357 s without the rate: the lag had let the motion
    # ride above R⁺; leaving the look-ahead's R⁺ out gave back 2.357 s with a q̇ excess of
    # 1.1e-3 and a q⃛ excess of 3.9e-3 of the range, using the rate only while u̇ is above R⁺
    # gave the q̇ excess back at 2.458 s).
    nxt = filter_step(fs, reference, bounds, T, du_max_rate=rate, ramp_jerk=cast(report.ramp_jerk))
    watch = state.lookahead.watch if report.watch is None else jnp.asarray(report.watch, fs.u.dtype)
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
    return ScalerState(t_next, nxt, Guard(r_now, fall), state.lookahead._replace(watch=watch), t_error), sample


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


def scale(scaler: Scaler, time_law: TimeLaw, n_steps: int, u0=0.0, t0=0.0, *,
          state: ScalerState | None = None) -> Trajectory:
    """Scale ``time_law`` along ``scaler.path`` for ``n_steps`` control periods.

    A ``lax.scan`` of :func:`scaler_step`; the reference is the time law saturated at the
    path end. Jit with ``n_steps`` static: ``jax.jit(scale, static_argnums=2)``.

    Args:
      scaler: the configuration.
      time_law: the reference u_d(t).
      n_steps: periods to run (a positive int, static).
      u0: u at t0, from rest; its dtype (or float) is the working precision.
      t0: the time of the first step.
      state: start from this state instead (``u0`` and ``t0`` are then not read): one from
        :func:`scaler_init`, to build the path's plan once for several runs.
    Returns:
      :class:`Trajectory`.
    """
    _check_run(scaler, time_law, u0, t0)
    if not isinstance(n_steps, int) or n_steps < 1:
        raise ValueError(f"n_steps: must be a positive int (static under jit), got {n_steps!r}")
    if state is None:
        state = scaler_init(scaler, jnp.asarray(u0, jnp.result_type(u0, float)), t0=t0)
    state = tied_state(state, loops.tie_to(scaler, time_law, u0))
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
    state, plan = without_plan(state)

    def body(st, _):
        return planned_step(scaler, plan, st, reference_at(time_law, st.t, u_end))

    state, samples = lax.scan(body, state, None, length=length)
    return with_plan(state, plan), samples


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
