"""Reliability (issue 8): one test per bad input (error type + the argument named), value
problems under jit reported in flags with a safe, finite behaviour, infeasibility diagnosed,
float32 next to float64."""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.experimental import checkify

import jaxscale as js

LIM = js.JointLimits(qd=js.limit([-1, -1], [1, 1]), qdd=js.limit([-5, -5], [5, 5]), qddd=js.limit([-50, -50], [50, 50]))
PATH = js.spline_path([[0.0, 0.0], [0.5, 0.2], [0.8, 0.9], [1.0, 1.0]])
LAW = js.constant_speed(1.0)
SCALE = jax.jit(js.scale, static_argnums=2)


def raises(exc, name, fn, *args, **kw):
    with pytest.raises(exc) as info:
        fn(*args, **kw)
    assert name in str(info.value), str(info.value)


# --- errors at construction or at the Python boundary, the argument named --------------

def test_nan_or_inf_in_waypoints():
    raises(ValueError, "waypoints", js.spline_path, [[0.0, 0.0], [np.nan, 1.0]])
    raises(ValueError, "waypoints", js.spline_path, [[0.0, 0.0], [np.inf, 1.0]])


def test_wrong_waypoint_shape():
    raises(ValueError, "waypoints", js.spline_path, [0.0, 1.0, 2.0])


def test_nan_in_limits_and_lower_above_upper():
    raises(ValueError, "limit", js.limit, [np.nan, 0.0], [1.0, 1.0])
    raises(ValueError, "limit", js.limit, [2.0, 0.0], [1.0, 1.0])
    # a raw Limit bypassing js.limit is caught when the scaler is used
    bad = LIM._replace(qdd=js.Limit(jnp.asarray([-5.0, np.nan]), jnp.asarray([5.0, 5.0])))
    raises(ValueError, "limits.qdd", js.scale, js.Scaler(PATH, js.BoundsEstimator(bad)), LAW, 10)
    crossed = LIM._replace(qd=js.Limit(jnp.asarray([1.0, -1.0]), jnp.asarray([-1.0, 1.0])))
    raises(ValueError, "limits.qd", js.scale, js.Scaler(PATH, js.BoundsEstimator(crossed)), LAW, 10)


def test_limit_with_the_wrong_joint_count():
    bad = LIM._replace(qd=js.limit([-1, -1, -1], [1, 1, 1]))
    raises(ValueError, "limits.qd", js.scale, js.Scaler(PATH, js.BoundsEstimator(bad)), LAW, 10)


def test_robot_joint_count_does_not_match_the_path():
    panda = js.load_robot("panda7")
    raises(ValueError, "robot", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM, robot=panda)), LAW, 10)


def test_torque_limits_without_a_robot():
    lim = LIM._replace(tau=js.limit([-1, -1], [1, 1]))
    raises(ValueError, "robot", js.scale, js.Scaler(PATH, js.BoundsEstimator(lim)), LAW, 10)


@pytest.mark.parametrize("dt", [0.0, -1e-3, np.nan, np.inf])
def test_bad_control_period(dt):
    raises(ValueError, "dt", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM), dt=dt), LAW, 10)
    raises(ValueError, "dt", js.compile_step, js.Scaler(PATH, js.BoundsEstimator(LIM), dt=dt))


def test_bad_scaler_parameters():
    raises(ValueError, "psi", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM, psi=1.5)), LAW, 10)
    unsafe = js.BoundsEstimator(LIM, lookahead=js.Lookahead(safety=0.0))
    raises(ValueError, "estimator.lookahead.safety", js.scale, js.Scaler(PATH, unsafe), LAW, 10)
    raises(ValueError, "n_steps", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM)), LAW, 0)
    # the configuration's parts in the wrong places: a type error naming the part
    raises(TypeError, "estimator", js.scale, js.Scaler(PATH, LIM), LAW, 10)
    raises(TypeError, "estimator.lookahead", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM, lookahead=16)), LAW, 10)
    raises(TypeError, "scaler", js.scale, PATH, LAW, 10)


def _planned(points=4, curve_points=8, refine=2):
    return js.Scaler(PATH, js.BoundsEstimator(LIM, lookahead=js.Lookahead(points, curve_points=curve_points,
                                                                          refine=refine)))


def test_bad_lookahead_plan_settings():
    raises(ValueError, "curve_points", js.scale, _planned(curve_points=1), LAW, 10)
    raises(ValueError, "curve_points", js.scale, _planned(curve_points=-2), LAW, 10)
    raises(ValueError, "refine", js.scale, _planned(refine=0), LAW, 10)
    raises(ValueError, "lookahead.points", js.scale, _planned(points=-1), LAW, 10)
    raises(ValueError, "estimator.lookahead.points > 0", js.scale, _planned(points=0), LAW, 10)
    raises(ValueError, "curve_points", js.bounds.build_plan, _planned(curve_points=1))
    batch = js.Scaler(js.stack_paths([PATH, PATH]), _planned().estimator)
    raises(ValueError, "inside jax.vmap", js.scaler_init, batch)


def test_a_state_whose_plan_is_not_the_scalers():
    """The plan lives in the state: a state started for another scaler (another plan shape,
    no plan, a plan where none is read, damaged values) is a ValueError naming
    ``state.lookahead.plan``, from the step and from the compiled step."""
    sc, other = _planned(), _planned(curve_points=9)
    ref = js.reference_at(LAW, jnp.asarray(0.0), 1.0)
    state = js.scaler_init(sc)
    # its own state: fine, traced (an eager step dispatches its thousands of operations one by
    # one) and the step's check of the concrete plan
    jax.eval_shape(lambda s, r: js.scaler_step(sc, s, r), state, ref)
    js.bounds.check_plan(sc, state.lookahead.plan)
    plain = js.Scaler(PATH, js.BoundsEstimator(LIM, lookahead=js.Lookahead(4)))
    for scaler, st in ((other, state), (sc, js.scaler_init(plain)), (plain, state)):
        raises(ValueError, "state.lookahead.plan", js.scaler_step, scaler, st, ref)
        raises(ValueError, "state.lookahead.plan", js.compile_step, scaler, st)
    plan = state.lookahead.plan
    for bad in (plan._replace(curve=plan.curve.at[3].set(np.nan)), plan._replace(curve=-plan.curve)):
        raises(ValueError, "state.lookahead.plan", js.scaler_step, sc, js.scaler.with_plan(state, bad), ref)
    raises(ValueError, "state.lookahead.plan.psi", js.scaler_step, sc,
           js.scaler.with_plan(state, plan._replace(psi=jnp.asarray(0.0))), ref)
    step = js.compile_step(sc, state)
    nxt, _ = step(state, ref)
    assert nxt.lookahead.plan is plan  # the compiled step hands the plan it holds back
    step(js.scaler_init(sc), ref)  # a fresh state of the same scaler: an equal plan, accepted
    raises(ValueError, "state.lookahead.plan", step, js.scaler.with_plan(state, plan._replace(curve=plan.curve * 0.5)),
           ref)


def test_mjcf_that_does_not_parse_or_has_unsupported_joints(tmp_path):
    raises(ValueError, "robot", js.load_robot, "<mujoco><worldbody><body></mujoco>")
    raises(ValueError, "robot", js.load_robot, str(tmp_path / "missing.xml"))
    ball = """<mujoco><worldbody><body><joint type="ball"/><geom size="0.1" mass="1"/></body></worldbody></mujoco>"""
    raises(ValueError, "robot", js.load_robot, ball)
    free = """<mujoco><worldbody><body><freejoint/><geom size="0.1" mass="1"/></body></worldbody></mujoco>"""
    raises(ValueError, "robot", js.load_robot, free)


def test_path_with_a_stop_point():
    # f(u) = (u − 0.5)³ (1, 1): f'(0.5) = 0, where no bound on u̇ limits the joint motion
    stop = js.Path(lambda u, p: p * (u - 0.5) ** 3, jnp.ones(2), 1.0)
    raises(ValueError, "path", js.scale, js.Scaler(stop, js.BoundsEstimator(LIM)), LAW, 10)


def test_path_leaving_the_joint_range():
    home = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])
    wp = np.stack([home, home + 0.1, home + np.array([0, 0, 0, 2.0, 0, 0, 0])])  # joint 3 above −0.0698
    raises(ValueError, "joint range of joint 3", js.scale,
           js.Scaler(js.spline_path(wp),
                     js.BoundsEstimator(js.paper.panda_limits(), robot=js.load_robot("panda7"))), LAW, 10)


def test_nan_in_path_parameters():
    bad = js.Path(PATH.fn, jax.tree.map(lambda x: x.at[..., 0].set(np.nan) if x.ndim else x, PATH.params), 1.0)
    raises(ValueError, "path", js.scale, js.Scaler(bad, js.BoundsEstimator(LIM)), LAW, 10)


def test_time_law_going_backwards_or_not_finite():
    raises(ValueError, "speed", js.constant_speed, -1.0)
    raises(ValueError, "speed", js.constant_speed, np.nan)
    raises(ValueError, "distance", js.double_s, -1.0, 1.0, 1.0, 1.0)
    back = js.piecewise_polynomial([0.0, 1.0], [[0.0, 1.0], [1.0, -0.5]])
    raises(ValueError, "time_law", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM)), back, 10)
    raises(ValueError, "breaks", js.piecewise_polynomial, [1.0, 0.0], [[0.0, 1.0], [1.0, 1.0]])


def test_nan_initial_states():
    raises(ValueError, "u0", js.scale, js.Scaler(PATH, js.BoundsEstimator(LIM)), LAW, 10, np.nan)
    cl, law, _ = js.paper.paper_scenario("full")
    raises(ValueError, "q0", js.simulate, dataclasses.replace(cl, q0=jnp.asarray([np.nan, 0.0])), law, 10)


def test_unknown_scenario_and_model_names():
    raises(ValueError, "name", js.paper.paper_scenario, "nope")
    raises(ValueError, "robot", js.load_robot, "nope")


def _time_in(info) -> float:
    return float(re.search(r"at t = ([-+0-9.e]+) s", str(info.value))[1])


# --- value problems under jit: flags, safe behaviour, never NaN ------------------------

def test_nan_reference_under_jit_stops_safely_and_is_flagged():
    # the time law's second segment is NaN (a generator fault that only shows at run time)
    law = js.TimeLaw(jnp.asarray([0.0, 0.3]), jnp.asarray([[0.0, 1.0], [np.nan, np.nan]]))
    tr = SCALE(js.Scaler(PATH, js.BoundsEstimator(LIM, lookahead=js.Lookahead(8))), law, 1500)
    s = tr.samples
    assert bool(tr.any_bad)
    bad = np.asarray(s.bad[:, 0])
    assert not bad[:300].any() and bad[301:].all()
    for x in (s.u, s.du, s.ddu, s.dddu, s.q, s.dq, s.ddq, s.dddq):
        assert np.all(np.isfinite(np.asarray(x)))
    # it brakes to a stop inside the limits
    assert abs(float(s.du[-1])) < 1e-9 and float(s.u[-1]) < 1.0
    for x, lim in ((s.dq, LIM.qd), (s.ddq, LIM.qdd), (s.dddq, LIM.qddd)):
        assert np.all(np.asarray(x) <= np.asarray(lim.hi) * (1 + 1e-6))
        assert np.all(np.asarray(x) >= np.asarray(lim.lo) * (1 + 1e-6))
    # with checkify, the same flag is an error naming the run and the time
    with pytest.raises(checkify.JaxRuntimeError, match="non-finite reference u_d in run 0 at t = ") as info:
        checkify.checkify(js.check_trajectory)(tr)[0].throw()
    assert _time_in(info) == pytest.approx(float(s.t[np.argmax(bad)]))


def test_empty_acceleration_interval_is_diagnosed():
    # the user demands ü ≥ 3 while joint 1's acceleration limit allows about ü ≤ 2: S⁻ > S⁺
    lim = LIM._replace(qdd=js.limit([-5, -2], [5, 2]))
    pl = js.PathLimits(ddu=js.limit(3.0, 10.0))
    tr = SCALE(js.Scaler(PATH, js.BoundsEstimator(lim, path_limits=pl)), LAW, 400)
    assert bool(tr.any_empty) and not bool(tr.ok)
    events = js.diagnose(tr)
    assert events, "no event"
    ev = events[0]
    assert ev.level == "acceleration" and 0.0 <= ev.t_first < 0.4 and ev.n_samples >= 1
    assert ev.lower == ("path", 0) or ev.lower[0] == "path"
    # S⁺ from joint 1's acceleration limit, or from its jerk limit (directly or through the
    # jerk margin, which bounds ü so that the jerk rows keep authority of both signs), or
    # from the same rows anticipated where ü will have been ramped to 0 ("feasibility")
    assert ev.upper[0] in ("acceleration", "jerk", "jerk_margin", "feasibility") and ev.upper[1] in (0, 1)
    assert ev.gap > 0 and "brakes" in ev.action and "acceleration interval empty" in str(ev)
    assert np.all(np.isfinite(np.asarray(tr.samples.u)))
    # checkify: the first event as an error, the same kinds and joints as diagnose's
    with pytest.raises(checkify.JaxRuntimeError, match="acceleration interval empty in run 0") as info:
        checkify.checkify(js.check_trajectory)(tr)[0].throw()
    kinds = {int(k): k.name.lower() for k in js.Kind}
    msg = str(info.value)
    got = re.search(r"S⁻ from limit kind (-?\d+) joint (-?\d+), S⁺ from kind (-?\d+) joint (-?\d+)", msg)
    assert got, msg
    assert (kinds[int(got[1])], int(got[2])) == ev.lower and (kinds[int(got[3])], int(got[4])) == ev.upper
    assert checkify.checkify(lambda x: js.check_trajectory(x, allow_empty=True))(tr)[0].get() is None


@pytest.fixture(scope="module")
def consistent():
    return SCALE(js.Scaler(PATH, js.BoundsEstimator(LIM, lookahead=js.Lookahead(8))), LAW, 3000)


def test_consistent_bounds_give_no_event(consistent):
    tr = consistent
    assert not bool(tr.any_empty) and not bool(tr.any_bad) and bool(tr.ok)
    assert js.diagnose(tr) == []
    assert js.diagnose(tr, limits=LIM) == []  # every joint velocity within its limit
    assert js.diagnose(tr, limits=LIM, psi=0.5) != []  # the same run judged at half the speed limit
    assert checkify.checkify(lambda x: js.check_trajectory(x, require_finished=True))(tr)[0].get() is None


def test_check_trajectory_under_jit_and_vmap_names_the_run(consistent):
    tr = consistent
    assert np.isfinite(float(tr.traversal_time))
    # run 1 of a batch gets a NaN in q at sample 7 (what check_trajectory exists to catch)
    broken = tr._replace(samples=tr.samples._replace(q=tr.samples.q.at[7, 1].set(np.nan)))
    batch = jax.tree.map(lambda *x: jnp.stack(x), tr, broken)
    check = jax.jit(checkify.checkify(js.check_trajectory))
    with pytest.raises(checkify.JaxRuntimeError, match=r"non-finite u or q .* in run 1 at t = ") as info:
        check(batch)[0].throw()
    assert _time_in(info) == pytest.approx(float(tr.samples.t[7]))
    # vmapped: checkify reports the failing element too
    assert jax.jit(checkify.checkify(jax.vmap(js.check_trajectory)))(batch)[0].get() is not None
    assert check(jax.tree.map(lambda *x: jnp.stack(x), tr, tr))[0].get() is None
    # a run cut before the path end: an error only with require_finished
    cut = jax.tree.map(lambda x: x[:200], tr.samples)
    short = tr._replace(samples=cut, traversal_time=jnp.asarray(np.inf))
    assert check(short)[0].get() is None
    with pytest.raises(checkify.JaxRuntimeError, match="run 0 did not reach the path end"):
        checkify.checkify(lambda x: js.check_trajectory(x, require_finished=True))(short)[0].throw()


# --- precision -------------------------------------------------------------------------

@pytest.mark.slow  # ~400 s of compilation on 2 cores; CI keeps test_scaler's float32 run and float64 gradient
def test_float32_and_float64_bounds_and_gradients():
    def run(dtype, psi):
        c = lambda t: jax.tree.map(lambda x: jnp.asarray(x, dtype), t)  # noqa: E731
        sc = js.Scaler(c(PATH),
                       js.BoundsEstimator(c(LIM), psi=psi, lookahead=js.Lookahead(8)), dt=jnp.asarray(1e-3, dtype))
        return js.scale(sc, LAW, 1200, jnp.asarray(0.0, dtype))

    # one program per dtype: the trajectory comes out of the gradient's forward pass, in
    # forward mode (d/dψ of a scalar; it compiles in about half the time of reverse mode,
    # which test_scaler checks in float64)
    def mean_u(psi, dtype):
        tr = run(dtype, psi)
        return jnp.mean(tr.samples.u), tr

    g = jax.jit(lambda p, d: jax.jvp(lambda x: mean_u(x, d), (p,), (jnp.ones_like(p),), has_aux=True)[1:],
                static_argnums=1)
    g64, t64 = g(jnp.float64(0.9), jnp.float64)
    g32, t32 = g(jnp.float32(0.9), jnp.float32)
    assert t32.samples.u.dtype == jnp.float32
    # float32 costs about 1e-5 relative in u and in the bounds here (measured 2e-6 / 3e-5)
    np.testing.assert_allclose(np.asarray(t32.samples.u), np.asarray(t64.samples.u), atol=2e-4)
    # bound accuracy: the estimator in float32 and float64 at the same states (those of the
    # float64 run)
    def bounds(dtype):
        c = lambda t: jax.tree.map(lambda x: jnp.asarray(x, dtype), t)  # noqa: E731
        sc = js.Scaler(c(PATH),
                       js.BoundsEstimator(c(LIM), psi=jnp.asarray(0.9, dtype),
                                          lookahead=js.Lookahead(8)), dt=jnp.asarray(1e-3, dtype))
        s = t64.samples
        return jax.jit(jax.vmap(lambda u, du, ddu: js.estimate_bounds(sc, u, du, ddu)[0].bounds))(
            *(jnp.asarray(x, dtype) for x in (s.u, s.du, s.ddu)))

    b64, b32 = bounds(jnp.float64), bounds(jnp.float32)
    for name in ("du_max", "ddu_min", "ddu_max", "dddu_min", "dddu_max"):
        x64, x32 = np.asarray(getattr(b64, name)), np.asarray(getattr(b32, name), float)
        rel = np.max(np.abs(x32 - x64) / np.maximum(np.abs(x64), 1e-6))
        assert rel < 1e-3, (name, rel)
    g64, g32 = float(g64), float(g32)
    assert np.isfinite(g64) and np.isfinite(g32) and g64 > 0
    # measured 0.1726 (float32) against 0.1634 (float64): the run crosses filter switching points
    assert g32 == pytest.approx(g64, rel=0.1)
