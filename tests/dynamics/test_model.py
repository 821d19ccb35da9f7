"""Robots as users bring them (``jaxscale/dynamics/_model.py``): URDF, scenes, missing meshes,
joints held off the path, limits read from the model.

The references are independent of the loader: MuJoCo's own compile of the complete model
(``mj_inverse`` at the held position), the built-in MJCF of the same robot, and the limits
read by hand from the files in ``tests/data``.
"""

import pathlib
import shutil
import struct
import zlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxscale as js

DATA = pathlib.Path(__file__).parents[1] / "data"
PANDA = DATA / "menagerie_panda"
ARM = [f"joint{i}" for i in range(1, 8)]


def _states(n_dof, n=4, seed=0):
    rng = np.random.default_rng(seed)
    return [tuple(rng.uniform(-1.0, 1.0, n_dof) for _ in range(4)) for _ in range(n)]


def _tau(robot, states):
    return np.array([np.concatenate([np.asarray(x) for x in robot.torque_rate(*(jnp.asarray(a) for a in s))])
                     for s in states])


def _write_assets(folder: pathlib.Path) -> None:
    """Valid stand-ins for the mesh and texture files the Menagerie-style panda names."""
    verts = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    stl = b"\0" * 80 + struct.pack("<I", 4) + b"".join(
        struct.pack("<12fH", 0, 0, 0, *verts[a], *verts[b], *verts[c], 0) for a, b, c in faces)
    obj = "".join(f"v {x} {y} {z}\n" for x, y, z in verts)
    obj += "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in faces)

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body) & 0xFFFFFFFF)

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 2, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(b"\0" + b"\xff\0\0" * 2 + b"\0" + b"\xff\0\0" * 2)) + chunk(b"IEND", b""))
    spec = mujoco.MjSpec.from_file(str(folder / "panda.xml"))
    (folder / "assets").mkdir()
    for mesh in spec.meshes:
        (folder / "assets" / mesh.file).write_bytes(stl if mesh.file.endswith(".stl") else obj.encode())
    for tex in spec.textures:
        (folder / tex.file).write_bytes(png)


def test_urdf_loads_as_the_same_robot_as_its_mjcf():
    jax.config.update("jax_enable_x64", True)
    urdf, mjcf = js.load_robot(DATA / "rp.urdf"), js.load_robot("rp")
    assert urdf.joint_names == ("theta1", "d2") and urdf.n_dof == 2
    # the ROS-style mesh names are missing; every link has an <inertial>, so they are left out
    assert len(urdf.info.dropped) == 2
    np.testing.assert_allclose(np.asarray(urdf.coulomb), [2.0, 2.0])
    states = _states(2)
    np.testing.assert_allclose(_tau(urdf, states), _tau(mjcf, states), rtol=1e-12, atol=1e-12)


def test_missing_meshes_give_the_same_dynamics_as_present_ones(tmp_path):
    jax.config.update("jax_enable_x64", True)
    missing = js.load_robot(PANDA / "panda.xml", joints=ARM)
    assert len(missing.info.dropped) == 20  # 19 meshes and the texture
    shutil.copytree(PANDA, tmp_path / "panda")
    _write_assets(tmp_path / "panda")
    present = js.load_robot(tmp_path / "panda" / "panda.xml", joints=ARM)
    assert present.info.dropped == ()
    assert mujoco.MjModel.from_xml_path(str(tmp_path / "panda" / "panda.xml")).nmesh == 19  # MuJoCo loads them
    states = _states(7)
    np.testing.assert_array_equal(_tau(missing, states), _tau(present, states))
    # a scene that includes the robot is the same robot
    scene = js.load_robot(PANDA / "scene.xml", joints=ARM)
    np.testing.assert_array_equal(_tau(scene, states), _tau(missing, states))


def test_held_joints_are_mujocos_complete_model_at_the_held_position():
    """The gripper's fingers off the path: τ of the 7 arm joints equals MuJoCo's mj_inverse of
    the complete 9-joint model with the fingers at the held position and at rest."""
    jax.config.update("jax_enable_x64", True)
    hold = {"finger_joint1": 0.03, "finger_joint2": 0.01}
    arm = js.load_robot(PANDA / "scene.xml", joints=ARM, hold=hold)
    assert arm.n_dof == 7 and arm.joint_names == tuple(ARM)
    assert dict(arm.info.held) == hold
    full = js.mj_model(PANDA / "panda.xml")
    assert full.nv == 9
    d = mujoco.MjData(full)
    inv = jax.jit(arm.inverse_dynamics)  # one program, not each operation dispatched eagerly
    for q, dq, ddq, _ in _states(7):
        d.qpos[:] = [*q, 0.03, 0.01]
        d.qvel[:] = [*dq, 0, 0]
        d.qacc[:] = [*ddq, 0, 0]
        mujoco.mj_inverse(full, d)
        tau = np.asarray(inv(jnp.asarray(q), jnp.asarray(dq), jnp.asarray(ddq)))
        np.testing.assert_allclose(tau, d.qfrc_inverse[:7], rtol=1e-10, atol=1e-10)
    # the check can fail: the fingers' position moves the arm's torques by more than the tolerance
    other = js.load_robot(PANDA / "scene.xml", joints=ARM)
    q = jnp.asarray(_states(7)[0][0])
    zero = jnp.zeros(7)
    moved = np.asarray(arm.inverse_dynamics(q, zero, zero) - other.inverse_dynamics(q, zero, zero))
    assert np.max(np.abs(moved)) > 1e-4


OFFSET_CHAIN = """
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="a" pos="0.1 0 0.2" euler="0.3 0 0">
      <inertial pos="0.1 0.02 0" mass="2" diaginertia="0.02 0.03 0.04"/>
      <joint name="j1" axis="0 0 1"/>
      <body name="b" pos="0.3 0 0" quat="0.9 0.1 0.3 0.2">
        <inertial pos="0.1 0 0.05" mass="1.5" diaginertia="0.01 0.02 0.015"/>
        <joint name="j2" axis="0.2 1 0.1" pos="0.05 0.02 -0.03" ref="0.2"/>
        <body name="c" pos="0.25 0.05 0">
          <inertial pos="0.05 0.01 0" mass="1" diaginertia="0.01 0.01 0.01"/>
          <joint name="j3" type="slide" axis="1 0.3 0" pos="0.01 0 0"/>
          <body name="d" pos="0.1 0 0">
            <inertial pos="0.02 0 0.01" mass="0.5" diaginertia="0.003 0.002 0.001"/>
            <joint name="j4" axis="1 0 0" pos="0 0.02 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.mark.parametrize("held", [{"j2": 0.7}, {"j3": 0.08}, {"j2": -0.4, "j3": 0.05}])
def test_holding_a_hinge_or_slide_anywhere_in_the_chain(held):
    """The weld of a held hinge (off-centre anchor, oblique axis, nonzero ref) or slide
    against MuJoCo's complete model at that position."""
    jax.config.update("jax_enable_x64", True)
    keep = [j for j in ("j1", "j2", "j3", "j4") if j not in held]
    robot = js.load_robot(OFFSET_CHAIN, joints=keep, hold=held, dynamics="mjx")
    full = js.mj_model(OFFSET_CHAIN)
    d = mujoco.MjData(full)
    idx = [full.joint(j).id for j in keep]
    inv = jax.jit(robot.inverse_dynamics)  # mjx.inverse eagerly: thousands of operations dispatched one by one
    for q, dq, ddq, _ in _states(len(keep), seed=3):
        d.qpos[:] = full.qpos0
        d.qvel[:], d.qacc[:] = 0, 0
        for name, v in held.items():
            d.qpos[full.joint(name).qposadr[0]] = v
        d.qpos[idx], d.qvel[idx], d.qacc[idx] = q, dq, ddq
        mujoco.mj_inverse(full, d)
        tau = np.asarray(inv(jnp.asarray(q), jnp.asarray(dq), jnp.asarray(ddq)))
        np.testing.assert_allclose(tau, d.qfrc_inverse[idx], rtol=1e-10, atol=1e-10)
    rnea = js.load_robot(OFFSET_CHAIN, joints=keep, hold=held)
    q, dq, ddq, _ = _states(len(keep), seed=4)[0]
    args = (jnp.asarray(q), jnp.asarray(dq), jnp.asarray(ddq))
    np.testing.assert_allclose(rnea.inverse_dynamics(*args), inv(*args), rtol=1e-10, atol=1e-10)


def test_a_missing_mesh_that_gives_a_body_its_inertia_is_named(tmp_path):
    (tmp_path / "arm.xml").write_text("""
<mujoco><compiler meshdir="assets"/><asset><mesh name="upper" file="upper.stl"/></asset>
<worldbody><body name="upper_arm"><joint axis="0 0 1"/><geom type="mesh" mesh="upper"/></body></worldbody></mujoco>""")
    with pytest.raises(ValueError, match=r"body 'upper_arm' takes its mass and inertia from mesh 'upper'.*<inertial>"):
        js.load_robot(tmp_path / "arm.xml")
    # a visual-only mesh (no mass) on the same body is not needed
    (tmp_path / "vis.xml").write_text("""
<mujoco><compiler meshdir="assets"/><asset><mesh name="upper" file="upper.stl"/></asset>
<worldbody><body name="upper_arm"><joint axis="0 0 1"/><geom type="mesh" mesh="upper" density="0"/>
<geom type="capsule" size="0.05" fromto="0 0 0 0.3 0 0"/></body></worldbody></mujoco>""")
    assert js.load_robot(tmp_path / "vis.xml").info.dropped == ("upper.stl",)


def test_bad_model_arguments_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"^robot: .* is a folder"):
        js.load_robot(tmp_path)
    with pytest.raises(ValueError, match=r"^robot: no such MJCF/URDF file"):
        js.load_robot(tmp_path / "nope.urdf")
    (tmp_path / "bad.xml").write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ValueError, match=r"^robot: .*bad.xml does not parse") as err:
        js.load_robot(tmp_path / "bad.xml")
    assert "robot: robot" not in str(err.value)
    with pytest.raises(ValueError, match=r"^joints: \['j9'\] not in the model"):
        js.load_robot(OFFSET_CHAIN, joints=["j1", "j9"])
    with pytest.raises(ValueError, match=r"^joints: give them in the model's order"):
        js.load_robot(OFFSET_CHAIN, joints=["j2", "j1"])
    with pytest.raises(ValueError, match=r"^hold: \['j1'\]"):
        js.load_robot(OFFSET_CHAIN, joints=["j1"], hold={"j1": 0.1})
    with pytest.raises(ValueError, match=r"^hold: only joints not on the path"):
        js.load_robot(OFFSET_CHAIN, hold={"j1": 0.1})
    two = ("<mujoco><worldbody><body><joint name='a'/><joint name='b' axis='1 0 0'/><geom size='.1'/></body>"
           "</worldbody></mujoco>")
    with pytest.raises(ValueError, match=r"^joints: joint 'b' shares body"):
        js.load_robot(two, joints=["a"])
    free = ("<mujoco><worldbody><body name='box'><freejoint name='f'/><geom size='0.1'/></body>"
            "<body name='arm'><joint name='j'/><geom size='0.1'/></body></worldbody></mujoco>")
    with pytest.raises(ValueError, match="free or ball"):
        js.load_robot(free)
    assert js.load_robot(free, joints=["j"]).n_dof == 1  # a free body beside the arm is held where it is


def test_model_limits_as_read_by_hand():
    urdf = js.model_limits(js.load_robot(DATA / "rp.urdf"), qdd=10.0, qddd=js.limit([-110, -110], [180, 180]))
    lim = urdf.limits
    np.testing.assert_array_equal(np.asarray(lim.qd.hi), [2.5, 1.2])
    np.testing.assert_array_equal(np.asarray(lim.qd.lo), [-2.5, -1.2])
    np.testing.assert_array_equal(np.asarray(lim.tau.hi), [20.0, 20.0])
    np.testing.assert_array_equal(np.asarray(lim.qdd.lo), [-10.0, -10.0])
    np.testing.assert_array_equal(np.asarray(lim.qddd.hi), [180.0, 180.0])
    np.testing.assert_array_equal(np.asarray(urdf.q_range.lo), [-np.inf, 0.1])  # theta1 is continuous
    np.testing.assert_array_equal(np.asarray(urdf.q_range.hi), [np.inf, 1.5])
    assert urdf.source == {"qd": "model: URDF <limit velocity>", "qdd": "given", "qddd": "given",
                           "tau": "model: actuatorfrcrange"}
    assert urdf.missing == ("taud",)

    panda = js.model_limits(js.load_robot(PANDA / "panda.xml", joints=ARM))
    np.testing.assert_array_equal(np.asarray(panda.limits.tau.hi), [87, 87, 87, 87, 12, 12, 12])
    assert panda.limits.qd is None and set(panda.missing) == {"qd", "qdd", "qddd", "taud"}
    np.testing.assert_array_equal(np.asarray(panda.q_range.lo)[[1, 3, 5]], [-1.7628, -3.0718, -0.0175])
    # the fingers, when on the path, have no actuator of their own (a tendon drives them)
    whole = js.model_limits(js.load_robot(PANDA / "panda.xml"))
    assert {"tau: joint 'finger_joint1'", "tau: joint 'finger_joint2'"} < set(whole.missing)
    assert np.isinf(np.asarray(whole.limits.tau.hi)[7:]).all()

    motors = """<mujoco><worldbody><body><joint name="a" actuatorfrcrange="-5 5"/><geom size=".1"/>
      <body pos="1 0 0"><joint name="b"/><geom size=".1"/></body></body></worldbody>
      <actuator><motor joint="a" gear="2" ctrlrange="-3 3"/>
      <motor joint="b" gear="-4" ctrlrange="-1 2"/></actuator></mujoco>"""
    ml = js.model_limits(js.load_robot(motors))
    np.testing.assert_array_equal(np.asarray(ml.limits.tau.lo), [-5.0, -8.0])  # a: ±6 ∩ ±5; b: −4·[−1, 2]
    np.testing.assert_array_equal(np.asarray(ml.limits.tau.hi), [5.0, 4.0])
    with pytest.raises(ValueError, match=r"^qdd: must be > 0"):
        js.model_limits(js.load_robot("rp"), qdd=[1.0, -1.0])
    with pytest.raises(ValueError, match=r"^qd: expected a positive number"):
        js.model_limits(js.load_robot("rp"), qd=[1.0, 2.0, 3.0])
