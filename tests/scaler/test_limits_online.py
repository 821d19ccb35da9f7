"""Limits that change online: ψ lowered at any period (``scaler_step`` with a new scaler,
``compile_step``'s ``psi``), the plan read at the new ψ, and the transition reported."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale.bounds import _curve
from jaxscale.testing import online

TOL = 1e-3  # the property suite's tolerance: a fraction of each limit's range


def test_a_speed_reduction_at_a_random_period_is_met_after_a_braking_transition():
    """Random RP splines, limits and speeds; ψ lowered to U(0.3, 0.7) at a random time: the
    acceleration, jerk and torque limits hold through the transition, the lowered velocity
    limit from its end on, nothing is NaN, and the transition is one diagnosed event."""
    res = online.run("rp", 4, seed=11, steps=4000, log=lambda *a: None)  # 4 s: the transitions end by 1.5 s
    for c in res["cases"]:
        assert not c["nan"] and not c["empty"], c
        assert max(c["excess"].values()) <= TOL, c
        assert c["later_events"] == 0, c
        assert c["events"] in (0, 1) and (c["events"] == 1) == (c["window"] > 0), c
        assert c["window"] < 1.0, c  # braking, not crawling
    assert sum(c["events"] for c in res["cases"]) >= 2  # the request did cut into the motion


def test_compile_step_with_the_look_ahead_does_not_warn():
    import warnings

    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(js.paper.rp_limits()._replace(tau=None, taud=None), lookahead=js.Lookahead(4)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", js.scaler.GuaranteeWarning)
        js.compile_step(sc)


@pytest.fixture(scope="module")
def rp_plan():
    robot = js.load_robot("rp")
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(
        js.paper.rp_limits(), robot=robot, lookahead=js.Lookahead(16, curve_points=64, refine=2)))
    return sc, js.scaler_init(sc).lookahead.plan


def test_the_plan_read_at_a_lower_psi_is_below_the_plan_built_for_it(rp_plan):
    sc, plan = rp_plan
    assert float(plan.psi) == 1.0
    u = jnp.linspace(0.0, float(sc.path.u_end), 97)
    same = jax.vmap(lambda x: _curve.curve_bound(sc, plan, x))(u)
    curve = np.asarray(plan.curve)
    j = np.asarray(jax.vmap(lambda x: _curve.grid_cell(sc, x, curve.size, u.dtype)[0])(u))
    raw = np.minimum(curve[j], curve[j + 1])
    np.testing.assert_array_equal(np.asarray(same), np.asarray(raw))  # at the plan's own ψ: the plan exactly
    low = js.scaler.with_estimator(sc, psi=0.4)
    read = np.asarray(jax.vmap(lambda x: _curve.curve_bound(low, plan, x))(u))
    np.testing.assert_allclose(read, 0.4 * np.asarray(same), rtol=1e-15)
    fresh = js.bounds.build_plan(low)
    truth = np.asarray(jax.vmap(lambda x: _curve.curve_bound(low, fresh, x))(u))
    assert np.all(read <= truth * (1 + 1e-9)), np.max(read / truth)
    assert np.median(read / truth) > 0.5  # a lower bound, not a collapse to zero


def test_compile_step_takes_psi_at_every_call():
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(js.paper.rp_limits()._replace(tau=None, taud=None)))
    with pytest.warns(js.scaler.GuaranteeWarning, match="lookahead.points is 0"):  # no look-ahead: said
        step = js.compile_step(sc)
    with pytest.warns(js.scaler.GuaranteeWarning):
        slow = js.compile_step(js.scaler.with_estimator(sc, psi=0.4))
    ref = js.Reference(3.0, 1.5, 0.0, 0.0)
    a = b = c = js.scaler_init(sc)
    for _ in range(300):
        a, sa = step(a, ref)
        b, sb = step(b, ref, psi=0.4)
        c, sc_ = slow(c, ref)
    np.testing.assert_array_equal(np.asarray(sb.du), np.asarray(sc_.du))
    np.testing.assert_array_equal(np.asarray(sb.bounds.du_max), np.asarray(sc_.bounds.du_max))
    assert float(sa.du) > float(sb.du) + 0.1  # the override does slow the motion
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="psi"):
            step(a, ref, psi=bad)


def test_the_plans_psi_is_checked(rp_plan):
    sc, plan = rp_plan
    state = js.scaler_init(sc)
    ref = js.Reference(3.0, 1.5, 0.0, 0.0)
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="state.lookahead.plan.psi"):
            js.scaler_step(sc, js.scaler.with_plan(state, plan._replace(psi=jnp.asarray(bad))), ref)
