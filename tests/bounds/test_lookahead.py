"""The bounds estimator's safety mechanisms: closed-form braking, the feasibility bound, the
velocity curve and its braking targets, the look-ahead."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import check_limits_by_finite_differences, planning

import jaxscale as js

RP_LIMITS = js.JointLimits(
    qd=js.limit([-0.8, -0.8], [2.5, 2.5]),
    qdd=js.limit([-8.0, -8.0], [10.0, 10.0]),
    qddd=js.limit([-110.0, -110.0], [180.0, 180.0]),
)
scale_jit = jax.jit(js.scale, static_argnums=2)


def test_closed_form_braking_speed_solves_the_braking_distance():
    """_brake_speed against a numpy bisection of the monotone braking distance, both cases
    (acceleration plateau or not), w = 0 and δ = 0 included; float32 to its precision."""
    from jaxscale.bounds._braking import brake_distance as _brake_distance
    from jaxscale.bounds._braking import brake_speed as _brake_speed

    rng = np.random.default_rng(0)
    n = 4000
    w = rng.uniform(0, 3, n) * (rng.uniform(size=n) > 0.2)
    delta = 10 ** rng.uniform(-6, 1, n) * (rng.uniform(size=n) > 0.05)
    A, J = 10 ** rng.uniform(-2, 2, n), 10 ** rng.uniform(-2, 4, n)

    def dist(v):
        x = np.maximum(v - w, 0.0)
        t = np.where(x >= A * A / J, x / A + A / J, 2.0 * np.sqrt(x / J))
        return 0.5 * (v + w) * t

    lo, hi = w.copy(), w + np.sqrt(2 * A * delta) + 2 * np.cbrt(J * delta**2) + A * A / J
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        ok = dist(mid) <= delta
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    plateau = delta >= (2 * w + A * A / J) * A / J
    assert 0.1 * n < plateau.sum() < 0.9 * n  # both branches exercised
    v = np.asarray(_brake_speed(*(jnp.asarray(x) for x in (w, delta, A, J))))
    np.testing.assert_allclose(v, lo, rtol=1e-13, atol=1e-13)
    # where it plateaus the distance is well conditioned in v: it is met to rounding
    d_got = np.asarray(_brake_distance(jnp.asarray(v), w, A, J))
    np.testing.assert_allclose(d_got[plateau], delta[plateau], rtol=1e-9)
    v32 = np.asarray(_brake_speed(*(jnp.asarray(x, jnp.float32) for x in (w, delta, A, J))))
    assert v32.dtype == np.float32
    np.testing.assert_allclose(v32, lo, rtol=2e-6, atol=1e-6)


def test_feasibility_bound_without_velocity_rows_is_exact_to_its_precision():
    """R̃⁺ with torque limits only (no velocity rows, so the search starts from v_max = BIG)
    against a numpy bisection of MuJoCo's C inverse dynamics: at speed v, τ is affine in ü
    and R̃⁺ is the largest v whose ü interval holds [−m, m] (m: the feasibility margin).
    A bisection of [0, BIG] erred by BIG·2⁻⁴⁰ ≈ 0.009 (0.4 %); float32 to its precision."""
    mujoco = pytest.importorskip("mujoco")
    from jaxscale.bounds._feasibility import velocity_bound as _velocity_bound
    from jaxscale.bounds._sources import speed_terms_of as _speed_terms

    robot = js.perturb_robot(js.load_robot("rp"), damping=0.0, coulomb=0.0)
    tau = js.limit([-20.0, -20.0], [20.0, 20.0])
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(js.JointLimits(tau=tau), robot=robot))
    u = np.linspace(0.0, float(sc.path.u_end), 13)[:-1] + 0.01

    def bound(u):
        d = js.path_derivatives(sc.path, u)
        return _velocity_bound(sc, d, jnp.zeros_like(u), _speed_terms(sc, d))

    got = np.asarray(jax.jit(jax.vmap(bound))(jnp.asarray(u)))
    got32 = np.asarray(jax.jit(jax.vmap(bound))(jnp.asarray(u, jnp.float32)))

    m = js.mj_model("rp")
    m.dof_damping[:] = 0.0
    data = mujoco.MjData(m)

    def inverse(q, dq, ddq):
        data.qpos[:], data.qvel[:], data.qacc[:] = q, dq, ddq
        mujoco.mj_inverse(m, data)
        return data.qfrc_inverse.copy()

    lo, hi = np.asarray(tau.lo), np.asarray(tau.hi)
    want = []
    for ui in u:
        f, f1, f2 = (np.asarray(x, float) for x in js.path_derivatives(sc.path, jnp.asarray(ui))[:3])

        def interval(v):  # the ü with lo ≤ τ0 + a·ü ≤ hi for both joints
            t0 = inverse(f, f1 * v, f2 * v * v)
            a = inverse(f, f1 * v, f2 * v * v + f1) - t0
            with np.errstate(divide="ignore"):  # a joint with a = 0 bounds no ü
                e1, e2 = (lo - t0) / a, (hi - t0) / a
            return np.max(np.minimum(e1, e2)), np.min(np.maximum(e1, e2))

        s_lo, s_hi = interval(0.0)
        margin = sc.estimator.feasibility_margin * max(min(-s_lo, s_hi), 0.0)
        a_, b_ = 0.0, 1e10
        for _ in range(200):
            mid = 0.5 * (a_ + b_)
            s_lo, s_hi = interval(mid)
            good = s_lo <= -margin and s_hi >= margin
            a_, b_ = (mid, b_) if good else (a_, mid)
        want.append(a_)
    want = np.asarray(want)
    assert np.all((want > 0.5) & (want < 10.0))  # the torque rows bind, far below v_max
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert np.all(got <= want * (1 + 1e-12))  # on the feasible side
    np.testing.assert_allclose(got32, want, rtol=2e-5)


def test_max_speed_to_brake_derivatives_match_central_differences():
    """The custom derivative rule of _max_speed_to_brake (implicit function of the braking
    distance; dv = dw where δ = 0), forward and reverse, against central differences of the
    closed form in each argument; its value is the closed form's."""
    from jaxscale.bounds._braking import brake_speed as _brake_speed
    from jaxscale.bounds._braking import max_speed_to_brake as _max_speed_to_brake

    rng = np.random.default_rng(1)
    n = 500
    w, A, J = rng.uniform(0, 2, n), 10 ** rng.uniform(-0.5, 1.5, n), 10 ** rng.uniform(0.5, 3, n)
    delta = rng.uniform(1e-3, 0.5, n) * (np.arange(n) % 5 != 0)  # every fifth: δ = 0, v = w
    args = [jnp.asarray(x) for x in (w, delta, A, J)]
    np.testing.assert_array_equal(_max_speed_to_brake(*args), _brake_speed(*args))
    h = 1e-6
    for i in range(4):
        fwd = jax.vmap(lambda *a, i=i: jax.jvp(lambda x: _max_speed_to_brake(*a[:i], x, *a[i + 1:]),
                                               (a[i],), (jnp.ones_like(a[i]),))[1])(*args)
        rev = jax.vmap(jax.grad(_max_speed_to_brake, argnums=i))(*args)
        np.testing.assert_allclose(rev, fwd, rtol=1e-12, atol=1e-14)
        if i == 1:  # at δ = 0 the root v = w is not differentiable in δ (infinite slope)
            ok = delta > 0
        else:
            ok = np.ones(n, bool)
        up, dn = list(args), list(args)
        up[i], dn[i] = args[i] + h, jnp.maximum(args[i] - h, 0.0)
        fd = (_brake_speed(*up) - _brake_speed(*dn)) / (up[i] - dn[i])
        np.testing.assert_allclose(np.asarray(fwd)[ok], np.asarray(fd)[ok], rtol=1e-4, atol=1e-6)
        if i == 0:
            np.testing.assert_array_equal(np.asarray(fwd)[delta == 0], 1.0)  # v = w: dv = dw
        elif i != 1:
            np.testing.assert_array_equal(np.asarray(fwd)[delta == 0], 0.0)


def _bump(u, p):
    """A 2-joint path whose first joint speeds up sharply near u = 0.5: f'₁ = 1 + (a/w)·sech²."""
    return jnp.stack([u + p["a"] * jnp.tanh((u - 0.5) / p["w"]), 0.3 * u])


BUMP = js.Path(_bump, {"a": jnp.asarray(0.005), "w": jnp.asarray(0.0005)}, 1.0)
# the same dip (R⁺ down to 1/11) five times narrower: ~0.0004 of u, a fifth of a 512-point grid cell
NARROW_BUMP = js.Path(_bump, {"a": jnp.asarray(0.001), "w": jnp.asarray(0.0001)}, 1.0)
BUMP_LIMITS = js.JointLimits(qd=js.limit([-1.0, -1.0], [1.0, 1.0]), qdd=js.limit([-6.0, -6.0], [6.0, 6.0]),
                             qddd=js.limit([-200.0, -200.0], [200.0, 200.0]))


def test_velocity_curve_is_the_velocity_bound_on_its_grid():
    """Kinematic velocity rows only (feasibility off): R⁺(u) = min_i q̇ᵢ⁺/|f'ᵢ(u)|, with f'
    from central differences of the path function — an independent reference — at the
    (n − 1)·refine + 1 samples."""
    sc = js.Scaler(BUMP,
                   js.BoundsEstimator(js.JointLimits(qd=BUMP_LIMITS.qd), feasibility_margin=-1.0, jerk_margin=-1.0))
    planned = planning(sc, 301, refine=4)
    curve = np.asarray(js.bounds.build_plan(planned).curve)
    assert curve.shape == (1201,)
    u = np.linspace(0.0, 1.0, 1201)
    h = 1e-7  # truncation error ~h²·f'''/6 ~ 1e-7 relative at the dip, rounding ~1e-9
    q = lambda x: np.asarray(_bump(jnp.asarray(x), BUMP.params))  # noqa: E731
    f1 = (q(u + h) - q(u - h)) / (2 * h)  # (2, 1201)
    np.testing.assert_allclose(curve, np.min(1.0 / np.abs(f1), axis=0), rtol=1e-6)
    assert curve.min() < 0.15 and curve.max() > 0.99  # the dip: f'₁ up to 1 + 0.005/0.0005
    with pytest.raises(ValueError, match="curve_points"):
        js.bounds.build_plan(planning(sc, 1))
    with pytest.raises(ValueError, match="refine"):
        js.bounds.build_plan(planning(sc, 8, refine=0))

    # differentiable: R⁺ ∝ the velocity limits here, so d Σ R⁺ / d(scale) = Σ R⁺ at scale 1
    def total(k):
        lim = js.JointLimits(qd=js.Limit(BUMP_LIMITS.qd.lo * k, BUMP_LIMITS.qd.hi * k))
        return jnp.sum(js.bounds.build_plan(js.scaler.with_estimator(planned, limits=lim)).curve)

    assert float(jax.grad(total)(1.0)) == pytest.approx(float(curve.sum()), rel=1e-10)


def test_plan_table_gives_the_speed_terms_between_its_samples():
    """The look-ahead's speed terms read from the plan (``Plan.terms``) against the speed
    terms evaluated at the point (two inverse dynamics and their jvp), on a spline with
    three knots, RP with torque and torque-rate rows: exact at the cells' ends; between
    them within linear interpolation's error over one of 127 cells (~cell²/8 times the
    term's second derivative; b' also keeps a kink where f‴ jumps, ~cell/4 times the jump
    of its slope)."""
    from jaxscale.bounds import _curve, _sources

    wp = np.asarray(js.paper.rp_ellipse()(0.0)) + np.random.default_rng(5).uniform(-0.4, 0.4, (5, 2))
    sc = js.Scaler(js.spline_path(wp),
                   js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"), lookahead=js.Lookahead(6)))
    sc = planning(sc, 128, refine=2)
    plan = js.bounds.build_plan(sc)
    assert plan.terms.mass.shape == (128, 2, 2)

    def both(u):
        d = js.path_derivatives(sc.path, u)
        return _curve.table_terms(sc, plan, u, d), _sources.speed_terms_of(sc, d)

    ends = jnp.linspace(0.0, 1.0, 128)
    got, want = jax.jit(jax.vmap(both))(ends)
    for f in want._fields:
        np.testing.assert_allclose(getattr(got, f), getattr(want, f), rtol=1e-9, atol=1e-9, err_msg=f)
    u = jnp.asarray(np.random.default_rng(1).uniform(0.0, 1.0, 600))
    got, want = jax.jit(jax.vmap(both))(u)
    for f in want._fields:  # measured: ≤ 1e-3 of each term's largest value (b' next to a knot)
        err = np.abs(np.asarray(getattr(got, f)) - np.asarray(getattr(want, f))).max()
        assert err <= 2e-3 * np.abs(np.asarray(getattr(want, f))).max() + 1e-12, (f, err)


def test_plan_table_is_differentiable_in_the_model():
    """The plan built inside a traced function follows the model: d/dk of the interpolated
    speed terms at a point between the cells' ends, with the links' masses scaled by k,
    against central differences of the same function (the table is rebuilt at each k)."""
    from jaxscale.bounds import _curve

    wp = np.asarray(js.paper.rp_ellipse()(0.0)) + np.random.default_rng(5).uniform(-0.4, 0.4, (5, 2))
    base = js.Scaler(js.spline_path(wp),
                     js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"), lookahead=js.Lookahead(6)))
    u = jnp.asarray(0.4321)

    def terms(k):
        sc = js.scaler.with_estimator(base, robot=js.perturb_robot(base.estimator.robot, mass=k))
        sc = planning(sc, 16, refine=1)
        st = _curve.table_terms(sc, js.bounds.build_plan(sc), u, js.path_derivatives(sc.path, u))
        return jnp.concatenate([st.a1, st.b, st.da1, st.db])

    g = jax.jacfwd(terms)(1.0)
    h = 1e-5
    fd = (terms(1.0 + h) - terms(1.0 - h)) / (2 * h)
    assert np.max(np.abs(g)) > 0.1  # the masses move these terms
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)


def sampled_plan(c, n_cells: int, k: int):
    """A scaler on BUMP whose look-ahead reads a plan of ``n_cells`` cells of ``k`` samples,
    and a plan holding the samples ``c`` (not built from the scaler)."""
    la = js.Lookahead(4, curve_points=n_cells + 1, refine=k)
    sc = js.Scaler(BUMP, js.BoundsEstimator(js.JointLimits(qd=BUMP_LIMITS.qd), lookahead=la))
    return sc, js.bounds.Plan(jnp.asarray(c), None, jnp.asarray(1.0))


def _brute_targets(c, n_cells, u_next, u_last):
    """Per cell of the grid: (position max(u_j, u_next), the least sample ahead of u_next — both
    ends included — and in the cell holding u_next the curve interpolated there, active)."""
    uf, ug = np.linspace(0.0, 1.0, c.size), np.linspace(0.0, 1.0, n_cells + 1)
    out = []
    for j in range(n_cells):
        cell = (uf >= ug[j] - 1e-12) & (uf <= ug[j + 1] + 1e-12) & (uf > u_next)
        want = c[cell].min() if cell.any() else np.inf
        if ug[j] <= u_next < ug[j + 1]:
            want = min(want, np.interp(u_next, uf, c))
        out.append((max(ug[j], u_next), want, bool(ug[j + 1] > u_next and ug[j] <= u_last)))
    return out


def test_curve_targets_are_the_least_sampled_bound_ahead_in_each_cell():
    """``_curve_targets`` against a brute-force reference on random samples: per cell, the
    least sample strictly ahead of u_{k+1} (both ends included) and, in the cell holding
    u_{k+1}, the curve interpolated there."""
    from jaxscale.bounds._curve import curve_targets as _curve_targets

    rng = np.random.default_rng(3)
    n_cells, k = 12, 5
    c = rng.uniform(0.1, 2.0, n_cells * k + 1)
    sc, plan = sampled_plan(c, n_cells, k)
    for u_next in rng.uniform(0.0, 1.0, 6):
        u_last = min(u_next + 0.3, 1.0)
        pos, auth, val, on = (np.asarray(x) for x in _curve_targets(sc, plan, jnp.asarray(u_next),
                                                                    jnp.asarray(u_last)))
        assert val.shape == (n_cells,) and np.array_equal(auth, pos)  # a grid this small: no window
        for j, (p_ref, v_ref, on_ref) in enumerate(_brute_targets(c, n_cells, u_next, u_last)):
            assert val[j] == pytest.approx(v_ref, rel=1e-12), (u_next, j)
            assert pos[j] == pytest.approx(p_ref, abs=1e-12)
            assert bool(on[j]) == on_ref


def test_curve_targets_beyond_the_window_are_grouped_conservatively():
    """On a grid of 300 cells, the 128 from the one holding u_{k+1} on are the exact targets
    of the brute-force reference; every active cell beyond lies in an active block target
    whose value is no higher, whose position is no farther and whose authority position is
    no nearer, each block the least value / nearest / farthest of its active cells (so
    braking to it is never faster, and no tighter than it must be); a horizon that ends in
    the window leaves every block inactive."""
    from jaxscale.bounds._curve import CURVE_BLOCK as _CURVE_BLOCK
    from jaxscale.bounds._curve import CURVE_WINDOW as _CURVE_WINDOW
    from jaxscale.bounds._curve import curve_targets as _curve_targets

    rng = np.random.default_rng(5)
    n_cells, k = 300, 2
    c = rng.uniform(0.1, 2.0, n_cells * k + 1)
    sc, plan = sampled_plan(c, n_cells, k)
    cell_w = 1.0 / n_cells
    cases = [(0.1, 0.3), (0.1, 0.1 + 100 * cell_w), (0.2, 0.95), (0.0, 1.0), (0.7, 1.0), (0.55, 0.99)]
    for u_next, u_last in cases:
        pos, auth, val, on = (np.asarray(x) for x in _curve_targets(sc, plan, jnp.asarray(u_next),
                                                                    jnp.asarray(u_last)))
        assert val.shape == (_CURVE_WINDOW + -(-n_cells // _CURVE_BLOCK),)
        ref = _brute_targets(c, n_cells, u_next, u_last)
        j = min(int(u_next * n_cells), n_cells - 1)
        s = min(j, n_cells - _CURVE_WINDOW)
        for i in range(_CURVE_WINDOW):  # the window: exact
            p_ref, v_ref, on_ref = ref[s + i]
            assert bool(on[i]) == on_ref, (u_next, i)
            assert pos[i] == pytest.approx(p_ref, abs=1e-12) and auth[i] == pos[i]
            assert val[i] == pytest.approx(v_ref, rel=1e-12)
        beyond = [(i, *ref[i]) for i in range(s + _CURVE_WINDOW, n_cells) if ref[i][2]]
        for b in range(len(val) - _CURVE_WINDOW):
            members = [r for r in beyond if r[0] // _CURVE_BLOCK == b]
            i_b = _CURVE_WINDOW + b
            assert bool(on[i_b]) == bool(members), (u_next, u_last, b)
            if members:
                assert val[i_b] == pytest.approx(min(r[2] for r in members), rel=1e-12)
                assert pos[i_b] == pytest.approx(min(r[1] for r in members), abs=1e-12)
                assert auth[i_b] == pytest.approx(max(r[1] for r in members), abs=1e-12)
        fits = s + _CURVE_WINDOW >= n_cells or u_last < (s + _CURVE_WINDOW) * cell_w  # no cell starts beyond
        assert fits == (not on[_CURVE_WINDOW:].any()), (u_next, u_last)
    assert np.asarray(_curve_targets(sc, plan, jnp.asarray(0.2), jnp.asarray(0.95))[3])[_CURVE_WINDOW:].sum() >= 10


@pytest.mark.slow  # ~100 s; the recorded property cases in CI run with the velocity curve
def test_velocity_curve_lets_the_lookahead_brake_for_a_narrow_dip():
    """R⁺ dips from 1 to 0.09 within ~0.0004 of u = 0.5, a fifth of a cell of the 512-point
    velocity curve. With one sample per cell the dip falls between the samples, and the
    preview points (up to u̇·τ·31/256 ≈ 0.06 apart far ahead) step over it until it is too
    near to brake for with q̈ ≤ 6: q̇₁ runs 3× over its limit, as without the curve
    (measured: 2.998 both). With 8 samples per cell (the default) every limit is met,
    re-checked by finite differences of the sampled q; so too for the same dip five times
    wider."""
    sc = js.Scaler(NARROW_BUMP, js.BoundsEstimator(BUMP_LIMITS, lookahead=js.Lookahead(16)), dt=1e-3)
    law = js.constant_speed(0.9)
    tr = scale_jit(planning(sc, 512, refine=1), law, 3000)
    dq = np.diff(np.asarray(tr.samples.q)[:, 0]) / 1e-3
    assert np.max(dq) > 1.5, np.max(dq)  # one sample per cell: far over the limit of 1
    for path in (NARROW_BUMP, BUMP):
        tr = scale_jit(planning(dataclasses.replace(sc, path=path), 512), law, 3000)
        s = tr.samples
        assert bool(s.done[-1]) and not bool(tr.any_empty)
        n = int(np.argmax(np.asarray(s.done))) + 1
        check_limits_by_finite_differences(s, BUMP_LIMITS, 1e-3, n, rtol=3e-3)


def _line(u, p):
    return p["q0"] + u * p["dq"]


def test_lookahead_anticipation_does_not_block_braking_behind_the_next_sample():
    """A straight joint line (f'' = 0), kinematic rows: the acceleration interval is the same
    at every preview point, so the look-ahead's anticipation must leave S⁻ where it is. With
    ü ≤ 0 the ramp is empty (s₀ = 0) and preview point 0 lies at u, behind u_{k+1}; a large
    jerk authority U⁺ once turned its negative reach into a cap that raised S⁻ to 0 (the
    Panda property suite's seed-21 case 57: braking was blocked while R⁺ fell below u̇)."""
    path = js.Path(_line, {"q0": jnp.asarray([0.1, -0.2]), "dq": jnp.asarray([0.6, 0.3])}, 1.0)
    lim = js.JointLimits(qd=js.limit([-2.0, -2.0], [2.0, 2.0]), qdd=js.limit([-4.0, -4.0], [5.0, 5.0]),
                         qddd=js.limit([-1e5, -1e5], [1e5, 1e5]))

    def bounds(points):
        sc = js.Scaler(path, js.BoundsEstimator(lim, lookahead=js.Lookahead(points)), dt=1e-3)
        return jax.jit(jax.vmap(lambda du, ddu: js.estimate_bounds(sc, jnp.asarray(0.3), du, ddu)[0].bounds))(
            jnp.asarray([0.5, 0.5, 1.0]), jnp.asarray([0.0, -1.0, -2.0]))

    with_la, without = bounds(16), bounds(0)
    # S⁻ = q̈⁻/f'₀ = −4/0.6 on the line, at every point and speed
    np.testing.assert_allclose(np.asarray(without.ddu_min), -4.0 / 0.6, rtol=1e-12)
    np.testing.assert_allclose(np.asarray(with_la.ddu_min), np.asarray(without.ddu_min), rtol=1e-9)


def _chunk_case():
    """The RP spline batch of the chunked-plan tests (three paths, torque and torque-rate rows,
    a 64-point plan refined twice), its path 1 alone, a way to set plan_chunk, and the plan
    with the links' masses and the joints' velocity limits scaled by k."""
    rng = np.random.default_rng(5)
    wp = np.asarray(js.paper.rp_ellipse()(0.0)) + rng.uniform(-0.4, 0.4, (3, 5, 2))
    sc = js.Scaler(js.spline_path(wp),
                   js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"), lookahead=js.Lookahead(6)))
    sc = planning(sc, 64, refine=2)

    def chunk(s, c):
        return js.scaler.with_estimator(s, lookahead=dataclasses.replace(s.estimator.lookahead, plan_chunk=c))

    def massed(s, k):
        lim = s.estimator.limits
        return js.bounds.build_plan(js.scaler.with_estimator(s, robot=js.perturb_robot(s.estimator.robot, mass=k),
                                                             limits=lim._replace(qd=js.Limit(lim.qd.lo * k,
                                                                                             lim.qd.hi * k))))

    one = js.Scaler(jax.tree.map(lambda x: x[1], sc.path), sc.estimator, dt=sc.dt)
    return sc, one, chunk, massed


def _close(got, want):
    for g, w in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        w = np.asarray(w)
        np.testing.assert_allclose(np.asarray(g), w, rtol=1e-12, atol=1e-12 * np.abs(w).max())


def test_plan_built_in_chunks_is_the_plan_built_at_once():
    """``Lookahead.plan_chunk``: the plan's samples and its table evaluated a chunk at a time
    (a lax.map over chunks, the last padded) against all at once, on an RP spline with
    torque and torque-rate rows: 127 samples and 64 table rows in chunks of 7 (both padded).
    The same to rounding (measured: ≤ 2e-13 relative, where XLA fuses the program
    differently), the same derivative in the links' masses and the velocity limits (forward
    mode), and XLA's working memory for the build a small fraction of the all-at-once one."""
    _, one, chunk, massed = _chunk_case()

    def tangent(s):  # (the plan, its derivative in k at k = 1), one compiled program
        return jax.jit(lambda: jax.jvp(lambda k: massed(s, k), (1.0,), (1.0,))).lower().compile()

    at_once, chunked = tangent(one), tangent(chunk(one, 7))
    (want, dwant), (got, dgot) = at_once(), chunked()
    assert want.curve.shape == (127,) and want.terms.mass.shape == (64, 2, 2)
    _close(got, want)
    _close(dgot, dwant)
    assert np.abs(np.asarray(dwant.curve)).max() > 0 and np.abs(np.asarray(dwant.terms.st.b)).max() > 0
    assert chunked.memory_analysis().temp_size_in_bytes < 0.25 * at_once.memory_analysis().temp_size_in_bytes

    for bad in (-1, 2.5, True):
        with pytest.raises(ValueError, match="plan_chunk"):
            js.bounds.build_plan(chunk(one, bad))


@pytest.mark.slow  # ~30 s: two more programs; CI keeps the chunked plan's values and jvp (above)
def test_plan_built_in_chunks_in_reverse_mode_and_in_a_batch():
    """The chunked plan (chunks of 7) differentiated in reverse mode gives the forward-mode
    derivative of the plan built at once, and vmapped over three paths in chunks of 16 (the
    samples padded by one, the table not) its path 1 is path 1's plan built alone at once."""
    sc, one, chunk, massed = _chunk_case()
    want, dwant = jax.jit(lambda: jax.jvp(lambda k: massed(one, k), (1.0,), (1.0,)))()

    def total(k):
        plan = massed(chunk(one, 7), k)
        return jnp.sum(plan.curve) + jnp.sum(plan.terms.st.b)

    np.testing.assert_allclose(float(jax.jit(jax.grad(total))(1.0)),
                               float(jnp.sum(dwant.curve) + jnp.sum(dwant.terms.st.b)), rtol=1e-10)
    plans = jax.jit(jax.vmap(js.bounds.build_plan, in_axes=(js.batch_axes(sc, "path"),)))(chunk(sc, 16))
    _close(jax.tree.map(lambda x: x[1], plans), want)  # path 1 among three, as built alone at once
