"""The joint-power constraint source (bounds/_joint_power.py): its rows are τ·q̇ of the model,
and a scaled trajectory keeps it, re-checked with MuJoCo's C inverse dynamics."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxscale as js
from jaxscale.bounds._levels import At
from jaxscale.bounds._sources import model_terms, speed_terms_of

RP = js.load_robot("rp")
P_MAX = np.array([60.0, 20.0])  # W: binds on the ellipse at 1.5 rad/s (unlimited, |τ·q̇| peaks at 108 and 37)


def test_power_rows_are_the_model_torque_times_the_joint_velocity():
    """c·ü + d of each row equals τ_j·q̇_j, τ by the robot's inverse dynamics at
    (f, f'u̇, f''u̇² + f'ü), at random points, speeds and accelerations."""
    src = js.bounds.JointPowerSource(js.limit(-P_MAX, P_MAX))
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(js.JointLimits(), robot=RP, constraints=(src,)))
    rng = np.random.default_rng(2)
    for u, du, ddu in rng.uniform([0.0, 0.1, -3.0], [6.0, 1.5, 3.0], (8, 3)):
        u, du, ddu = jnp.asarray(u), jnp.asarray(du), jnp.asarray(ddu)
        d = js.path_derivatives(sc.path, u)
        st = speed_terms_of(sc, d)
        assert st is not None  # the power rows read torque terms: the speed terms are computed
        (row,) = src.rows(At(d, du, ddu, model_terms(sc, d, du, ddu, st))).acc
        assert row.kind == js.Kind.POWER
        qd, qdd = d.f1 * du, d.f2 * du**2 + d.f1 * ddu
        power = RP.inverse_dynamics(d.f, qd, qdd) * qd
        np.testing.assert_allclose(row.c * ddu + row.d, power, rtol=1e-10, atol=1e-10)


@pytest.mark.slow  # ~70 s; CI keeps the rows' check against the inverse dynamics
def test_a_scaled_trajectory_keeps_the_power_limit():
    src = js.bounds.JointPowerSource(js.limit(-P_MAX, P_MAX))
    lim = js.JointLimits(qd=js.limit([-2.5, -2.5], [2.5, 2.5]), qdd=js.limit([-30.0, -30.0], [30.0, 30.0]),
                         qddd=js.limit([-600.0, -600.0], [600.0, 600.0]))
    law = js.constant_speed(1.5)
    free = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(lim, robot=RP))
    limited = js.Scaler(js.paper.rp_ellipse(),
                        js.BoundsEstimator(lim, robot=RP, constraints=(src,), lookahead=js.Lookahead(8)))
    run = jax.jit(js.scale, static_argnums=2)
    n = 6000
    m = js.mj_model("rp")
    data = mujoco.MjData(m)

    def c_power(tr):
        s = tr.samples
        k = int(np.argmax(np.asarray(s.done))) if bool(np.any(s.done)) else n
        q, dq, ddq = (np.asarray(x)[:k] for x in (s.q, s.dq, s.ddq))
        tau = np.empty_like(q)
        for i in range(k):
            data.qpos[:], data.qvel[:], data.qacc[:] = q[i], dq[i], ddq[i]
            mujoco.mj_inverse(m, data)
            tau[i] = data.qfrc_inverse + np.asarray(RP.coulomb) * np.tanh(dq[i] / float(RP.eps))
        return tau * dq, tr

    p_free, _ = c_power(run(free, law, n))
    assert np.max(np.abs(p_free)) > 1.5 * P_MAX.max()  # unlimited, the motion goes well over: the limit binds
    p, tr = c_power(run(limited, law, n))
    assert bool(np.any(np.asarray(tr.samples.done)))  # the path end is reached
    assert not bool(tr.any_empty) and not bool(tr.any_bad)
    excess = np.max(np.maximum(np.abs(p) - P_MAX, 0.0) / (2 * P_MAX))
    print("power excess (of the range)", excess, "max |P|", np.max(np.abs(p), axis=0))
    assert excess <= 1e-3
    kinds = np.asarray(tr.samples.binding.kind)
    assert np.any(kinds == int(js.Kind.POWER))  # and it is reported as binding


def test_a_power_source_needs_a_robot():
    src = js.bounds.JointPowerSource(js.limit(-P_MAX, P_MAX))
    with pytest.raises(ValueError, match="constraints\\[0\\]: JointPowerSource reads torque terms"):
        js.scale(js.Scaler(js.paper.rp_ellipse(),
                           js.BoundsEstimator(js.JointLimits(), constraints=(src,))), js.constant_speed(1.0), 10)
    with pytest.raises(TypeError, match="constraints\\[0\\]: a str is no constraint source"):
        js.scale(js.Scaler(js.paper.rp_ellipse(),
                           js.BoundsEstimator(js.JointLimits(), constraints=("power",))), js.constant_speed(1.0), 10)
