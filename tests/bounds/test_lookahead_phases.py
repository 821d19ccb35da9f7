"""The look-ahead's phases one by one (ramp plan → preview → braking → cap search →
anticipation), on random states of the RP robot with all five limits, against the closed
forms they must satisfy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale.bounds import _authority, _feasibility, _lookahead, _point, _rows
from jaxscale.bounds._braking import brake_distance
from jaxscale.bounds._estimator import rows

N_STATES = 24


def _scaler(curve: bool):
    path = js.spline_path(np.asarray(js.paper.rp_ellipse()(0.0)) + np.random.default_rng(5).uniform(-0.4, 0.4, (5, 2)))
    la = js.Lookahead(6, curve_points=16 if curve else 0)
    return js.Scaler(path, js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"), lookahead=la), dt=1e-3)


def _states(seed=0):
    rng = np.random.default_rng(seed)
    return (jnp.asarray(rng.uniform(0.0, 0.9, N_STATES)), jnp.asarray(rng.uniform(0.0, 0.8, N_STATES)),
            jnp.asarray(rng.uniform(-3.0, 3.0, N_STATES)))


def _entry(sc, u, du, ddu):
    """The point, the report as the look-ahead receives it, and its state record."""
    plan = js.bounds.build_plan(sc) if sc.estimator.lookahead.curve_points else None
    pt = _point.point(sc, u, du, ddu, watch=jnp.asarray(jnp.inf), plan=plan)
    report = _feasibility.feasibility(sc, pt, _authority.jerk_authority(sc, pt, rows(sc, pt)))
    u_next = u + sc.dt * du + 0.5 * sc.dt**2 * ddu
    s = _lookahead._State(u, du, ddu, jnp.maximum(ddu, 0.0), jnp.maximum(du, 0.0), u_next,
                          jnp.asarray(sc.path.u_end, u.dtype), jnp.asarray(1e-6, u.dtype))
    return pt, report, s


def _to_preview(sc, u, du, ddu):
    """The phases up to the preview, and the velocity bound searched at its points."""
    pt, report, s = _entry(sc, u, du, ddu)
    ramp, rep1 = _lookahead.ramp_plan(sc, pt, s, report)
    pv = _lookahead.preview(sc, pt, s, ramp)
    wb = jax.vmap(lambda x: _feasibility.velocity_bound(sc, js.path_derivatives(sc.path, x), du, None))(pv.u)
    return pt, report, s, ramp, rep1, pv, wb


@pytest.fixture(scope="module")
def phases():
    sc = _scaler(curve=True)

    @jax.jit
    @jax.vmap
    def run(u, du, ddu):
        pt, report, s, ramp, rep1, pv, wb = _to_preview(sc, u, du, ddu)
        v, s_lo, acc = _lookahead.cap_search(sc, s, report.bounds, ramp, pv)
        rep2 = _lookahead.anticipation(sc, pt, s, rep1, ramp, pv, s_lo, acc)
        return dict(report=report, ramp=ramp, rep1=rep1, pv_u=pv.u, pv_w=pv.w, pv_delta=pv.delta, v=v,
                    rep2=rep2, wb=wb, curve=pt.plan.curve, u_next=s.u_next,
                    reach=_lookahead.reach_times(s, ramp, pv.u))

    return sc, _states(), run(*_states())


def test_ramp_plan_is_the_jerk_limited_ramp_with_the_least_authority(phases):
    sc, (u, du, ddu), out = phases
    r, rep0, rep1 = out["ramp"], out["report"], out["rep1"]
    lo0, lo1 = np.asarray(rep0.ramp_jerk.lo), np.asarray(rep1.ramp_jerk.lo)
    pos = np.asarray(ddu) > 0
    # the ramp jerk only loses authority, and keeps a tenth of the jerk bound
    assert np.all(lo1[pos] >= lo0[pos] - 1e-12)
    assert np.all(lo1[pos] <= 0.1 * np.asarray(rep0.bounds.dddu_min)[pos] + 1e-12)
    np.testing.assert_array_equal(lo1[~pos], lo0[~pos])
    # duration, distance and peak speed of the ramp ü → 0 with that jerk (times the safety)
    J = np.maximum(float(sc.estimator.lookahead.safety) * -lo1, 1e-6)
    a, v = np.maximum(np.asarray(ddu), 0.0), np.maximum(np.asarray(du), 0.0)
    t = a / J
    np.testing.assert_allclose(r.t, t, rtol=1e-12)
    np.testing.assert_allclose(r.s, v * t + 0.5 * a * t * t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.v_peak, v + 0.5 * a * t, rtol=1e-12)
    assert np.all(np.asarray(r.s)[~pos] == 0.0)


def test_preview_points_and_their_velocity_bound(phases):
    sc, (u, du, ddu), out = phases
    ui, w, r = np.asarray(out["pv_u"]), np.asarray(out["pv_w"]), out["ramp"]
    n = sc.estimator.lookahead.points
    assert ui.shape == (N_STATES, n + 1)
    assert np.all(np.diff(ui, axis=1) >= 0)
    u_end = float(sc.path.u_end)
    frac = (np.arange(n + 1) / n) ** 2
    horizon = float(sc.estimator.lookahead.horizon)
    # the horizon at the larger of u̇ and the ramp's peak speed (the ramp ü → 0 comes first)
    v_h = np.maximum(np.maximum(np.asarray(du), np.asarray(r.v_peak)), 1e-3)
    assert np.any(np.asarray(r.v_peak) > 1.5 * np.maximum(np.asarray(du), 1e-3))  # the peak decides some
    expect = np.minimum(np.asarray(u)[:, None] + np.asarray(r.s)[:, None] + v_h[:, None] * horizon * frac, u_end)
    np.testing.assert_allclose(ui, expect, rtol=1e-12)
    past = ui >= u_end
    assert np.all(w[past] == 0.0)
    # read from the plan: the lesser of the two curve samples around each point
    c = np.asarray(out["curve"])[0]  # the plan the phases read (built in the same program)
    np.testing.assert_allclose(c, js.bounds.build_plan(sc).curve, rtol=1e-12)  # as built on its own
    x = ui * (c.size - 1) / u_end
    j = np.clip(np.floor(x), 0, c.size - 2).astype(int)
    np.testing.assert_array_equal(w[~past], np.maximum(np.minimum(c[j], c[j + 1]), 0.0)[~past])
    # which is the velocity bound searched at the point, to the curve's sampling
    wb = np.maximum(np.asarray(out["wb"]), 0.0)
    rel = np.abs(w[~past] - wb[~past]) / np.maximum(wb[~past], 1e-9)
    assert np.median(rel) < 0.02, np.median(rel)


def test_preview_without_a_plan_searches_the_velocity_bound_at_each_point():
    sc = _scaler(curve=False)
    u, du, ddu = (x[:6] for x in _states(1))

    pv, wb = jax.jit(jax.vmap(lambda *x: _to_preview(sc, *x)[-2:]))(u, du, ddu)
    ui, w, wb = np.asarray(pv.u), np.asarray(pv.w), np.asarray(wb)
    past = ui >= float(sc.path.u_end)
    assert np.all(w[past] == 0.0)
    np.testing.assert_allclose(w[~past], np.maximum(wb, 0.0)[~past], rtol=1e-12)


def test_braking_bound_is_at_most_the_bound_where_no_distance_is_left(phases):
    """The braking phase's bound (through the cap search) is a speed that can still brake to
    every point's w: at a point with no distance left (point 0, at u + s₀, where the ramp
    ends) it is at most that point's w."""
    sc, _, out = phases
    v_b, w, delta = np.asarray(out["v"]), np.asarray(out["pv_w"]), np.asarray(out["pv_delta"])
    assert np.all(v_b >= 0.0)
    # a bound above a point's w needs a positive distance to brake; at distance 0 it is w
    at_zero = delta <= 0.0
    assert np.sum(at_zero[:, 0]) >= N_STATES // 2  # point 0 lies where braking can begin (u_{k+1} ≥ u)
    for k in range(N_STATES):
        if np.any(at_zero[k]):
            assert v_b[k] <= np.min(w[k][at_zero[k]]) + 1e-9


def test_cap_search_stays_below_the_ramp_and_the_cap(phases):
    sc, _, out = phases
    v, r = np.asarray(out["v"]), out["ramp"]
    ramping = np.asarray(r.s) > 0
    assert np.all(v[ramping] <= np.asarray(r.w)[ramping] + 1e-12)
    assert np.all(v >= 0.0)


def test_anticipation_moves_s_only_towards_zero(phases):
    _, _, out = phases
    b0, b1 = out["rep1"].bounds, out["rep2"].bounds
    lo0, hi0, lo1, hi1 = (np.asarray(x) for x in (b0.ddu_min, b0.ddu_max, b1.ddu_min, b1.ddu_max))
    assert np.all(hi1 <= hi0) and np.all(lo1 >= lo0)
    assert np.all(hi1 >= np.minimum(hi0, np.maximum(lo0, 0.0)) - 1e-12)
    assert np.all(lo1 <= np.maximum(lo0, np.minimum(hi0, 0.0)) + 1e-12)
    changed = (hi1 != hi0) | (lo1 != lo0)
    kind = np.asarray(out["rep2"].binding.kind)
    fields = _rows.Bounds._fields
    moved = (hi1 != hi0)
    assert np.all(kind[moved, fields.index("ddu_max")] == int(js.Kind.FEASIBILITY))
    assert changed.shape == (N_STATES,)


def _time_to_reach(x, u, v0, a, t0):
    """When the motion from (u, u̇ = v0, ü = a ≥ 0) reaches x ≥ u: ü ramped to 0 over t0 by a
    constant jerk, then the peak speed held (the continuation anticipation plans with), by
    bisection on its position."""
    J = a / t0 if t0 > 0 else 0.0
    v_pk = v0 + a * t0 - 0.5 * J * t0 * t0

    def pos(t):
        tr = min(t, t0)
        return u + v0 * tr + a * tr * tr / 2 - J * tr**3 / 6 + v_pk * max(t - t0, 0.0)

    lo, hi = 0.0, 1.0
    while pos(hi) < x:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if pos(mid) < x else (lo, mid)
    return hi


def test_anticipation_counts_no_more_time_than_the_ramp_takes_to_reach_a_point(phases):
    """The time anticipation widens a point's interval by (``reach_times``) is at most the
    time the motion takes to get from u_{k+1} to the point before it while ü > 0 is ramped
    to 0 and the peak speed held. Counted at the current speed u̇ (as before), it was longer
    wherever ü > 0: the point's cap on ü then fell faster along the ramp than the ramp jerk
    could lower ü (here the old count exceeds the ramp's time in the states with ü > 0)."""
    sc, (u, du, ddu), out = phases
    r, reach, pu, u_next = out["ramp"], np.asarray(out["reach"]), np.asarray(out["pv_u"]), np.asarray(out["u_next"])
    checked = longer = 0
    for k in range(N_STATES):
        v0, a, t0 = max(float(du[k]), 0.0), max(float(ddu[k]), 0.0), float(r.t[k])
        if v0 + 0.5 * a * t0 < 1e-3:  # the floor of the speed (a point reached at once)
            continue
        start = _time_to_reach(u_next[k], float(u[k]), v0, a, t0)
        t_pt = np.array([_time_to_reach(x, float(u[k]), v0, a, t0) for x in pu[k]]) - start
        t_prev = np.maximum(np.concatenate([t_pt[:1], t_pt[:-1]]), 0.0)
        assert np.all(reach[k] <= t_prev * (1 + 1e-9) + 1e-12), k
        old = np.maximum((pu[k] - u_next[k]) / max(float(du[k]), 1e-3), 0.0)
        old = np.concatenate([old[:1], old[:-1]])
        longer += int(a > 0 and np.any(old > t_prev * 1.01))
        checked += 1
    assert checked >= N_STATES // 2
    assert longer >= 3


def test_braking_distance_of_the_bound_on_a_single_far_target():
    """One target at a known distance with constant authorities: the closed-form braking
    speed is the v whose jerk-limited braking distance is that distance."""
    from jaxscale.bounds._braking import max_speed_to_brake

    w, delta, A, J = jnp.asarray(0.3), jnp.asarray(0.4), jnp.asarray(5.0), jnp.asarray(80.0)
    v = max_speed_to_brake(w, delta, A, J)
    assert float(brake_distance(v, w, A, J)) == pytest.approx(0.4, rel=1e-10)
