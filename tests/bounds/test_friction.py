"""Friction-robust torque rows (``js.load_robot(..., friction_band=δ)``): the range the rows
take for the Coulomb friction, the rows built from it, and the limits they keep under
MuJoCo's own friction loss, which the model's V₂·tanh(q̇/ε) does not."""

import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale.testing import friction


def test_friction_band_is_the_range_between_the_shifted_terms():
    robot = js.load_robot("rp", friction_band=0.3)
    assert js.bounds.friction_band(js.load_robot("rp", friction_band=0.0), jnp.zeros(2)) is None
    v2, eps = np.asarray(robot.coulomb), float(robot.eps)
    dq = np.array([[0.0, 0.0], [0.1, -0.2], [-0.5, 0.31], [2.0, -3.0]])
    lo, hi = (np.asarray(x) for x in js.bounds.friction_band(robot, jnp.asarray(dq)))
    t = v2 * np.tanh(dq / eps)
    np.testing.assert_allclose(lo, v2 * np.tanh((dq - 0.3) / eps) - t, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(hi, v2 * np.tanh((dq + 0.3) / eps) - t, rtol=1e-12, atol=1e-15)
    assert np.all(lo <= 0) and np.all(hi >= 0)  # the model's own term is in the range
    # at rest the whole of [−V₂, V₂] (up to 1 − tanh(δ/ε) = 1 − tanh(6)); far from it none
    np.testing.assert_allclose(np.stack([lo[0], hi[0]]), np.stack([-v2, v2]), rtol=2e-5)
    assert np.max(np.abs(np.stack([lo[3], hi[3]]))) < 1e-9 * np.max(v2)


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan"), "0.3"])
def test_friction_band_is_checked(bad):
    with pytest.raises(ValueError, match="friction_band"):
        js.load_robot("rp", friction_band=bad)


def test_torque_rows_hold_for_every_friction_in_the_band():
    """The acceleration bounds of torque rows alone are the ü where a1·ü + a2 + band_hi ≤ τ⁺
    and a1·ü + a2 + band_lo ≥ τ⁻ for every joint, with a1, a2 from MuJoCo's C mj_inverse."""
    import mujoco

    robot = js.load_robot("rp", friction_band=0.3)
    lim = js.JointLimits(tau=js.limit([-20.0, -15.0], [18.0, 20.0]))
    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(lim, robot=robot, predictive=False, feasibility_margin=-1.0, jerk_margin=-1.0))
    m = js.mj_model("rp")
    d = mujoco.MjData(m)
    v2, eps = np.asarray(robot.coulomb), float(robot.eps)
    for u, du in ((0.4, 0.0), (1.3, 0.05), (2.0, 0.4), (4.0, 1.5)):
        est = js.bounds.estimate_bounds(sc, jnp.asarray(u), jnp.asarray(du), jnp.asarray(0.0))
        pd = js.path_derivatives(sc.path, jnp.asarray(u))
        f, f1, f2 = (np.asarray(x) for x in (pd.f, pd.f1, pd.f2))

        def tau(ddu):
            d.qpos[:], d.qvel[:], d.qacc[:] = f, f1 * du, f2 * du**2 + f1 * ddu
            mujoco.mj_inverse(m, d)
            return d.qfrc_inverse + v2 * np.tanh(f1 * du / eps)

        a2 = tau(0.0)
        a1 = tau(1.0) - a2
        qd = f1 * du
        up = v2 * (np.tanh((qd + 0.3) / eps) - np.tanh(qd / eps))
        down = v2 * (np.tanh((qd - 0.3) / eps) - np.tanh(qd / eps))
        hi_side = (np.asarray(lim.tau.hi) - a2 - up) / a1  # a1·ü ≤ τ⁺ − a2 − band_hi
        lo_side = (np.asarray(lim.tau.lo) - a2 - down) / a1
        s_lo = np.max(np.where(a1 > 0, lo_side, hi_side))
        s_hi = np.min(np.where(a1 > 0, hi_side, lo_side))
        b = est.report.bounds
        np.testing.assert_allclose([float(b.ddu_min), float(b.ddu_max)], [s_lo, s_hi], rtol=1e-9)
        assert est.torques.band_lo is not None  # the estimate reports the range it used


@pytest.mark.slow  # ~115 s: two 4000-period batches compiled; CI keeps the band's bounds against their
# closed form (above); benchmarks/results/friction_rp_cpu.json runs this on 64 cases and four bands
def test_robust_rows_keep_the_torque_limits_under_mujoco_friction_loss():
    """Random RP splines, limits and speeds (the property suite's cases; V₂ = 2 against torque
    limits of 10–30): the model's tanh term keeps the limits for the model but MuJoCo's friction loss,
    whose sign follows q̈ + b·q̇ near a reversal, goes over by more than 1 % of the range;
    with δ = 0.3 every sample of every case is within 1e-6 of the range for both."""
    zero, robust = friction.run("rp", 4, seed=5, bands=(0.0, 0.3), log=lambda *a: None)
    assert max(zero["tanh"]) <= 1e-6
    assert max(zero["mujoco"]) > 0.01
    assert max(robust["mujoco"]) <= 1e-6 and max(robust["tanh"]) <= 1e-6
    assert np.all(np.isfinite(robust["T"])) and not any(robust["empty"])
