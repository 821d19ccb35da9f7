"""The scaling filter against analytic minimum times, Ruckig, and its behaviour list."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import const_bounds, run_filter, settle_index, step_ref

import jaxscale as js
from jaxscale.filter._filter import _braking_displacement, _s2a

T = 1e-3


def _double_s_time(L, V, A, J):
    if V * J >= A * A:
        ta = A / J + V / A
    else:
        ta = 2 * math.sqrt(V / J)
    if L >= V * ta:
        return ta + L / V
    if L >= 2 * A**3 / J**2:
        return A / J + math.sqrt(A * A / J / J + 4 * L / A)
    return 4 * (L / (2 * J)) ** (1 / 3)


_s2a_jit = jax.jit(_s2a)  # called once per simulated period: compiled once, not op by op


def _braking_bruteforce(g, a, rp, rm, ap, am):
    total = 0.0
    for _ in range(200000):
        t = float(np.clip(_s2a_jit(jnp.asarray(g), rp, rm), -am, ap))
        a = float(np.clip(t, a - rm, a + rp))
        g += a
        total += g
        if abs(g) < 1e-13 and abs(a) < 1e-13:
            return total
    raise AssertionError("brute-force braking did not stop")


def test_braking_displacement_closed_form_matches_simulation():
    rng = np.random.default_rng(1)
    draws = []
    for _ in range(150):
        rp, rm = rng.uniform(0.1, 1.0, 2)
        s = max(rp, rm)
        rp, rm = rp / s, rm / s
        ap, am = rng.uniform(0.3, 40.0, 2)
        g = float(rng.normal() * rng.choice([0.5, 10.0, 2000.0]))
        a = float(rng.uniform(-1.3 * am, 1.3 * ap))
        draws.append((g, a, rp, rm, ap, am))
    # the closed form once for all draws (one program; eagerly, one dispatch per operation)
    got = np.asarray(jax.jit(jax.vmap(_braking_displacement))(*map(jnp.asarray, zip(*draws, strict=True))))
    for x, d in zip(got, draws, strict=True):
        want = _braking_bruteforce(*d)
        assert abs(float(x) - want) <= 1e-9 * (1.0 + abs(want)), d


def test_rest_to_rest_symmetric_matches_analytic_double_s():
    n = 2500
    out = run_filter(js.filter_init(0.0), step_ref(n, 1.0), const_bounds(n), T)
    k = settle_index(out, 1.0)
    t_star = _double_s_time(1.0, 1.0, 5.0, 50.0)
    assert t_star == pytest.approx(1.3)
    assert 0 <= k - t_star / T <= 4
    assert float(jnp.max(out.u)) <= 1.0 + 1e-12  # no overshoot
    assert float(jnp.min(out.du)) >= -1e-12  # velocity never reverses


@pytest.mark.parametrize("seed", range(12))
def test_rest_to_rest_no_slower_than_ruckig(seed):
    ruckig = pytest.importorskip("ruckig")
    rng = np.random.default_rng(seed)
    L = float(rng.uniform(0.05, 3.0)) * rng.choice([-1, 1])
    vp, vm = rng.uniform(0.3, 2.0, 2)
    ap, am = rng.uniform(1.0, 10.0, 2)
    j = float(rng.uniform(10.0, 200.0))
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [L], [0.0], [0.0]
    inp.max_velocity, inp.min_velocity = [vp], [-vm]
    inp.max_acceleration, inp.min_acceleration = [ap], [-am]
    inp.max_jerk = [j]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) in (ruckig.Result.Working, ruckig.Result.Finished)
    n = int(traj.duration / T) + 200
    b = const_bounds(n, (-vm, vp), (-am, ap), (-j, j))
    out = run_filter(js.filter_init(0.0), step_ref(n, L), b, T)
    k = settle_index(out, L)
    assert k < n - 100, "did not settle"
    assert k * T <= traj.duration + 4 * T
    # No overshoot, bounds held at every sample.
    assert float(jnp.max(jnp.sign(L) * (out.u - L))) <= 1e-12 * abs(L)
    tol = 1e-9
    assert np.all(np.asarray(out.du) <= vp + tol) and np.all(np.asarray(out.du) >= -vm - tol)
    assert np.all(np.asarray(out.ddu) <= ap + tol) and np.all(np.asarray(out.ddu) >= -am - tol)
    assert np.all(np.abs(np.asarray(out.dddu)) <= j * (1 + 1e-12))


def _random_bounds(rng, n, n_changes):
    """Piecewise-constant asymmetric bounds that change at random times (all contain 0)."""
    cols = []
    for lo_rng, hi_rng in (((0.2, 2.0), (0.2, 2.0)), ((1.0, 8.0), (1.0, 8.0)), ((10.0, 150.0), (10.0, 150.0))):
        knots = np.sort(rng.integers(0, n, n_changes))
        lo, hi = np.empty(n), np.empty(n)
        start = 0
        for k in list(knots) + [n]:
            lo[start:k], hi[start:k] = -rng.uniform(*lo_rng), rng.uniform(*hi_rng)
            start = k
        cols += [lo, hi]
    return js.Bounds(*(jnp.asarray(c) for c in cols))


@pytest.mark.parametrize("seed", range(6))
def test_random_time_varying_bounds_jerk_always_inside_and_recovery(seed):
    rng = np.random.default_rng(100 + seed)
    n = 6000
    b = _random_bounds(rng, n, 6)
    t = np.arange(n) * T
    kind = seed % 3
    if kind == 0:  # steps
        r = np.where(t < 2.0, rng.uniform(-2, 2), rng.uniform(-2, 2)) + 0 * t
        ref = js.Reference(jnp.asarray(r), jnp.zeros(n), jnp.zeros(n), jnp.zeros(n))
    elif kind == 1:  # ramp
        c = rng.uniform(-1.5, 1.5)
        ref = js.Reference(jnp.asarray(c * t), jnp.full(n, c), jnp.zeros(n), jnp.zeros(n))
    else:  # sinusoid
        w, amp = rng.uniform(1, 4), rng.uniform(0.1, 1)
        ref = js.Reference(jnp.asarray(amp * np.sin(w * t)), jnp.asarray(amp * w * np.cos(w * t)),
                           jnp.asarray(-amp * w * w * np.sin(w * t)), jnp.asarray(-amp * w**3 * np.cos(w * t)))
    out = run_filter(js.filter_init(0.0), ref, b, T)
    v, a, j = (np.asarray(x) for x in (out.du, out.ddu, out.dddu))
    B = [np.asarray(x) for x in b]
    assert np.all(np.isfinite(v)) and np.all(np.isfinite(a))
    # Jerk is inside its bounds at every step, bound changes included.
    assert np.all(j >= B[4] - 1e-9) and np.all(j <= B[5] + 1e-9)
    # Velocity/acceleration are inside except within the recovery window after a bound drops:
    # bounded by the minimum-time recovery from the worst state (1 s is far beyond it here).
    change = np.zeros(n, bool)
    for x in B:
        change[1:] |= np.diff(x) != 0
    recent = np.convolve(change.astype(float), np.ones(1000))[:n] > 0
    tol = 1e-9
    viol_v = (v > B[1] + tol) | (v < B[0] - tol)
    viol_a = (a > B[3] + tol) | (a < B[2] - tol)
    assert not np.any(viol_v & ~recent)
    assert not np.any(viol_a & ~recent)


def test_velocity_outside_returns_in_minimum_time():
    n = 1000
    s0 = js.filter_init(0.0, 2.0, 0.0)
    out = run_filter(s0, step_ref(n, 100.0), const_bounds(n, (-1.0, 1.0), (-4.0, 4.0), (-40.0, 40.0)), T)
    v = np.asarray(out.du)
    k = int(np.argmax(v <= 1.0 + 1e-9)) + 1
    t_opt = 4.0 / 40.0 + 1.0 / 4.0  # A/J + ΔV/A, ΔV = 1 ≥ A²/J
    assert abs(k - t_opt / T) <= 2
    assert np.all(v[k:] <= 1.0 + 1e-9)
    assert float(out.dddu[0]) == pytest.approx(-40.0)  # jerk inside at once


def test_acceleration_outside_returns_at_full_jerk():
    n = 200
    s0 = js.filter_init(0.0, 0.0, 6.0)
    out = run_filter(s0, step_ref(n, 100.0), const_bounds(n, (-10.0, 10.0), (-4.0, 4.0), (-40.0, 40.0)), T)
    a = np.asarray(out.ddu)
    k = int(np.argmax(a <= 4.0 + 1e-9)) + 1
    assert k == math.ceil((6.0 - 4.0) / (T * 40.0))
    assert np.all(np.asarray(out.dddu[: k - 1]) == pytest.approx(-40.0))


def test_feasible_smooth_reference_is_tracked_exactly():
    n = 3000
    t = np.arange(n) * T
    w, amp = 2.0, 0.3
    ref = js.Reference(jnp.asarray(amp * np.sin(w * t)), jnp.asarray(amp * w * np.cos(w * t)),
                       jnp.asarray(-amp * w * w * np.sin(w * t)), jnp.asarray(-amp * w**3 * np.cos(w * t)))
    s0 = js.filter_init(0.0, amp * w, 0.0)
    out = run_filter(s0, ref, const_bounds(n, (-1.0, 1.0), (-5.0, 5.0), (-50.0, 50.0)), T)
    # The output at step k is the state at t_{k+1}.
    e = np.asarray(out.u[:-1]) - amp * np.sin(w * t[1:])
    assert np.max(np.abs(e)) <= 1e-9


def test_ramp_reference_rejoined_without_overshoot():
    n = 3000
    t = np.arange(1, n + 1) * T
    c, r0 = 0.8, 0.5
    ref = js.Reference(jnp.asarray(r0 + c * (t - T)), jnp.full(n, c), jnp.zeros(n), jnp.zeros(n))
    out = run_filter(js.filter_init(0.0), ref, const_bounds(n, (0.0, 1.2), (-3.0, 3.0), (-30.0, 30.0)), T)
    e = np.asarray(out.u) - (r0 + c * t)
    assert np.all(e <= 1e-12)  # never passes the reference
    k = int(np.nonzero(np.abs(e) > 1e-9)[0][-1]) + 1
    assert k < 2500 and np.all(np.abs(e[k:]) <= 1e-9)


def test_rejoin_after_discontinuous_reference_acceleration():
    # Paper's time law (42): ü_d drops from 4 to 0 at t = 0.5 s (infeasible with finite jerk).
    law = js.paper.paper_time_law()
    n = 2500
    t = jnp.arange(n) * T
    ref = jax.vmap(law)(t)
    s0 = js.filter_init(0.0, 0.0, 4.0)  # the reference's own initial state
    out = run_filter(s0, ref, const_bounds(n, (0.0, 10.0), (-20.0, 20.0), (-100.0, 100.0)), T)
    r_next = np.asarray(jax.vmap(law)(t + T).u)
    e = np.asarray(out.u) - r_next
    jump = int(0.5 / T)
    assert np.max(np.abs(e[: jump - 1])) <= 1e-9  # feasible stretch tracked exactly
    assert np.max(e[jump:]) > 1e-4  # it had to leave the reference
    after = e[jump : int(1.5 / T) - 1]  # up to the next discontinuity of (42), at 1.5 s
    # re-joins from one side only (no overshoot) and then stays on the reference
    assert np.min(after) >= -1e-9
    settle = int(np.nonzero(np.abs(after) > 1e-9)[0][-1]) + 1
    assert settle < 0.6 * after.size
    assert np.max(np.abs(after[settle:])) <= 1e-9


def test_infeasible_bound_sets_stay_finite():
    n = 400
    b = js.Bounds(jnp.full(n, 1.0), jnp.full(n, 0.5), jnp.full(n, 2.0), jnp.full(n, 1.0),
                  jnp.full(n, 0.0), jnp.full(n, 0.0))
    out = run_filter(js.filter_init(0.0), step_ref(n, 1.0), b, T)
    for x in out:
        assert np.all(np.isfinite(np.asarray(x)))
    # Crossed pairs are resolved at their midpoint: acceleration ends at 1.5 only if jerk allows;
    # with J = 0 the jerk authority is the tiny floor: the state barely moves.
    assert float(jnp.max(jnp.abs(out.dddu))) < 1e-6


def test_unbounded_inputs_are_finite():
    n = 50
    inf = jnp.inf
    b = js.Bounds(jnp.full(n, -inf), jnp.full(n, inf), jnp.full(n, -inf), jnp.full(n, inf),
                  jnp.full(n, -100.0), jnp.full(n, 100.0))
    out = run_filter(js.filter_init(0.0), step_ref(n, 1.0), b, T)
    assert all(np.all(np.isfinite(np.asarray(x))) for x in out)


def test_broadcasting_batch_shapes_and_float32():
    s = js.filter_init(jnp.zeros((3, 4), jnp.float32))
    r = js.Reference(jnp.ones((4,), jnp.float32), 0.0, 0.0)
    b = js.Bounds(-1.0, 1.0, -5.0, 5.0, -50.0, 50.0)
    s2 = jax.jit(js.filter_step)(s, r, b, jnp.float32(1e-3))
    assert s2.u.shape == (3, 4) and s2.u.dtype == jnp.float32
    # float32 rest-to-rest settles close to the float64 time and never overshoots
    n = 1500
    bnd = js.Bounds(*(x.astype(jnp.float32) for x in const_bounds(n)))
    ref = js.Reference(*(x.astype(jnp.float32) for x in step_ref(n, 1.0)))
    out = run_filter(js.filter_init(jnp.float32(0.0)), ref, bnd, jnp.float32(T))
    u = np.asarray(out.u, np.float64)
    assert u.max() <= 1.0 + 1e-6
    k = int(np.argmax(np.abs(u - 1.0) <= 1e-6))
    assert abs(k + 1 - 1300) <= 3
    assert np.all(np.abs(np.asarray(out.dddu)) <= 50.0 * (1 + 1e-6))


def test_falling_velocity_bound_is_ridden_without_lag_when_its_rate_is_given():
    """R⁺(t) = 1 − 2t (the bound for u̇_{k+1}), far reference: with du_max_rate = −2 the
    guard rides the bound (u̇_{k+1} ≤ R⁺_k); the constant-bound guard settles behind it."""
    n, c = 300, 2.0
    t = np.arange(n) * T
    rhi = jnp.asarray(1.0 - c * t)
    b = const_bounds(n, (-1.0, 1.0), (-20.0, 20.0), (-2000.0, 2000.0))._replace(du_max=rhi)
    s0 = js.filter_init(0.0, 1.0, 0.0)

    @jax.jit
    def run(rate):
        def body(s, x):
            r, bb = x
            s2 = js.filter_step(s, r, bb, T, du_max_rate=rate)
            return s2, s2

        return jax.lax.scan(body, s0, (step_ref(n, 100.0), b))[1]

    lag = np.asarray(run(0.0).du) - np.asarray(rhi)  # out[k] is u̇_{k+1}, R⁺_k bounds it
    ride = np.asarray(run(-c).du) - np.asarray(rhi)
    assert np.max(lag[20:]) > 0.5 * c * T  # the constant-bound guard lags by ~ĊT/2 or more
    assert np.max(ride) <= 1e-9
    assert np.min(ride[50:]) >= -1e-6  # and rides it, not below it
    ddu = np.asarray(run(-c).ddu)
    assert np.allclose(ddu[50:], -c, atol=1e-6)
