"""The recursive Newton–Euler dynamics path (``dynamics="rnea"``) against MuJoCo's C API
on a model that uses what the pass must get right: a branching tree, two joints in one
body, hinge anchors off the body origin, joint reference positions (qpos0 ≠ 0), springs,
armature, rotated inertial frames, bodies without joints and an oblique gravity."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxscale as js

TREE = """
<mujoco>
  <compiler angle="radian"/>
  <option gravity="0.5 -1.2 -9.81"/>
  <worldbody>
    <body name="base" pos="0.1 0 0.2" quat="0.9 0.1 0.3 0.2">
      <joint name="j1" type="hinge" axis="0 0 1" pos="0.05 0 0" damping="0.3" armature="0.02"
             ref="0.4" stiffness="2" springref="0.1"/>
      <inertial pos="0.02 0.01 0.1" quat="0.8 0.2 0.1 0.4" mass="2" diaginertia="0.05 0.04 0.03"/>
      <body name="a" pos="0.3 0 0" quat="0.7 0.7 0 0">
        <joint name="j2" type="slide" axis="1 0.2 0" ref="0.05"/>
        <joint name="j3" type="hinge" axis="0 1 0" pos="0 0.02 0.01"/>
        <inertial pos="0.1 0 0" mass="1.2" diaginertia="0.01 0.02 0.02"/>
        <body name="fixed" pos="0.2 0.1 0">
          <inertial pos="0 0 0.05" mass="0.4" diaginertia="0.001 0.002 0.003"/>
          <body name="a2" pos="0.1 0 0">
            <joint name="j4" type="hinge" axis="1 1 1"/>
            <inertial pos="0.05 0.02 0" mass="0.5" fullinertia="0.01 0.02 0.015 0.001 0.002 0.0005"/>
          </body>
        </body>
      </body>
      <body name="b" pos="0 0.2 0">
        <joint name="j5" type="slide" axis="0 0 1" damping="1" armature="0.1"/>
        <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.01 0.01 0.01"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _c_inverse(m, q, dq, ddq):
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse.copy()


@pytest.mark.parametrize("form", ["rnea_unrolled", "rnea_compact"])
def test_tree_model_matches_c_api_in_every_dynamics_path(form):
    m = js.mj_model(TREE)
    assert m.nv == 5 and m.jnt_stiffness[0] == 2 and m.qpos0[0] == pytest.approx(0.4)
    rob = js.load_robot(TREE, dynamics=form)
    mjx_rob = js.load_robot(TREE, dynamics="mjx")
    assert rob.dynamics == form and mjx_rob.dynamics == "mjx"
    f = jax.jit(lambda r, q, dq, ddq: r.inverse_dynamics(q, dq, ddq) - r.coulomb * jnp.tanh(dq / r.eps))
    rng = np.random.default_rng(0)
    for _ in range(10):
        q, dq, ddq = rng.normal(size=(3, 5))
        want = _c_inverse(m, q, dq, ddq)
        np.testing.assert_allclose(np.asarray(f(rob, q, dq, ddq)), want, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(np.asarray(f(mjx_rob, q, dq, ddq)), want, rtol=1e-8, atol=1e-8)


@pytest.mark.parametrize("form", ["elementwise", "reduce", "by platform"])
def test_compact_products_in_each_form_match_c_api(form, monkeypatch):
    """``rnea_compact``'s products as sums of slices (the CPU's form), as size-3 reductions
    (other platforms'), and picked by ``lax.platform_dependent`` when lowered (traced here as
    off a CPU-only process: both branches, the CPU's lowered): τ against MuJoCo's C API,
    batched under vmap, with its derivative in q against central differences."""
    from jaxscale._util import loops
    from jaxscale.dynamics import _rnea

    m = js.mj_model(TREE)
    rob = js.load_robot(TREE, dynamics="rnea_compact")
    if form == "by platform":
        monkeypatch.setattr(loops, "_cpu_only", lambda: False)
    with _rnea.products(None if form == "by platform" else form):
        f = jax.jit(jax.vmap(lambda q, dq, ddq: rob.inverse_dynamics(q, dq, ddq)
                             - rob.coulomb * jnp.tanh(dq / rob.eps)))
        q, dq, ddq = np.random.default_rng(7).normal(size=(3, 6, 5))
        got = np.asarray(f(q, dq, ddq))
        e, h = np.eye(5)[2], 1e-6
        d_tau = jax.jit(lambda q: jax.jvp(lambda x: rob.inverse_dynamics(x, dq[0], ddq[0]), (q,), (e,))[1])(q[0])
    for i in range(6):
        np.testing.assert_allclose(got[i], _c_inverse(m, q[i], dq[i], ddq[i]), rtol=1e-10, atol=1e-10)
    fd = (_c_inverse(m, q[0] + h * e, dq[0], ddq[0]) - _c_inverse(m, q[0] - h * e, dq[0], ddq[0])) / (2 * h)
    np.testing.assert_allclose(np.asarray(d_tau), fd, rtol=1e-6, atol=1e-6)
    with pytest.raises(ValueError, match="form"):
        with _rnea.products("matmul"):
            pass


def test_leading_batch_axes_broadcast_like_vmap():
    rob = js.load_robot("panda7")
    rng = np.random.default_rng(1)
    q, dq, ddq = (jnp.asarray(rng.normal(size=(4, 3, 7))) for _ in range(3))
    batched = rob.inverse_dynamics(q, dq, ddq)
    mapped = jax.vmap(jax.vmap(rob.inverse_dynamics))(q, dq, ddq)
    assert batched.shape == (4, 3, 7)
    np.testing.assert_allclose(np.asarray(batched), np.asarray(mapped), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("form", ["rnea_unrolled", "rnea_compact"])
def test_forward_dynamics_of_the_tree_matches_c_api(form):
    m = js.mj_model(TREE)
    rob = js.load_robot(TREE, dynamics=form)
    rng = np.random.default_rng(2)
    q, dq, tau = rng.normal(size=(3, 5))
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, dq, tau
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(np.asarray(jax.jit(rob.forward_dynamics)(q, dq, tau)), d.qacc, rtol=1e-9, atol=1e-9)


def test_perturbed_tree_gradients_agree_between_paths():
    """d τ / d(mass scale) by both paths (the model's arrays are differentiable leaves)."""
    q, dq, ddq = jnp.asarray(np.random.default_rng(3).normal(size=(3, 5)))

    def tau_sum(k, rob):
        return jnp.sum(js.perturb_robot(rob, mass=k).inverse_dynamics(q, dq, ddq) ** 2)

    grad = jax.jit(jax.grad(tau_sum))  # one program per form (eagerly: ~700 small ones)
    g_rnea = grad(1.1, js.load_robot(TREE, dynamics="rnea_unrolled"))
    g_compact = grad(1.1, js.load_robot(TREE, dynamics="rnea_compact"))
    g_mjx = grad(1.1, js.load_robot(TREE, dynamics="mjx"))
    assert np.isfinite(g_rnea) and abs(g_rnea) > 1e-3
    np.testing.assert_allclose(float(g_rnea), float(g_mjx), rtol=1e-8)
    np.testing.assert_allclose(float(g_compact), float(g_mjx), rtol=1e-8)


def test_models_the_pass_does_not_cover_are_refused_with_a_pointer_to_mjx():
    grav = TREE.replace('<body name="b" pos="0 0.2 0">', '<body name="b" pos="0 0.2 0" gravcomp="1">')
    with pytest.raises(ValueError, match="gravcomp.*dynamics='mjx'"):
        js.load_robot(grav)
    assert js.load_robot(grav, dynamics="mjx").dynamics == "mjx"
    with pytest.raises(ValueError, match="dynamics"):
        js.load_robot("rp", dynamics="pinocchio")


def test_replace_keeps_the_dynamics_path():
    rob = js.load_robot("rp")
    assert dataclasses.replace(rob, coulomb=rob.coulomb * 0).dynamics == "rnea_unrolled"


def test_rnea_takes_the_unrolled_form_only_for_short_arms():
    """XLA:CPU's fusion emitters run the unrolled 7-dof pass ~100x slower than the compact one
    (benchmarks/dynamics.py); with them off it compiles several times slower."""
    n = js.dynamics.UNROLLED_MAX_DOF
    assert js.dynamics.rnea_form(n) == "rnea_unrolled" and js.dynamics.rnea_form(n + 1) == "rnea_compact"
    assert js.load_robot("rp").dynamics == "rnea_unrolled"
    assert js.load_robot("panda7").dynamics == "rnea_compact"
    assert js.load_robot("panda7", dynamics="rnea_unrolled").dynamics == "rnea_unrolled"
