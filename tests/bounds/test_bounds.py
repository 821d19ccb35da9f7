"""Bounds estimator: rows → intervals, against brute force on a grid."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale import bounds as _bounds
from jaxscale.bounds._rows import lower_end, upper_end


def _brute(c, d, lo, hi, grid):
    ok = np.ones_like(grid, bool)
    for ci, di, li, hi_ in zip(c, d, lo, hi):
        ok &= (li <= ci * grid + di + 1e-12) & (ci * grid + di <= hi_ + 1e-12)
    return ok


@pytest.mark.parametrize("seed", range(40))
def test_intersection_matches_grid(seed):
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 6))
    c = rng.normal(size=m) * rng.choice([1.0, 0.0], size=m, p=[0.8, 0.2])
    d = rng.normal(size=m)
    lo = d + c * rng.uniform(-3, 0, m) - np.abs(rng.normal(size=m)) * rng.choice([1.0, 0.0], size=m, p=[0.7, 0.3])
    hi = lo + rng.uniform(0, 3, m)
    rows = _bounds.Rows(js.Kind.VELOCITY, *(jnp.asarray(x) for x in (c, d, lo, hi)))
    iv = _bounds.intersect([rows])
    grid = np.linspace(-1e3, 1e3, 400001)
    ok = _brute(c, d, lo, hi, grid)
    if bool(iv.empty):
        assert not ok.any() or ok.sum() <= 1  # empty (or a single touching point)
    else:
        assert ok.any()
        inside = (grid >= float(iv.lo)) & (grid <= float(iv.hi))
        assert np.all(ok[inside])
        margin = 2 * (grid[1] - grid[0])
        outside = (grid < float(iv.lo) - margin) | (grid > float(iv.hi) + margin)
        assert not np.any(ok & outside)


def test_zero_coefficient_rows():
    lo, hi, empty = _bounds.row_interval(jnp.asarray(0.0), jnp.asarray(0.5), jnp.asarray(0.0), jnp.asarray(1.0))
    assert not bool(empty) and float(lo) <= -1e9 and float(hi) >= 1e9
    _, _, empty = _bounds.row_interval(jnp.asarray(0.0), jnp.asarray(2.0), jnp.asarray(0.0), jnp.asarray(1.0))
    assert bool(empty)
    iv = _bounds.intersect([_bounds.Rows(js.Kind.ACCELERATION, jnp.asarray([0.0, 1.0]), jnp.asarray([2.0, 0.0]),
                                         jnp.asarray([0.0, -1.0]), jnp.asarray([1.0, 1.0]))])
    assert bool(iv.empty)  # the c = 0 row is violated whatever x is
    assert np.isfinite(float(iv.lo)) and np.isfinite(float(iv.hi))


@pytest.mark.parametrize("c", [1e-19, -1e-19, 3e-12])
def test_a_rounding_level_coefficient_is_the_zero_coefficient_row(c):
    """A violated row whose coefficient is rounding noise (its admissible x lie beyond ±BIG)
    gives what the c = 0 row gives: no bound, flagged empty. Found on a Menagerie-style Panda
    spline: at a joint's inflection (f'' = 0) the jerk-margin rows' ü coefficient came out
    ±1e-19 in the compiled step and 0 eagerly; two rows with noise of opposite signs made
    S⁻ = +3.5e19 > S⁺ = −3.5e19, an empty acceleration interval on a feasible path."""
    args = (jnp.asarray(2.0), jnp.asarray(0.0), jnp.asarray(1.0))
    lo, hi, empty = _bounds.row_interval(jnp.asarray(c), *args)
    assert bool(empty) and float(lo) == -_bounds.BIG and float(hi) == _bounds.BIG
    assert (float(lo), float(hi), bool(empty)) == tuple(
        float(x) if i < 2 else bool(x) for i, x in enumerate(_bounds.row_interval(jnp.asarray(0.0), *args)))
    # two such rows of opposite signs beside a real one: the real one's interval, flagged empty
    rows = _bounds.Rows(js.Kind.JERK, jnp.asarray([c, -c, 1.0]), jnp.asarray([2.0, 2.0, 0.0]),
                        jnp.asarray([0.0, 0.0, -4.0]), jnp.asarray([1.0, 1.0, 5.0]))
    iv = _bounds.intersect([rows])
    assert (float(iv.lo), float(iv.hi)) == (-4.0, 5.0) and bool(iv.empty)
    # a satisfiable row with a tiny coefficient is no bound either way, and not empty
    lo, hi, empty = _bounds.row_interval(jnp.asarray(c), jnp.asarray(0.5), jnp.asarray(0.0), jnp.asarray(1.0))
    assert not bool(empty) and min(float(lo), -float(hi)) <= -1e9
    # an ordinary row is untouched
    lo, hi, empty = _bounds.row_interval(jnp.asarray(2.0), jnp.asarray(1.0), jnp.asarray(-3.0), jnp.asarray(5.0))
    assert (float(lo), float(hi), bool(empty)) == (-2.0, 2.0, False)


def test_crossed_interval_flagged_and_binding_reported():
    f1 = jnp.asarray([1.0, -2.0])
    vel = [_bounds.Rows(js.Kind.PATH, jnp.ones(1), jnp.zeros(1), jnp.zeros(1), jnp.full(1, 10.0)),
           _bounds.Rows(js.Kind.VELOCITY, f1, jnp.zeros(2), jnp.asarray([-1.0, -1.0]), jnp.asarray([2.0, 3.0]))]
    iv = _bounds.intersect(vel)
    # joint 0: x ∈ [-1, 2]; joint 1: -2x ∈ [-1, 3] → x ∈ [-1.5, 0.5]; path: [0, 10]
    assert float(iv.lo) == pytest.approx(0.0) and float(iv.hi) == pytest.approx(0.5)
    assert int(iv.kind_lo) == js.Kind.PATH and int(iv.joint_lo) == -1
    assert int(iv.kind_hi) == js.Kind.VELOCITY and int(iv.joint_hi) == 1
    crossed = [_bounds.Rows(js.Kind.JERK, jnp.asarray([1.0, 1.0]), jnp.zeros(2), jnp.asarray([2.0, -5.0]),
                            jnp.asarray([3.0, 1.0]))]
    assert bool(_bounds.intersect(crossed).empty)


def test_kinematic_rows_are_the_chain_rule():
    rng = np.random.default_rng(3)
    f1, f2, f3 = (jnp.asarray(rng.normal(size=3)) for _ in range(3))
    du, ddu = jnp.asarray(0.7), jnp.asarray(-0.3)
    lim = js.JointLimits(qd=js.limit(-np.ones(3), np.ones(3)), qdd=js.limit(-2 * np.ones(3), 3 * np.ones(3)),
                         qddd=js.limit(-20 * np.ones(3), 10 * np.ones(3)))
    rep = _bounds.report_of(*_bounds.kinematic_rows(f1, f2, f3, du, ddu, lim, js.PathLimits()))
    b = rep.bounds
    for x, lo_, hi_, qlo, qhi, dterm in (
        (np.linspace(-50, 50, 200001), b.du_min, b.du_max, -1, 1, 0 * f1),
        (np.linspace(-50, 50, 200001), b.ddu_min, b.ddu_max, -2, 3, f2 * du**2),
        (np.linspace(-500, 500, 200001), b.dddu_min, b.dddu_max, -20, 10, f3 * du**3 + 3 * f2 * du * ddu),
    ):
        q = np.asarray(f1)[:, None] * x[None] + np.asarray(dterm)[:, None]
        ok = np.all((q >= qlo - 1e-12) & (q <= qhi + 1e-12), axis=0)
        if lo_ is b.du_min:
            ok &= x >= 0  # no backward motion (R⁻ = 0)
        sel = x[ok]
        step = x[1] - x[0]
        assert float(lo_) == pytest.approx(sel.min(), abs=2 * step)
        assert float(hi_) == pytest.approx(sel.max(), abs=2 * step)


def test_limit_validation_names_the_argument():
    with pytest.raises(ValueError, match="lower limit above upper"):
        js.limit([1.0], [0.0])
    with pytest.raises(ValueError, match="NaN"):
        js.limit([np.nan], [0.0])


def _reference_intersection(groups):
    """max/argmax over the concatenated rows in numpy (first row wins a tie, NaN wins; a row
    with a NaN term is NaN, its c zero or not)."""
    lo_cols, hi_cols, kinds, joints = [], [], [], []
    shape = np.broadcast_shapes(*[np.shape(g.c)[:-1] for g in groups])
    for g in groups:
        c = np.broadcast_to(np.asarray(g.c, float), shape + np.shape(g.c)[-1:])
        d = np.broadcast_to(np.asarray(g.d, float), c.shape)
        lo, hi = np.broadcast_to(g.lo, c.shape), np.broadcast_to(g.hi, c.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = (lo - d) / c, (hi - d) / c
        nan = np.isnan(c) | np.isnan(d) | np.isnan(lo) | np.isnan(hi)  # a NaN row, whatever its c
        lo_cols.append(np.where(nan, np.nan, np.where(c > 0, a, np.where(c < 0, b, -_bounds.BIG))))
        hi_cols.append(np.where(nan, np.nan, np.where(c > 0, b, np.where(c < 0, a, _bounds.BIG))))
        kinds += [int(g.kind)] * c.shape[-1]
        joints += [-1] * c.shape[-1] if g.kind == _bounds.Kind.PATH else list(range(c.shape[-1]))
    x_lo, x_hi = np.concatenate(lo_cols, -1), np.concatenate(hi_cols, -1)

    def arg(x, pick):
        nan = np.isnan(x)
        return np.where(nan.any(-1), np.argmax(nan, -1), pick(np.where(nan, 0.0, x), -1))

    i_lo, i_hi = arg(x_lo, np.argmax), arg(x_hi, np.argmin)
    return np.max(x_lo, -1), np.min(x_hi, -1), np.asarray(kinds)[i_lo], np.asarray(joints)[i_lo], \
        np.asarray(kinds)[i_hi], np.asarray(joints)[i_hi]


@pytest.mark.parametrize("seed", range(3))
def test_intersection_and_binding_rows_match_max_argmax_with_ties_and_nan(seed):
    rng = np.random.default_rng(seed)
    for trial in range(40):
        groups = []
        for kind, m in ((_bounds.Kind.PATH, 1), (_bounds.Kind.VELOCITY, 3), (_bounds.Kind.TORQUE, 3)):
            c = np.round(rng.normal(size=(5, m)) * (rng.uniform(size=(5, m)) > 0.2))  # zeros and ties
            d = np.round(rng.normal(size=(5, m)), 1)
            if trial % 4 == 0:
                d[rng.uniform(size=d.shape) < 0.15] = np.nan
            lo, hi = -np.round(rng.uniform(0.1, 2, m), 1), np.round(rng.uniform(0.1, 2, m), 1)
            groups.append(_bounds.Rows(kind, jnp.asarray(c), jnp.asarray(d), jnp.asarray(lo), jnp.asarray(hi)))
        got = _bounds.intersect(groups)
        want = _reference_intersection(groups)
        for x, y in zip((got.lo, got.hi, got.kind_lo, got.joint_lo, got.kind_hi, got.joint_hi), want, strict=True):
            np.testing.assert_array_equal(np.asarray(x), y)


@pytest.mark.parametrize("seed", range(3))
def test_intersection_of_many_groups_of_other_shapes(seed):
    """The tree over the rows: any number of rows (1 to ~60, not a power of two), groups of
    different batch shapes broadcast together, ties (±0 among them) and NaN: the same bounds,
    binding rows and empty flags as max/argmax over the concatenated rows."""
    rng = np.random.default_rng(100 + seed)
    kinds = [_bounds.Kind.PATH, _bounds.Kind.VELOCITY, _bounds.Kind.TORQUE, _bounds.Kind.JERK_MARGIN]
    for trial in range(10):
        groups = []
        for _ in range(rng.integers(1, 9)):
            m = int(rng.integers(1, 8))
            lead = [(), (4,), (3, 4)][rng.integers(3)]
            c = np.round(rng.normal(size=lead + (m,)) * (rng.uniform(size=lead + (m,)) > 0.2))
            d = np.round(rng.normal(size=lead + (m,)), 1) * rng.choice([1.0, -1.0], lead + (m,))
            if trial % 3 == 0:
                d[rng.uniform(size=d.shape) < 0.1] = np.nan
            lo, hi = -np.round(rng.uniform(0.0, 2, m), 1), np.round(rng.uniform(0.0, 2, m), 1)
            groups.append(_bounds.Rows(kinds[rng.integers(len(kinds))], jnp.asarray(c), jnp.asarray(d),
                                       jnp.asarray(lo), jnp.asarray(hi)))
        got = _bounds.intersect(groups)
        lo, hi, k_lo, j_lo, k_hi, j_hi = _reference_intersection(groups)
        shape = np.broadcast_shapes(*[np.shape(g.c)[:-1] for g in groups])
        for x, y in zip((got.lo, got.hi, got.kind_lo, got.joint_lo, got.kind_hi, got.joint_hi),
                        (lo, hi, k_lo, j_lo, k_hi, j_hi), strict=True):
            assert np.shape(x) == shape
            np.testing.assert_array_equal(np.asarray(x), np.broadcast_to(y, shape))
        want_empty = np.broadcast_to(lo > hi, shape).copy()
        for g in groups:
            c, d = np.broadcast_to(np.asarray(g.c), shape + np.shape(g.c)[-1:]), np.asarray(g.d)
            d = np.broadcast_to(d, c.shape)
            want_empty |= ((c == 0) & ((d < np.asarray(g.lo)) | (d > np.asarray(g.hi)))).any(-1)
        np.testing.assert_array_equal(np.asarray(got.empty), want_empty)


def _random_groups(rng, kinds, nan: bool, d_scale: float, lo_min: float) -> list:
    """1 to 6 groups of 1 to 7 rows, batch shapes (), (4,) or (3, 4): coefficients rounded to
    0.1 (zeros among them), offsets d_scale·N(0, 1) rounded to 0.1 (ties), two-sided limits
    with |lo|, hi in [lo_min, 2]; ``nan``: some rows NaN (where c = 0 too, c is NaN: the row's
    terms are NaN)."""
    groups = []
    for _ in range(rng.integers(1, 7)):
        m = int(rng.integers(1, 8))
        lead = [(), (4,), (3, 4)][rng.integers(3)]
        c = np.round(rng.normal(size=lead + (m,)) * (rng.uniform(size=lead + (m,)) > 0.2), 1)
        d = np.round(rng.normal(size=lead + (m,)) * d_scale, 1)
        if nan:
            bad = rng.uniform(size=d.shape) < 0.05
            d[bad], c[bad & (c == 0)] = np.nan, np.nan
        lo, hi = -np.round(rng.uniform(lo_min, 2, m), 1), np.round(rng.uniform(lo_min, 2, m), 1)
        groups.append(_bounds.Rows(kinds[rng.integers(len(kinds))], jnp.asarray(c), jnp.asarray(d),
                                   jnp.asarray(lo), jnp.asarray(hi)))
    return groups


@pytest.mark.parametrize("seed", range(3))
def test_rows_contain_is_the_intersection_holding_the_margin(seed):
    """rows_contain(groups, m) (the feasibility test) against the intersection's ends and empty
    flag, and against numpy row by row: groups of different batch shapes, c = 0 rows (held
    only where d is within its limits), NaN, and m exactly on an end (held: the ends are
    closed)."""
    rng = np.random.default_rng(200 + seed)
    kinds = [_bounds.Kind.PATH, _bounds.Kind.ACCELERATION, _bounds.Kind.TORQUE, _bounds.Kind.JERK_MARGIN]
    seen = set()
    for trial in range(10):
        groups = _random_groups(rng, kinds, trial % 3 == 0, d_scale=0.3, lo_min=0.2)
        shape = np.broadcast_shapes(*[np.shape(g.c)[:-1] for g in groups])
        iv = _bounds.intersect(groups)
        margin = np.minimum(-np.asarray(iv.lo), np.asarray(iv.hi))  # an end exactly, where finite
        for m in (np.zeros(shape), np.full(shape, 0.05), np.where(np.isfinite(margin), np.maximum(margin, 0), 0.1)):
            got = np.asarray(_bounds.rows_contain(groups, jnp.asarray(m)))
            assert got.shape == shape
            want_iv = (np.asarray(iv.lo) <= -m) & (np.asarray(iv.hi) >= m) & ~np.asarray(iv.empty)
            np.testing.assert_array_equal(got, want_iv)
            want, tie = np.ones(shape, bool), np.zeros(shape, bool)
            for g in groups:
                c = np.broadcast_to(np.asarray(g.c), shape + np.shape(g.c)[-1:])
                d = np.broadcast_to(np.asarray(g.d), c.shape)
                ends = [c * s * m[..., None] + d for s in (-1.0, 1.0)]  # the row at ü = ∓m
                with np.errstate(invalid="ignore"):
                    held = np.all([(e >= np.asarray(g.lo)) & (e <= np.asarray(g.hi)) for e in ends], 0)
                    near = [np.abs(e - b) < 1e-9 for e in ends for b in (np.asarray(g.lo), np.asarray(g.hi))]
                want &= held.all(-1)
                tie |= np.any(near, 0).any(-1)
            # the products c·(∓m) + d against the limits, away from the ends (there rounding
            # decides, and the ends themselves are checked against the intersection above)
            np.testing.assert_array_equal(got[~tie], want[~tie])
            seen.update(np.unique(got).tolist())
    assert seen == {False, True}


@pytest.mark.parametrize("seed", range(3))
def test_rows_margin_and_lower_end_are_the_intersections(seed):
    """rows_margin (the look-ahead's jerk authority) is min(−lo, hi) of the intersection,
    lower_end its lo and upper_end its hi with the joint of the row setting it, exactly (NaN
    rows, c = 0 rows, ties, groups of different batch shapes), also against the numpy
    reference; where no rows tie, their derivatives in the rows' terms are the
    intersection's."""
    rng = np.random.default_rng(300 + seed)
    kinds = [_bounds.Kind.PATH, _bounds.Kind.JERK, _bounds.Kind.TORQUE_RATE, _bounds.Kind.JERK_MARGIN]
    for trial in range(10):
        groups = _random_groups(rng, kinds, trial % 3 == 0, d_scale=0.5, lo_min=0.0)
        shape = np.broadcast_shapes(*[np.shape(g.c)[:-1] for g in groups])
        iv = _bounds.intersect(groups)
        ref_lo, ref_hi, *_ = _reference_intersection(groups)
        margin, lower = np.asarray(_bounds.rows_margin(groups)), np.asarray(lower_end(groups))
        assert margin.shape == lower.shape == shape
        np.testing.assert_array_equal(margin, np.minimum(-np.asarray(iv.lo), np.asarray(iv.hi)))
        np.testing.assert_array_equal(lower, np.asarray(iv.lo))
        upper, joint = (np.asarray(x) for x in upper_end(groups))
        np.testing.assert_array_equal(upper, np.asarray(iv.hi))
        np.testing.assert_array_equal(joint, np.asarray(iv.joint_hi))
        assert upper.shape == joint.shape == shape
        np.testing.assert_array_equal(margin, np.broadcast_to(np.minimum(-ref_lo, ref_hi), shape))
        np.testing.assert_array_equal(lower, np.broadcast_to(ref_lo, shape))
    # derivatives in d: continuous terms (no ties), one batch shape
    c = jnp.asarray(rng.normal(size=(5, 6)))
    d = jnp.asarray(rng.normal(size=(5, 6)) * 0.3)
    lo, hi = -jnp.asarray(rng.uniform(0.5, 2, 6)), jnp.asarray(rng.uniform(0.5, 2, 6))

    def rows(d_):
        return [_bounds.Rows(_bounds.Kind.JERK, c[:, :4], d_[:, :4], lo[:4], hi[:4]),
                _bounds.Rows(_bounds.Kind.TORQUE_RATE, c[:, 4:], d_[:, 4:], lo[4:], hi[4:])]

    def via_intersect(d_):
        iv = _bounds.intersect(rows(d_))
        return jnp.sum(jnp.minimum(-iv.lo, iv.hi)) + jnp.sum(iv.lo ** 2) + jnp.sum(jnp.sin(iv.hi))

    def direct(d_):
        return (jnp.sum(_bounds.rows_margin(rows(d_))) + jnp.sum(lower_end(rows(d_)) ** 2)
                + jnp.sum(jnp.sin(upper_end(rows(d_))[0])))

    np.testing.assert_allclose(jax.grad(direct)(d), jax.grad(via_intersect)(d), rtol=1e-13, atol=1e-15)
    assert np.count_nonzero(np.asarray(jax.grad(direct)(d))) >= 5


def test_the_row_margin_is_the_row_intervals_at_extremes():
    """rows_margin's closed form per row, min(d − lo, hi − d)/|c|, against row_interval's
    min(−x_lo, x_hi) on every combination of extreme terms: c = ±0, tiny (the row beyond ±BIG,
    clipped), huge, NaN; d and the limits at ±BIG, 0, NaN, d outside the limits."""
    from jaxscale.bounds._limits import BIG
    from jaxscale.bounds._rows import _row_margin

    cs = [0.0, -0.0, 1e-300, -1e-300, 1e-12, -3.0, 0.5, 1e300, np.nan]
    ds = [0.0, 2.5, -2.5, BIG, -BIG, 1e200, np.nan]
    lims = [(-1.0, 1.0), (0.0, 0.0), (-BIG, BIG), (-BIG, 2.0), (0.5, 3.0), (np.nan, 1.0)]
    c, d, k = (np.asarray(x).ravel() for x in np.meshgrid(cs, ds, np.arange(len(lims)), indexing="ij"))
    lo, hi = np.asarray(lims)[k].T
    x_lo, x_hi, _ = _bounds.row_interval(jnp.asarray(c), jnp.asarray(d), jnp.asarray(lo), jnp.asarray(hi))
    want = np.minimum(-np.asarray(x_lo), np.asarray(x_hi))
    got = np.asarray(_row_margin(jnp.asarray(c), jnp.asarray(d), jnp.asarray(lo), jnp.asarray(hi)))
    np.testing.assert_array_equal(got, want)
    assert np.isnan(got).any() and (got == BIG).any() and (got < 0).any()


def test_the_row_hold_is_the_row_intervals_containment_at_extremes():
    """rows_contain's per-row test, _row_hold ≥ m, against row_interval's x_lo ≤ −m, x_hi ≥ m
    and not empty, on every combination of extreme terms (as for the row margin above) and
    margins m = ±0, on an end, just past it, between, BIG, inf and NaN."""
    from jaxscale.bounds._limits import BIG
    from jaxscale.bounds._rows import _row_hold

    cs = [0.0, -0.0, 1e-300, -1e-300, 1e-12, -3.0, 0.5, 1e300, np.nan]
    ds = [0.0, 2.5, -2.5, BIG, -BIG, 1e200, np.nan]
    lims = [(-1.0, 1.0), (0.0, 0.0), (-BIG, BIG), (-BIG, 2.0), (0.5, 3.0), (np.nan, 1.0)]
    c, d, k = (np.asarray(x).ravel() for x in np.meshgrid(cs, ds, np.arange(len(lims)), indexing="ij"))
    lo, hi = np.asarray(lims)[k].T
    x_lo, x_hi, empty = (np.asarray(x) for x in _bounds.row_interval(*(jnp.asarray(x) for x in (c, d, lo, hi))))
    hold = np.asarray(_row_hold(*(jnp.asarray(x) for x in (c, d, lo, hi))))
    ends = np.minimum(-x_lo, x_hi)
    seen = set()
    ends = np.where(ends >= 0, ends, 0.0)  # the test is for m ≥ 0 (or NaN)
    for m in (0.0, -0.0, 0.3, 2.0, BIG, np.inf, np.nan, ends, np.nextafter(ends, np.inf)):
        m = np.broadcast_to(np.asarray(m), c.shape)
        with np.errstate(invalid="ignore"):
            want = (x_lo <= -m) & (x_hi >= m) & ~empty
            got = hold >= m
        np.testing.assert_array_equal(got, want)
        seen.update(np.unique(got).tolist())
    assert seen == {False, True}
    assert np.isnan(hold).any() and (hold == -np.inf).any() and (hold == BIG).any() and (hold < -BIG).any()


def test_a_row_with_a_nan_term_makes_its_bound_nan():
    """A NaN coefficient, or a NaN offset on a zero coefficient, used to read as "c = 0, d not
    outside its limits": the row bounded nothing and the NaN was lost. Now the bound it
    would set is NaN (and reported as binding), so the step's NaN check sees it."""
    ok = _bounds.Rows(_bounds.Kind.ACCELERATION, jnp.asarray([1.0, 2.0]), jnp.asarray([0.0, 0.0]),
                      jnp.asarray([-1.0, -1.0]), jnp.asarray([1.0, 1.0]))
    for c, d in ((np.nan, 0.0), (0.0, np.nan), (np.nan, np.nan)):
        bad = _bounds.Rows(_bounds.Kind.TORQUE, jnp.asarray([c]), jnp.asarray([d]), jnp.asarray([-1.0]),
                           jnp.asarray([1.0]))
        iv = _bounds.intersect([ok, bad])
        assert np.isnan(iv.lo) and np.isnan(iv.hi)
        assert int(iv.kind_lo) == int(iv.kind_hi) == _bounds.Kind.TORQUE
        assert not bool(_bounds.rows_contain([ok, bad], 0.0))
    iv = _bounds.intersect([ok])
    assert float(iv.lo) == -0.5 and float(iv.hi) == 0.5 and bool(_bounds.rows_contain([ok], 0.5))
