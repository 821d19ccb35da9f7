"""The velocity look-ahead: R⁺ lowered so that braking can still meet the velocity bound
ahead, and S± anticipated along the path."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import lax

from ..path import path_derivatives
from ._at_speed import acc_interval, jerk_rows_at
from ._braking import max_speed_to_brake
from ._config import Config
from ._curve import curve_targets
from ._feasibility import velocity_bound
from ._rows import BoundsReport, Kind, Rows, intersect, lower_du_max, tag
from ._torque import speed_terms_of

RAMP_POINTS = 4  # the look-ahead reads the ramp ü → 0 at 4 points: 3 inside it (velocity, S⁺, jerk), its end (jerk)


def lookahead(scaler: Config, u, du, ddu, report: BoundsReport, d_now, st_now, watch=None) -> BoundsReport:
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
        return d, speed_terms_of(scaler, d)

    def jerk_at(d, st, v_, a_):
        rows, betas = jerk_rows_at(scaler, d, v_, st)
        return intersect([r._replace(d=r.d + bt * a_) for r, bt in zip(rows, betas, strict=True)])

    def speed_at(d, st):
        iv = acc_interval(scaler, d, v_peak, st)
        return velocity_bound(scaler, d, du, st), iv.hi, iv.empty, iv.joint_hi

    ramp_frac = jnp.arange(1, RAMP_POINTS + 1, dtype=u.dtype) / RAMP_POINTS  # the last: the ramp's end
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
    ends = lambda x: x[:RAMP_POINTS]  # noqa: E731
    d_ramp, st_ramp = jax.tree.map(ends, d_all), jax.tree.map(ends, st_all)
    r_jerk = jax.vmap(jerk_at)(d_ramp, st_ramp, v_ramp, a_ramp)
    # velocity and S⁺ at the 3 points inside the ramp (and S⁺ at the watch point, at the peak
    # speed as inside the ramp); at its end the jerk only
    inner = lambda x: jnp.concatenate([x[:RAMP_POINTS - 1], x[RAMP_POINTS:]])  # noqa: E731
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
        st = speed_terms_of(scaler, d)
        # acceleration interval at the peak speed: at point 0 (u + s₀) it is where ü > 0
        # will have been ramped to 0
        peak = acc_interval(scaler, d, v_peak, st)
        return d, st, velocity_bound(scaler, d, du, st), (peak.hi, peak.joint_hi)

    d_pts, st_pts, w, (peak_hi, peak_joint) = jax.vmap(point_terms)(ui)
    w = jnp.where(ui >= u_end, 0.0, w)  # the path ends: the motion must stop at u_end
    w = jnp.maximum(w, 0.0)
    rows_now, betas_now = jerk_rows_at(scaler, d_now, jnp.maximum(du, 0.0), st_now)
    safety = scaler.lookahead_safety
    per_point = jnp.ones(ui.shape + (1,), du.dtype)
    curve = scaler.velocity_curve is not None
    if curve:  # the grid segments in the horizon, each with the authority of the preview points before it
        pos, pos_auth, w_g, on = curve_targets(scaler, u_next, ui[-1])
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
            rows, betas = jerk_rows_at(scaler, d, s, st)
            iv = acc_interval(scaler, d, s, st)
            return iv.lo, [tuple(r[1:]) for r in rows], betas, (iv.hi, iv.empty, iv.joint_lo, iv.joint_hi)

        s_lo, arrays, betas, acc = jax.vmap(at)(d_pts, st_pts, w)
        rows = [Rows(r.kind, *a) for r, a in zip(rows_now, arrays, strict=True)]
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
            iv, iv_now = intersect(ahead), intersect(now)
            return jnp.minimum(jnp.minimum(-iv.lo, iv.hi), jnp.minimum(-iv_now.lo, iv_now.hi))

        j0 = authority(jnp.zeros_like(A))
        v = jnp.zeros_like(du)
        for frac in (1.0, 0.5, 0.25):
            A_c = frac * A
            J_c = jnp.minimum(-b.dddu_min, lax.cummin(jnp.minimum(j0, authority(-A_c)), axis=0))
            J_c = jnp.maximum(safety * J_c, tiny)
            v_c = jnp.min(max_speed_to_brake(w, delta, A_c, J_c))
            if with_curve:
                v_g = max_speed_to_brake(w_g, d_g, A_c[idx], J_c[idx])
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
    # Anticipation along the path (cf. jerk_authority, which anticipates in u̇ only): while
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
    feas = int(Kind.FEASIBILITY)
    binding = tag(tag(report.binding, 3, use | use_hi, feas, j_hi), 2, use_lo, feas, s_jlo[i_lo])
    report = report._replace(bounds=b._replace(ddu_max=s_hi, ddu_min=s_lo_new), binding=binding)
    return lower_du_max(report, v, Kind.LOOKAHEAD)
