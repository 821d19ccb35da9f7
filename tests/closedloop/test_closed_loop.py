"""Closed loop: controller, plant, sensor, ``simulate`` and the paper's five scenarios (§V)."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import LONG_RUN

import jaxscale as js

RP = js.load_robot("rp")
SIM = jax.jit(js.simulate, static_argnums=(2, 4), compiler_options=LONG_RUN)  # 5000–6000 periods a run


def _c_forward(m, q, dq, tau, coulomb, eps=0.05):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = q, dq
    d.qfrc_applied[:] = tau - coulomb * np.tanh(dq / eps)
    mujoco.mj_forward(m, d)
    return d.qacc.copy()


@pytest.mark.parametrize("name", ["rp", "panda7"])
def test_forward_dynamics_inverts_inverse_dynamics_and_matches_c_api(name):
    robot = js.load_robot(name)
    m = js.mj_model(name)
    fd = jax.jit(robot.forward_dynamics)
    rng = np.random.default_rng(1)
    for _ in range(5):
        lo, hi = m.jnt_range[:, 0], m.jnt_range[:, 1]
        q = rng.uniform(np.where(lo < hi, lo, -1), np.where(lo < hi, hi, 1))
        dq, tau = rng.normal(size=m.nv), 5 * rng.normal(size=m.nv)
        a = np.asarray(fd(q, dq, tau))
        np.testing.assert_allclose(a, _c_forward(m, q, dq, tau, np.asarray(robot.coulomb)), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(np.asarray(robot.inverse_dynamics(q, dq, a)), tau, rtol=1e-7, atol=1e-8)


def test_perturbed_robot_matches_c_api_with_the_same_perturbation():
    rob = js.perturb_robot(RP, mass=1.2, inertia=jnp.asarray([1.0, 0.8, 1.3]), damping=0.0, coulomb=0.5)
    m = js.mj_model("rp")
    m.body_mass[:] *= 1.2
    m.body_inertia[:] *= np.array([1.0, 0.8, 1.3])[:, None]
    m.dof_damping[:] = 0.0
    d = mujoco.MjData(m)
    q, dq, ddq = np.array([0.3, 0.5]), np.array([1.0, -0.4]), np.array([2.0, 3.0])
    d.qpos[:], d.qvel[:], d.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(m, d)
    expected = d.qfrc_inverse + 1.0 * np.tanh(dq / 0.05)
    np.testing.assert_allclose(np.asarray(rob.inverse_dynamics(q, dq, ddq)), expected, rtol=1e-9)


def test_saturation_rate_limits_then_clips():
    plant = js.Plant(RP, js.limit([-20, -20], [20, 20]), js.limit([-300, -300], [300, 300]))
    prev = jnp.asarray([19.9, 0.0])
    out = js.closedloop.saturate(plant, prev, jnp.asarray([25.0, -5.0]), 1e-3)
    np.testing.assert_allclose(np.asarray(out), [20.0, -0.3])
    free = js.Plant(RP)
    out = js.closedloop.saturate(free, prev, jnp.asarray([25.0, -5.0]), 1e-3)
    np.testing.assert_allclose(np.asarray(out), [25.0, -5.0])


@pytest.mark.slow  # ~50 s of compilation
def test_rk4_substeps_converge():
    tau = jnp.asarray([3.0, -2.0])
    st = js.closedloop.plant_init(js.Plant(RP), jnp.asarray([0.1, 0.5]), jnp.asarray([1.0, 0.2]))
    out = {n: js.closedloop.plant_step(js.Plant(RP, substeps=n), st, tau, 1e-3)[0] for n in (1, 2, 16)}
    err2 = float(jnp.max(jnp.abs(out[2].dq - out[16].dq)))
    err1 = float(jnp.max(jnp.abs(out[1].dq - out[16].dq)))
    assert err2 < 1e-9 and err2 < err1  # 4th order: halving h divides the error by ~16


def test_sensor_noise_and_acceleration_estimate():
    sensor = js.Sensor(noise_std=0.01, cutoff_hz=jnp.inf)
    st = js.closedloop.sensor_init(jnp.zeros(2), jax.random.PRNGKey(3))
    dq = jnp.asarray([1.0, 2.0])
    st = st._replace(dq_filtered=jnp.asarray([0.9, 2.1]))
    _, (q, dq_m, ddq) = js.closedloop.measure(js.Sensor(0.0, jnp.inf), st, jnp.zeros(2), dq, 1e-3)
    np.testing.assert_allclose(np.asarray(ddq), [100.0, -100.0])  # backward difference
    samples = []
    for _ in range(2000):
        st, (_, dq_m, _) = js.closedloop.measure(sensor, st, jnp.zeros(2), dq, 1e-3)
        samples.append(np.asarray(dq_m) - np.asarray(dq))
    std = np.std(np.array(samples), axis=0)
    assert np.all(np.abs(std - 0.01) < 0.001)


@pytest.mark.parametrize("feedforward", [False, True])
def test_controller_torque_is_what_the_torque_rows_describe(feedforward):
    """τ_cmd = a1·ü + a2 in controller mode, for the IDC (20) and for FCPV."""
    model = js.perturb_robot(RP, mass=1.1)
    kp, kv = js.paper.rp_gains()
    ctrl = js.Controller(model, kp, kv, feedforward)
    path = js.paper.rp_ellipse()
    u, du, ddu = jnp.asarray(1.0), jnp.asarray(1.3), jnp.asarray(-2.0)
    d = path.derivatives(u)
    q_m, dq_m, ddq_m = d.f - 0.002, d.f1 * du + 0.01, jnp.asarray([0.5, -0.3])
    t = js.bounds.torque_terms(model, d, du, ddu, ctrl.measurement(q_m, dq_m, ddq_m))
    ddq_d = d.f2 * du**2 + d.f1 * ddu
    tau = ctrl.torque(d.f, d.f1 * du, ddq_d, q_m, dq_m)
    np.testing.assert_allclose(np.asarray(t.a1 * ddu + t.a2), np.asarray(tau), rtol=1e-12)


def test_distance_to_curve_of_the_ellipse():
    cl, _, _ = js.paper.paper_scenario("full")
    # a point at distance 0.01 outside the ellipse (0.4 cos u, 0.8 sin u) along the normal at u = 1
    u = 1.0
    p0 = np.array([0.4 * np.cos(u), 0.8 * np.sin(u)])
    n = np.array([0.8 * np.cos(u), 0.4 * np.sin(u)])
    p = np.r_[p0 + 0.01 * n / np.linalg.norm(n), 0.0]
    dist = js.closedloop.distance_to_curve(cl, jnp.asarray(p), jnp.asarray(u + 0.02))
    assert float(dist) == pytest.approx(0.01, rel=1e-6)


class _Runs(dict):
    """The paper's scenarios, each simulated when a test first asks for it."""

    def __missing__(self, name):
        cl, law, n = js.paper.paper_scenario(name)
        self[name] = jax.tree.map(np.asarray, SIM(cl, law, n, None, True))
        return self[name]


@pytest.fixture(scope="module")
def runs():
    return _Runs()


def test_scenario_c_full_scaler_meets_every_limit_in_closed_loop(runs):
    sig, m = runs["full"]
    assert int(m.clipped) == 0 and not bool(m.any_nan) and not bool(m.any_empty)
    assert float(m.viol_tau) < 1e-5 and float(m.viol_taud) < 1e-4  # measured 3.2e-7, 3.7e-5
    assert float(m.viol_qd) == 0.0 and float(m.viol_qdd) < 1e-7 and float(m.viol_qddd) < 1e-9
    # Measured 8.2e-5 m: seven times below the paper's 5.643e-4 m — with an exact model
    # and no violated limit the error is from sampling only (it grows with T, docs/demo).
    assert float(m.error_curve) < 2 * 5.643e-4
    # measured 4.880 s (5.27 s while the jerk-authority bound also took the discrete torque-rate row)
    assert 4.6 < float(m.traversal_time) < 5.2
    assert np.max(np.abs(np.diff(sig.tau_cmd, axis=0))) < 300 * 1e-3 * 1.001  # continuous torques


@pytest.mark.slow  # ~100 s of compilation per scenario; CI runs scenario (c)
def test_scenario_a_direct_time_law_saturates_with_a_large_error(runs):
    sig, m = runs["direct"]
    # measured 9.20e-3 m while u_d moves (the paper: 8.557e-3 m; 9.53e-3 before the clock was a
    # compensated sum: its t_k reached the breaks 1.5 s and 3 s from below, in the segment before)
    assert 8.557e-3 / 2 < float(m.error_curve) < 2 * 8.557e-3
    assert int(m.clipped) > 100
    assert np.max(np.abs(np.diff(sig.tau_cmd, axis=0))) > 10.0  # torque jumps at the time law's kinks


@pytest.mark.slow  # ~100 s of compilation per scenario; CI runs scenario (c)
def test_scenario_b_torque_only_scaler_gives_bang_bang_torques(runs):
    sig, m = runs["gf_only"]
    assert float(m.viol_tau) < 1e-4 and int(m.clipped) == 0  # measured 4.5e-5
    assert np.max(np.abs(sig.dtau_cmd[1:])) > 1e4  # jumps of tens of N·m within one period
    moving = sig.u_d < 2 * np.pi - 1e-9
    assert np.max(sig.error_curve[moving]) < 4.698e-4 * 2


@pytest.mark.slow  # ~100 s of compilation per scenario; CI runs scenario (c)
def test_scenarios_d_e_uncertain_model_and_noise(runs):
    _, md = runs["uncertain"]
    _, me = runs["noise"]
    _, mc = runs["full"]
    assert float(md.error_curve) > 5 * float(mc.error_curve)  # the wrong model tracks worse
    assert int(md.clipped) == 0 and float(md.viol_tau) < 1e-5 and float(md.viol_taud) < 1e-4
    # noise: brief, small violations (measured: τ̇ 0.165 of the range in 11 of 6000 periods)
    assert int(me.clipped) < 60 and float(me.viol_taud) < 0.3 and float(me.viol_tau) < 0.01
    assert float(me.error_curve) < 1.5 * float(md.error_curve)


@pytest.mark.slow  # ~200 s of compilation; CI keeps the Monte-Carlo study's batched runs (tests/studies)
def test_simulate_vmaps_over_gains_and_noise_keys_and_metrics_need_no_recording():
    """Sample 0 (gains 1.0, key 0, batched, ``record=False``: metrics accumulated in the
    scan's carry) equals the unbatched run that recorded every signal. The noise scenario
    without its look-ahead (which the scenario tests above run): it compiles several times
    faster, and what is checked here is batching and recording."""
    cl, law, n = js.paper.paper_scenario("noise", lookahead_points=0)
    keys = jnp.stack([jax.random.PRNGKey(0), jax.random.PRNGKey(1)])
    gains = jnp.asarray([1.0, 1.2])

    def run(g, key):
        c = dataclasses.replace(cl, controller=dataclasses.replace(cl.controller, kp=cl.controller.kp * g))
        return js.simulate(c, law, n, key, record=False)

    batched = jax.tree.map(np.asarray, jax.jit(jax.vmap(run), compiler_options=LONG_RUN)(gains, keys))
    ref = jax.tree.map(np.asarray, SIM(cl, law, n, None, True))[1]  # gains 1.0, key PRNGKey(0), recorded
    for k in ref._fields:
        np.testing.assert_allclose(getattr(batched, k)[0], getattr(ref, k), rtol=1e-8, atol=1e-12, err_msg=k)
    assert float(batched.error_curve[1]) != float(batched.error_curve[0])


def _mean_error(kp_scale):
    cl0, law, _ = js.paper.paper_scenario("full")
    c = dataclasses.replace(cl0, controller=dataclasses.replace(cl0.controller, kp=cl0.controller.kp * kp_scale))
    return jnp.mean(js.simulate(c, law, 400)[0].error_curve)


def _central(h=1e-4):
    f = jax.jit(_mean_error)
    return float((f(1.0 + h) - f(1.0 - h)) / (2 * h))




@pytest.mark.slow
def test_simulate_reverse_mode_gradient_matches_central_differences():
    g = jax.jit(jax.grad(_mean_error))(1.0)  # 3-4 min of compilation on 2 CPU cores
    assert float(g) == pytest.approx(_central(), rel=1e-4)


@pytest.mark.slow
def test_compile_step_with_a_measurement_matches_scaler_step():
    """Controller mode online: the compiled step takes the measurement as its third argument
    and gives scaler_step's sample (two programs, 33 s in all: slow)."""
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(js.paper.rp_limits(), robot=RP), dt=1e-3)
    ctrl = js.Controller(RP, *js.paper.rp_gains())
    st = js.scaler_init(sc, 0.3, 0.5, 0.1)
    d = sc.path.derivatives(jnp.asarray(0.3))
    meas = ctrl.measurement(d.f + 1e-3, d.f1 * 0.5 + 0.01, d.f2 * 0.25 + d.f1 * 0.1)
    step = js.compile_step(sc, st, measurement=meas)
    ref = js.Reference(0.31, 0.6, 0.0)
    other = ctrl.measurement(d.f - 5e-3, d.f1 * 0.5 - 0.05, d.f2 * 0.25)
    ref_step = jax.jit(js.scaler_step)
    for m in (meas, other):
        (_, a), (_, b) = step(st, ref, m), ref_step(sc, st, ref, m)
        for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
            np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-12, atol=1e-12)
    # the measurement reaches the torque rows: another measurement, other bounds
    assert float(step(st, ref, meas)[1].bounds.ddu_max) != float(step(st, ref, other)[1].bounds.ddu_max)
