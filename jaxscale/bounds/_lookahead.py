"""The velocity look-ahead: R⁺ lowered so that braking can still meet the velocity bound
ahead, and S± anticipated along the path."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ..path import path_derivatives
from ._at_speed import acc_interval, acc_lower, acc_upper, jerk_rows_at
from ._braking import max_speed_to_brake
from ._config import Config
from ._curve import Plan, curve_bound, curve_targets, table_terms
from ._feasibility import velocity_bound
from ._point import Point
from ._rows import BoundsReport, Kind, Rows, intersect, lower_du_max, rows_margin, tag
from ._sources import speed_terms_of

Array = jax.Array

RAMP_POINTS = 4  # the look-ahead reads the ramp ü → 0 at 4 points: 3 inside it (velocity, S⁺, jerk), its end (jerk)


class _State(NamedTuple):
    """What every phase reads: the state (its u̇, ü without their gradient, see
    :func:`lookahead`), u_{k+1}, the path end."""

    u: Array
    du: Array
    ddu: Array
    a_pos: Array  # max(ü, 0)
    v0: Array  # max(u̇, 0)
    u_next: Array  # u_{k+1}, where R⁺ applies and braking distances are measured from
    u_end: Array
    tiny: Array


class Ramp(NamedTuple):
    """The ramp ü → 0 that braking waits for, planned with the least jerk along it."""

    t: Array  # duration t₀
    s: Array  # distance s₀ = u̇t₀ + üt₀²/2
    v_peak: Array  # the speed it ends with
    w: Array  # the least velocity bound at the points inside it
    u: Array  # the points inside it (and the watch point, last, where one is given)
    s_hi: Array  # S⁺ there, at the peak speed of the first plan
    empty: Array  # an empty interval there (the watch point: also where it is not live)
    joint_hi: Array  # the binding joint of that S⁺


class Preview(NamedTuple):
    """The preview points and what does not depend on the speed braking passes them with."""

    u: Array  # (N + 1,) u + s₀ + u̇·τ·(i/N)², at most u_end
    delta: Array  # braking distance to each, from u_{k+1} + s₀
    d: object  # PathDerivatives there, batched
    st: object  # speed terms there, batched
    w: Array  # the velocity bound there (0 at the path end)
    peak_hi: Array  # S⁺ there at the ramp's peak speed, with its binding joint
    peak_joint: Array
    rows_now: list  # the jerk-level rows now (at u_{k+1}, speed u̇) as affine functions of ü
    betas_now: list
    targets: tuple | None  # the velocity curve's braking targets: (distance, value, authority index, active)


def lookahead(scaler: Config, pt: Point, report: BoundsReport) -> BoundsReport:
    """Lower R⁺ so that braking can still meet the velocity bound ahead (preview).

    The velocity bound w_i = R⁺(u_i) is evaluated at N preview points u_i = u + s₀ + v_h·τ·(i/N)²
    (v_h: the larger of u̇ and the peak speed of the ramp ü → 0, see :func:`preview`)
    (w = 0 at the path end u_end, where the motion must stop).
    With a braking deceleration A and jerk J, times ``Lookahead.safety``, the distance to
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

    With a plan (``pt.plan``, :func:`~jaxscale.bounds.build_plan`) the velocity bound and
    the speed terms at the preview and ramp points are read from it (:func:`point_bound`,
    :func:`point_terms`); without one they are computed at each point.
    """
    # The preview geometry (where the points lie, the ramp shift s₀) depends on the current
    # u̇, ü; that dependence is cut from the gradient: through the filter's velocity guard
    # (∂ü_{k+1}/∂R⁺ = 1/(5T)-like gains) it forms a tangent feedback loop that grows without
    # bound along a trajectory (measured: d mean(u)/dψ = −291 against +0.51 by differences
    # over 1200 steps) although the value itself is stable. Gradients in ψ, the limits and
    # the path still flow through the bounds at the preview points (a relaxation, see docs).
    u = pt.u
    du, ddu = lax.stop_gradient(pt.du), lax.stop_gradient(pt.ddu)
    # R⁺ bounds u̇_{k+1}, the speed at u_{k+1}: distances are measured from there (predictive)
    u_next = u + scaler.dt * du + 0.5 * scaler.dt**2 * ddu if scaler.estimator.predictive else u
    s = _State(u, du, ddu, jnp.maximum(ddu, 0.0), jnp.maximum(du, 0.0), u_next,
               jnp.asarray(scaler.path.u_end, u.dtype), jnp.asarray(1e-6, u.dtype))
    ramp, report = ramp_plan(scaler, pt, s, report)
    pv = preview(scaler, pt, s, ramp)
    v, s_lo, acc = cap_search(scaler, s, report.bounds, ramp, pv)
    report = anticipation(scaler, pt, s, report, ramp, pv, s_lo, acc)
    return lower_du_max(report, v, Kind.LOOKAHEAD)


def point_bound(scaler: Config, plan: Plan | None, u, d, du, st):
    """R⁺ at a point u of the look-ahead (path derivatives d, speed terms st): read from the
    plan where the step has one (:func:`~jaxscale.bounds._curve.curve_bound`, the lesser
    of the velocity curve's two samples around u), else searched there (:func:`velocity_bound`)."""
    if plan is not None:
        return curve_bound(scaler, plan, u)
    return velocity_bound(scaler, d, du, st)


def point_terms(scaler: Config, plan: Plan | None, u, d):
    """The speed terms at a point u of the look-ahead (path derivatives d): interpolated in
    the plan's table where the step has one (:func:`~jaxscale.bounds._curve.table_terms`),
    else evaluated there (None without torque rows)."""
    if plan is not None and plan.terms is not None:
        return table_terms(scaler, plan, u, d)
    return speed_terms_of(scaler, d)


def _ramp(scaler: Config, s: _State, jerk_lo):
    """The ramp ü → 0 with the jerk ``jerk_lo`` (times the safety): jerk, duration, distance,
    peak speed."""
    J = jnp.maximum(scaler.estimator.lookahead.safety * -jerk_lo, s.tiny)
    t = s.a_pos / J
    return J, t, s.v0 * t + 0.5 * s.a_pos * t * t, s.v0 + 0.5 * s.a_pos * t


def ramp_plan(scaler: Config, pt: Point, s: _State, report: BoundsReport) -> tuple[Ramp, BoundsReport]:
    """Phase 1: the ramp ü → 0, and the ramp jerk (``report.ramp_jerk``) lowered to the least
    jerk authority along it.

    The ramp ü → 0 itself crosses [u_{k+1}, u + s₀] at speeds up to the peak the guard
    plans to reach at R⁺: the velocity bound there caps R⁺ too, and the acceleration
    interval there (at the peak speed) bounds ü now as at the preview points. And the jerk
    the ramp can count on: the jerk interval at each of its points, at the ü and speed the
    ramp has there, and at its end (ü = 0, the peak speed). Along the ramp u̇ rises while ü
    falls, so the least authority can lie inside it, and past a spline knot the rows change
    (f''' jumps): the ramp is planned with the least of them (``ramp_jerk``, also the
    filter's velocity guard's), and its length and the preview points follow.

    The ramp's points lie at fixed fractions of [u_{k+1}, u + s₀] and slide with u and s₀:
    a dip of S⁺ between u_{k+1} and the first of them would be lost once that point slid
    past it; the point where S⁺ was tightest at the last step (``pt.watch``) is read again
    until u passes it.
    """
    u, du, ddu, u_next, u_end = s.u, s.du, s.ddu, s.u_next, s.u_end
    b, watch = report.bounds, pt.watch
    _, t0, s0, v_peak = _ramp(scaler, s, report.ramp_jerk.lo)

    def terms_at(ui_):
        d = path_derivatives(scaler.path, ui_)
        return d, point_terms(scaler, pt.plan, ui_, d)

    def jerk_at(d, st, v_, a_):
        rows, betas = jerk_rows_at(scaler, d, v_, st)
        return intersect([r._replace(d=r.d + bt * a_) for r, bt in zip(rows, betas, strict=True)])

    def speed_at(ui_, d, st):
        iv = acc_interval(scaler, d, v_peak, st)
        return point_bound(scaler, pt.plan, ui_, d, du, st), iv.hi, iv.empty, iv.joint_hi

    ramp_frac = jnp.arange(1, RAMP_POINTS + 1, dtype=u.dtype) / RAMP_POINTS  # the last: the ramp's end
    u_ramp = jnp.minimum(u_next + jnp.maximum(u + s0 - u_next, 0.0) * ramp_frac, u_end)
    a_ramp = s.a_pos * (1.0 - ramp_frac)
    v_ramp = s.v0 + s.a_pos * t0 * (ramp_frac - 0.5 * ramp_frac**2)
    if watch is not None:
        w_u = lax.stop_gradient(jnp.asarray(watch, u.dtype))
        live = (w_u > u_next) & (w_u < u + s0)
        u_ramp = jnp.concatenate([u_ramp, jnp.where(live, w_u, u_ramp[:1])])
    d_all, st_all = jax.vmap(terms_at)(u_ramp)
    ends = lambda x: x[:RAMP_POINTS]  # noqa: E731
    d_ramp, st_ramp = jax.tree.map(ends, d_all), jax.tree.map(ends, st_all)
    r_jerk = jax.vmap(jerk_at)(d_ramp, st_ramp, v_ramp, a_ramp)
    # velocity and S⁺ at the 3 points inside the ramp (and S⁺ at the watch point, at the peak
    # speed as inside the ramp); at its end the jerk only
    inner = lambda x: jnp.concatenate([x[:RAMP_POINTS - 1], x[RAMP_POINTS:]])  # noqa: E731
    u_ramp = inner(u_ramp)
    w_ramp, r_hi, r_empty, r_jhi = jax.vmap(speed_at)(u_ramp, jax.tree.map(inner, d_all), jax.tree.map(inner, st_all))
    if watch is not None:
        # the watch point's flag (the last along axis 0) joins ~live: a select, not a scatter
        last = jnp.arange(r_empty.shape[0]).reshape((-1,) + (1,) * (r_empty.ndim - 1)) == r_empty.shape[0] - 1
        w_ramp, r_empty = w_ramp[:-1], r_empty | (last & ~live)
    w_ramp = jnp.min(w_ramp)
    rj = report.ramp_jerk
    inside = jnp.max(jnp.where(r_jerk.empty, -jnp.inf, r_jerk.lo))
    ramp_lo = jnp.where(ddu > 0, jnp.minimum(jnp.maximum(rj.lo, inside), 0.1 * b.dddu_min), rj.lo)
    report = report._replace(ramp_jerk=rj._replace(lo=ramp_lo))
    _, t0, s0, v_peak = _ramp(scaler, s, ramp_lo)
    return Ramp(t0, s0, v_peak, w_ramp, u_ramp, r_hi, r_empty, r_jhi), report


def preview(scaler: Config, pt: Point, s: _State, ramp: Ramp) -> Preview:
    """Phase 2: the preview points u + s₀ + v_h·τ·(i/N)² (dense near u, where a falling bound
    matters first), their path derivatives, speed terms, velocity bound (0 at the path end,
    where the motion must stop) and S⁺ at the peak speed; the jerk rows now; and the velocity
    curve's braking targets in the horizon, each with the authority of the preview points
    before it.

    The horizon is τ at v_h = max(u̇, the ramp's peak speed): the motion reaches the peak
    speed before braking can begin, and brakes from there. Invariant: the horizon covers the
    ramp and τ at the fastest speed the motion has before it can brake, so it never shrinks
    as ü grows at a given u̇."""
    n, u, du, u_end, s0 = scaler.estimator.lookahead.points, s.u, s.du, s.u_end, ramp.s
    frac = (jnp.arange(0, n + 1, dtype=u.dtype) / n) ** 2
    v_h = jnp.maximum(jnp.maximum(du, ramp.v_peak), 1e-3)
    delta = s0 + v_h * scaler.estimator.lookahead.horizon * frac
    ui = jnp.minimum(u + delta, u_end)
    delta = jnp.maximum(ui - s.u_next - s0, 0.0)

    def at_point(ui_):  # what does not depend on the speed braking passes a point with
        d = path_derivatives(scaler.path, ui_)
        st = point_terms(scaler, pt.plan, ui_, d)
        # S⁺ (and its joint) at the peak speed: at point 0 (u + s₀) it is where ü > 0
        # will have been ramped to 0
        peak = acc_upper(scaler, d, ramp.v_peak, st)
        return d, st, point_bound(scaler, pt.plan, ui_, d, du, st), peak

    d_pts, st_pts, w, (peak_hi, peak_joint) = jax.vmap(at_point)(ui)
    w = jnp.where(ui >= u_end, 0.0, w)
    w = jnp.maximum(w, 0.0)
    rows_now, betas_now = jerk_rows_at(scaler, pt.d_p, jnp.maximum(du, 0.0), pt.st_p)
    targets = None
    if pt.plan is not None:
        pos, pos_auth, w_g, on = curve_targets(scaler, pt.plan, s.u_next, ui[-1])
        idx = jnp.clip(jnp.searchsorted(ui, pos_auth, method="compare_all"), 0, n)
        d_g = jnp.where(on, jnp.maximum(pos - s.u_next - s0, 0.0), 0.0)  # in the ramp: distance 0
        w_g = jnp.where(on, jnp.maximum(w_g, 0.0), 1.0)
        targets = (d_g, w_g, idx, on)
    return Preview(ui, delta, d_pts, st_pts, w, peak_hi, peak_joint, rows_now, betas_now, targets)


def braking(scaler: Config, s: _State, b, pv: Preview, v_cap, with_curve: bool, full: bool = True):
    """Phase 3: the largest speed at u_{k+1} that brakes to every target, with the
    authorities at the preview points taken at the speed braking passes them with: at most
    their w and ``v_cap``, the highest speed the motion can have when braking starts.

    Returns (that speed, S⁻ at the points, (S⁺, empty, binding joints of S⁻ and S⁺) there);
    ``full=False``: S⁻ alone (the rest None), the speed unchanged.
    """
    safety, tiny = scaler.estimator.lookahead.safety, s.tiny
    per_point = jnp.ones(pv.u.shape + (1,), s.du.dtype)

    def at(d, st, w_):
        # joint acceleration, path and torque rows (speed terms already evaluated) and
        # the jerk-level rows as affine functions of ü
        sp = jnp.minimum(w_, v_cap)
        rows, betas = jerk_rows_at(scaler, d, sp, st)
        if not full:
            return acc_lower(scaler, d, sp, st), [tuple(r[1:]) for r in rows], betas, None
        iv = acc_interval(scaler, d, sp, st)
        return iv.lo, [tuple(r[1:]) for r in rows], betas, (iv.hi, iv.empty, iv.joint_lo, iv.joint_hi)

    s_lo, arrays, betas, acc = jax.vmap(at)(pv.d, pv.st, pv.w)
    rows = [Rows(r.kind, *a) for r, a in zip(pv.rows_now, arrays, strict=True)]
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
               for r, bt in zip(pv.rows_now, pv.betas_now, strict=True)]
        return jnp.minimum(rows_margin(ahead), rows_margin(now))

    # the authorities at ü = 0 and at the three plans' −A side by side: one margin of each
    # row set for all four (the rows are the same, only their offsets move)
    fracs = (1.0, 0.5, 0.25)
    A_c = jnp.stack([frac * A for frac in fracs])
    j_all = jax.vmap(authority)(jnp.concatenate([jnp.zeros_like(A)[None], -A_c]))
    J_c = jnp.minimum(-b.dddu_min, lax.cummin(jnp.minimum(j_all[:1], j_all[1:]), axis=1))
    J_c = jnp.maximum(safety * J_c, tiny)
    v_c = jnp.min(max_speed_to_brake(pv.w, pv.delta, A_c, J_c), axis=1)
    if with_curve:
        d_g, w_g, idx, on = pv.targets
        v_g = max_speed_to_brake(w_g, d_g, A_c[:, idx], J_c[:, idx])
        v_c = jnp.minimum(v_c, jnp.min(jnp.where(on, v_g, jnp.inf), axis=1))
    # the fastest of the three plans (and never below 0)
    v = jnp.maximum(jnp.zeros_like(s.du), jnp.max(v_c))
    return v, s_lo, acc


def cap_search(scaler: Config, s: _State, b, ramp: Ramp, pv: Preview):
    """Phase 4: the braking bound at a speed cap c with v(c) = c (see :func:`lookahead`): v(c)
    at c = the peak speed, then at c = that bound (preview points only: the curve's targets
    are most of a pass's cost and only place the cap), a secant step between the two, and
    min(c, v(c)) there with the curve's targets; at most the least velocity bound inside
    the ramp. Returns (the bound, and :func:`braking`'s S± at the points at that cap)."""
    v_peak = ramp.v_peak
    v1, _, _ = braking(scaler, s, b, pv, v_peak, False, full=False)
    c1 = jnp.maximum(v_peak, v1)
    v2, _, _ = braking(scaler, s, b, pv, c1, False, full=False)
    g0, g1 = v1 - v_peak, jnp.minimum(v2, c1) - c1
    den = g0 - g1
    # within [v_peak, c₁] (den > 0 only when g₀ ≥ 0 ≥ g₁); the clip only guards rounding
    c2 = jnp.where(den > 1e-12, v_peak + g0 * (c1 - v_peak) / jnp.where(den > 1e-12, den, 1.0), c1)
    c2 = jnp.clip(c2, v_peak, c1)
    v3, s_lo, acc = braking(scaler, s, b, pv, c2, pv.targets is not None)
    v = jnp.minimum(c2, v3)
    v = jnp.where(ramp.s > 0, jnp.minimum(v, ramp.w), v)
    return v, s_lo, acc


def reach_times(s: _State, ramp: Ramp, u_pts):
    """The time before u reaches each preview point ``u_pts`` from u_{k+1}, counted at the
    ramp's peak speed (u̇ where ü ≤ 0), each point taking that of the point before it
    (never negative): what :func:`anticipation` widens the intervals there by.

    Invariant: at most the time the ramp ü → 0 and then the peak speed take to get there
    (the fastest the motion is before braking can begin), and along them it falls no
    faster than time passes, so a cap it sets falls no faster than the ramp jerk lowers ü.
    """
    # the speed is geometry, as u̇ is (cut from the gradient, see lookahead)
    reach = (u_pts - s.u_next) / jnp.maximum(lax.stop_gradient(ramp.v_peak), 1e-3)
    return jnp.maximum(jnp.concatenate([reach[:1], reach[:-1]]), 0.0)


def anticipation(scaler: Config, pt: Point, s: _State, report: BoundsReport, ramp: Ramp, pv: Preview,
                 s_lo, acc) -> BoundsReport:
    """Phase 5: S± anticipated along the path, only towards ü = 0 (binding kind FEASIBILITY).

    While ü > 0 is ramped to 0, u reaches u + s₀ at the peak speed; the acceleration rows
    there bound ü now (cf. the jerk authority, which anticipates in u̇ only). And at every
    preview point (at the speed braking passes it with) and every point inside the ramp (at
    the peak speed), the acceleration interval widened by what the ramp jerk can change ü
    by before u gets there bounds ü now, that time counted at the peak speed (the fastest
    the motion is before braking can begin). A point's interval may hold from just past the
    point before it on (a spline knot between them: the jerk-margin rows jump with f'''),
    so it is widened over the time to reach the point before it, and that time is never
    negative (point 0, at u + s₀, lies behind u_{k+1} when s₀ = 0). Also sets the report's
    watch point: where the ramp's S⁺ (its points and the last watch point) is tightest now.
    """
    b, ddu, u_next, safety = report.bounds, s.ddu, s.u_next, scaler.estimator.lookahead.safety
    s_hi_i, s_empty, s_jlo, s_jhi = acc
    s_hi = jnp.maximum(pv.peak_hi[0], 0.0)
    use = (ddu > 0) & (s_hi < b.ddu_max) & (scaler.estimator.jerk_margin >= 0)
    s_hi, j_hi = jnp.where(use, s_hi, b.ddu_max), jnp.where(use, pv.peak_joint[0], -1)
    slack = safety * reach_times(s, ramp, pv.u)
    ok = ~s_empty & (scaler.estimator.jerk_margin >= 0)
    cap_lo = jnp.where(ok, s_lo - slack * report.ramp_jerk.hi, -jnp.inf)
    # S⁺ also at the points inside the ramp, reached no sooner than at the peak speed
    r_slack = safety * (ramp.u - u_next) / jnp.maximum(ramp.v_peak, 1e-3)
    r_ok = ~ramp.empty & (scaler.estimator.jerk_margin >= 0) & (ramp.s > 0)
    hi_all, slack_all = jnp.concatenate([s_hi_i, ramp.s_hi]), jnp.concatenate([slack, r_slack])
    cap_hi = jnp.where(jnp.concatenate([ok, r_ok]), hi_all + slack_all * -report.ramp_jerk.lo, jnp.inf)
    s_jhi = jnp.concatenate([s_jhi, ramp.joint_hi])
    i_hi, i_lo = jnp.argmin(cap_hi), jnp.argmax(cap_lo)
    if pt.watch is not None:
        cap_ramp = cap_hi[pv.u.shape[0]:]  # the entries of the ramp's points, after the preview points'
        i_r = jnp.argmin(cap_ramp)
        report = report._replace(watch=lax.stop_gradient(jnp.where(cap_ramp[i_r] < jnp.inf, ramp.u[i_r], jnp.inf)))
    ant_hi = jnp.maximum(cap_hi[i_hi], jnp.maximum(b.ddu_min, 0.0))
    ant_lo = jnp.minimum(cap_lo[i_lo], jnp.minimum(b.ddu_max, 0.0))
    use_hi = ant_hi < s_hi
    s_hi, j_hi = jnp.where(use_hi, ant_hi, s_hi), jnp.where(use_hi, s_jhi[i_hi], j_hi)
    use_lo = ant_lo > b.ddu_min
    s_lo_new = jnp.where(use_lo, ant_lo, b.ddu_min)
    feas = int(Kind.FEASIBILITY)
    binding = tag(tag(report.binding, "ddu_max", use | use_hi, feas, j_hi), "ddu_min", use_lo, feas, s_jlo[i_lo])
    return report._replace(bounds=b._replace(ddu_max=s_hi, ddu_min=s_lo_new), binding=binding)
