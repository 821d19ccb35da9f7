"""Dynamics: MJX inverse dynamics and torque rate against MuJoCo's C API and the closed form;
the paper's full RP problem with all five limits."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import LONG_RUN

import jaxscale as js

ROBOT = js.load_robot("rp")
ID = jax.jit(ROBOT.inverse_dynamics)
TAU_RATE = jax.jit(ROBOT.torque_rate)
EPS = 0.05


def _c_inverse(m, d, q, dq, ddq, coulomb):
    d.qpos[:], d.qvel[:], d.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse.copy() + coulomb * np.tanh(dq / EPS)


def _closed_form(q, dq, ddq):
    m2, i_v = 3.88, 1.671 + 0.336
    r = q[1] - 0.30
    return np.array([
        (i_v + m2 * r * r) * ddq[0] + 2 * m2 * r * dq[1] * dq[0] + 1.5e-3 * dq[0] + 2 * np.tanh(dq[0] / EPS),
        m2 * ddq[1] - m2 * r * dq[0] ** 2 + 2.8e-3 * dq[1] + 2 * np.tanh(dq[1] / EPS),
    ])


def _states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(0.3, 1.0)])
        yield q, rng.normal(size=2), rng.normal(size=2) * 3, rng.normal(size=2) * 30


def test_inverse_dynamics_matches_c_api_and_closed_form():
    m = js.mj_model("rp")
    d = mujoco.MjData(m)
    coulomb = np.asarray(ROBOT.coulomb)
    assert np.allclose(coulomb, [2.0, 2.0])
    for q, dq, ddq, _ in _states(25, 0):
        got = np.asarray(ID(q, dq, ddq))
        want = _c_inverse(m, d, q, dq, ddq, coulomb)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-9)
        np.testing.assert_allclose(got, _closed_form(q, dq, ddq), rtol=1e-5, atol=1e-9)


def test_torque_rate_matches_central_differences_of_c_api():
    m = js.mj_model("rp")
    d = mujoco.MjData(m)
    coulomb = np.asarray(ROBOT.coulomb)
    h = 1e-6
    for q, dq, ddq, dddq in _states(25, 1):
        _, dtau = TAU_RATE(q, dq, ddq, dddq)
        plus = _c_inverse(m, d, q + h * dq, dq + h * ddq, ddq + h * dddq, coulomb)
        minus = _c_inverse(m, d, q - h * dq, dq - h * ddq, ddq - h * dddq, coulomb)
        fd = (plus - minus) / (2 * h)
        np.testing.assert_allclose(np.asarray(dtau), fd, rtol=1e-5, atol=1e-6)


def test_model_parameters_batch_without_recompiling():
    scales = jnp.asarray([0.8, 1.0, 1.2])

    def perturbed(k):
        model = ROBOT.model.replace(body_mass=ROBOT.model.body_mass * k)
        return dataclasses.replace(ROBOT, model=model)

    robots = jax.vmap(perturbed)(scales)
    q, dq, ddq = jnp.asarray([0.3, 0.6]), jnp.asarray([0.2, -0.1]), jnp.asarray([1.0, 2.0])
    tau = jax.jit(jax.vmap(lambda r: r.inverse_dynamics(q, dq, ddq)))(robots)
    # the slide joint's force is m2·(d̈2 − r θ̇²) + friction: it scales with the mass
    fr = 2.8e-3 * dq[1] + 2 * np.tanh(dq[1] / EPS)
    np.testing.assert_allclose(np.asarray(tau[:, 1]) - fr, np.asarray(scales) * (float(tau[1, 1]) - fr), rtol=1e-9)


def test_bad_mjcf_is_reported():
    with pytest.raises(ValueError, match="robot"):
        js.load_robot("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ValueError, match="robot"):
        js.load_robot("/nonexistent/model.xml")
    free = "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    with pytest.raises(ValueError, match="hinge and slide"):
        js.load_robot(free)
    with pytest.raises(ValueError, match="model"):
        js.model_path("nope")


FULL_LIMITS = js.JointLimits(
    qd=js.limit([-0.8, -0.8], [2.5, 2.5]),
    qdd=js.limit([-8.0, -8.0], [10.0, 10.0]),
    qddd=js.limit([-110.0, -110.0], [180.0, 180.0]),
    tau=js.limit([-20.0, -20.0], [20.0, 20.0]),
    taud=js.limit([-300.0, -300.0], [300.0, 300.0]),
)


@pytest.mark.slow  # ~145 s; CI keeps the paper's scenario (c) in closed loop and the recorded property cases
def test_paper_full_problem_every_limit_met_rechecked_outside():
    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(FULL_LIMITS, robot=ROBOT, lookahead=js.Lookahead(16)), dt=1e-3)
    tr = jax.jit(js.scale, static_argnums=2, compiler_options=LONG_RUN)(sc, js.paper.paper_time_law(), 6000)
    s = tr.samples
    T = float(tr.traversal_time)
    assert np.isfinite(T) and T < 5.5
    n = int(np.argmax(np.asarray(s.done))) + 1
    q = np.asarray(s.q[:n])
    dt = 1e-3
    # kinematics from differences of the sampled q (centred, O(T) agreement)
    for order, lim in ((1, FULL_LIMITS.qd), (2, FULL_LIMITS.qdd), (3, FULL_LIMITS.qddd)):
        fd = np.diff(q, order, axis=0) / dt**order
        span = np.asarray(lim.hi - lim.lo)
        assert np.max(np.maximum(fd - np.asarray(lim.hi), np.asarray(lim.lo) - fd) / span) <= 3e-3
    # torque and torque rate: MuJoCo's C inverse dynamics on the sampled (q, q̇, q̈)
    m = js.mj_model("rp")
    d = mujoco.MjData(m)
    coulomb = np.asarray(ROBOT.coulomb)
    dq, ddq = np.asarray(s.dq[:n]), np.asarray(s.ddq[:n])
    tau = np.array([_c_inverse(m, d, q[k], dq[k], ddq[k], coulomb) for k in range(n)])
    assert np.max(np.abs(tau)) <= 20.0 * (1 + 1e-4)
    # τ̇ is enforced at the samples (exact jvp there); a one-step difference of the sampled τ
    # is τ̇'s mean over the step, off by up to T·max|τ̈|/2: the smooth Coulomb term makes τ̈
    # reach V₂/ε·q⃛ ≈ 40·180 N m/s² at the start, i.e. ~1 % of the limit.
    assert np.max(np.abs(np.asarray(s.extra.dtau[:n]))) <= 300.0 * (1 + 1e-6)
    dtau = np.diff(tau, axis=0) / dt
    assert np.max(np.abs(dtau)) <= 300.0 * (1 + 2e-2)
    # and the model's own τ, τ̇ at the samples agree with the C API
    np.testing.assert_allclose(np.asarray(s.extra.tau[:n]), tau, rtol=1e-6, atol=1e-6)
    print(f"traversal time {T:.3f} s, max |tau| {np.max(np.abs(tau)):.4f}, max |dtau| {np.max(np.abs(dtau)):.2f}")


def test_controller_mode_terms_reduce_to_model_based_on_the_path_and_add_feedback():
    path = js.paper.rp_ellipse()
    d = path.derivatives(jnp.asarray(1.1))
    du, ddu = jnp.asarray(1.3), jnp.asarray(0.4)
    terms = jax.jit(lambda *a: js.bounds.torque_terms(ROBOT, *a))  # unjitted MJX dispatches op by op (seconds)
    base = terms(d, du, ddu)
    qdd = d.f2 * du**2 + d.f1 * ddu
    kp, kv = jnp.asarray([800.0, 2500.0]), jnp.asarray([20.0, 30.0])
    on_path = js.Measurement(d.f, d.f1 * du, qdd, kp, kv)
    t = terms(d, du, ddu, on_path)
    for x, y in zip(t[:3], base[:3]):  # a1, a2, b2
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=1e-12, atol=1e-12)
    # the friction's range is the model-based terms' (the path's torque); a controller's
    # commanded torque is its own law
    assert base.band_lo is not None and t.band_lo is None and t.band_hi is None
    # off the path: a2 gains K_p e + K_v ė; a1 = Ĥ(q) f' is the mass matrix times f'
    dq_err = jnp.asarray([0.01, -0.02])
    meas = js.Measurement(d.f - 0.001, d.f1 * du - dq_err, qdd, kp, kv)
    t2 = terms(d, du, ddu, meas)
    m = js.mj_model("rp")
    dat = mujoco.MjData(m)
    q0 = np.asarray(meas.q)
    h_f1 = _c_inverse(m, dat, q0, np.zeros(2), np.asarray(d.f1), 0.0) - _c_inverse(m, dat, q0, np.zeros(2),
                                                                                   np.zeros(2), 0.0)
    np.testing.assert_allclose(np.asarray(t2.a1), h_f1, rtol=1e-9)  # Ĥ(q) f' from the C API
    qdd0 = d.f2 * du**2
    want_a2 = ID(meas.q, meas.dq, qdd0) + kp * 0.001 + kv * dq_err
    np.testing.assert_allclose(np.asarray(t2.a2), np.asarray(want_a2), rtol=1e-12)


def test_rate_at_speed_equals_the_jvp_torque_rate():
    """τ̇ in closed form from the speed terms' u-derivatives (Robot.rate_at_speed, used by the
    jerk margin and the look-ahead) against the jvp of (31) in js.bounds.torque_terms."""
    robot = js.load_robot("rp")
    d = js.path_derivatives(js.paper.rp_ellipse(), jnp.asarray(0.9))

    @jax.jit
    def both(v, a):
        t = js.bounds.torque_terms(robot, d, v, a)
        beta, gamma = js.bounds.rate_at_speed(robot, js.bounds.speed_terms(robot, d, rate=True), d, v)
        return t.b2, beta * a + gamma

    for v, a in [(0.0, 1.0), (0.7, -2.0), (1.9, 3.0)]:
        b2, closed = both(jnp.asarray(v), jnp.asarray(a))
        np.testing.assert_allclose(closed, b2, rtol=1e-10, atol=1e-10)
        assert float(jnp.max(jnp.abs(b2))) > 1.0  # a non-trivial rate


def test_mass_times_is_the_c_api_inertia_and_carries_the_f3_of_the_rate_terms():
    """Robot.mass_times against mj_fullM, the identity the crossed torque-rate rows use (f'''
    enters τ̇ only through M(q)·f'''·u̇³: speed terms' db and b2 of (31)), and the speed
    terms' τ at speed v against js.bounds.torque_terms (the predicted torque rows' closed form)."""
    robot = js.load_robot("rp")
    m = js.mj_model("rp")
    dat = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    path = js.spline_path(np.cumsum(rng.normal(scale=0.3, size=(6, 2)), axis=0))
    d = js.path_derivatives(path, jnp.asarray(0.37))
    f3_other = jnp.asarray(rng.normal(scale=30.0, size=2))
    d_other = d._replace(f3=f3_other)

    @jax.jit
    def parts(x, v, a):
        st, st_o = js.bounds.speed_terms(robot, d, rate=True), js.bounds.speed_terms(robot, d_other, rate=True)
        return (robot.mass_times(d.f, x), st.db, st_o.db, st.da1, st_o.da1, st.dg0, st_o.dg0,
                js.bounds.torque_terms(robot, d, v, a), js.bounds.torque_terms(robot, d_other, v, a).b2,
                js.bounds.torque_at_speed(robot, st, d, v), st.a1)

    x = jnp.asarray(rng.normal(size=2))
    mx, db, db_o, da1, da1_o, dg0, dg0_o, tt, b2_o, a2_closed, a1_st = parts(x, jnp.asarray(0.8), jnp.asarray(-1.5))
    b2 = tt.b2
    # the predicted torque rows' closed form: τ = a1·ü + a2(v) from the speed terms
    np.testing.assert_allclose(np.asarray(a2_closed), np.asarray(tt.a2), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(a1_st), np.asarray(tt.a1), rtol=1e-12, atol=1e-12)
    dat.qpos[:] = np.asarray(d.f)
    mujoco.mj_forward(m, dat)
    full = np.zeros((2, 2))
    mujoco.mj_fullM(m, dat, full)
    np.testing.assert_allclose(np.asarray(mx), full @ np.asarray(x), rtol=1e-10, atol=1e-12)
    delta = np.asarray(f3_other - d.f3)
    assert np.max(np.abs(full @ delta)) > 1.0  # a non-trivial change
    np.testing.assert_allclose(np.asarray(db_o), np.asarray(db) + full @ delta, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(np.asarray(da1_o), np.asarray(da1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(dg0_o), np.asarray(dg0), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.asarray(b2_o), np.asarray(b2) + full @ delta * 0.8**3, rtol=1e-10, atol=1e-10)
