"""Operational-space scaling (issue 7, item 3): forward kinematics, inverse-kinematics paths,
tool rows, and scaled runs re-checked by MuJoCo's C API and finite differences."""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import repo_script

import jaxscale as js

DT = 1e-3


def sym(x):
    x = np.asarray(x, float)
    return js.limit(-x, x)


@pytest.fixture(scope="module")
def rp():
    return js.load_robot("rp"), js.mj_model("rp")


@pytest.fixture(scope="module")
def rp_line(rp):
    """The RP tool on a line 0.1 m from joint 1's axis (θ' = 1/r peaks at 10 rad/m there)."""
    robot, _ = rp
    tp = js.tool_line([0.1, -0.6, 0.0], [0.1, 0.6, 0.0])
    return tp, js.ik_path(robot, tp, [-1.4, 0.6], components=("x", "y"))


@pytest.mark.parametrize("name", ["rp", "panda7"])
def test_forward_kinematics_equals_mujoco_c_api(name):
    robot, m = js.load_robot(name), js.mj_model(name)
    d = mujoco.MjData(m)
    chain = js.path.kinematic_chain(robot)
    fk = jax.jit(lambda q: js.path.forward_kinematics(chain, q))
    rng = np.random.default_rng(3)
    lo, hi = np.where(m.jnt_limited, m.jnt_range[:, 0], -2.0), np.where(m.jnt_limited, m.jnt_range[:, 1], 2.0)
    for _ in range(10):
        q = rng.uniform(lo, hi)
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        p, r = fk(jnp.asarray(q))
        np.testing.assert_allclose(p, d.site_xpos[0], atol=1e-12)
        np.testing.assert_allclose(np.asarray(r).ravel(), d.site_xmat[0], atol=1e-12)


def test_ik_path_puts_the_tool_on_the_path(rp, rp_line):
    _, m = rp
    tp, path = rp_line
    s = np.linspace(0.0, float(path.u_end), 101)
    q = np.asarray(jax.jit(jax.vmap(path))(jnp.asarray(s)))
    pos, *_ = js.path.sampled_tool_motion(m, q, DT)
    p_d = np.asarray(jax.vmap(lambda x: tp(x)[0])(jnp.asarray(s)))
    np.testing.assert_allclose(pos, p_d, atol=1e-12)
    # the branch is the one q_start picked: θ₁ goes from −1.4 to +1.4 monotonically
    assert q[0, 0] == pytest.approx(np.arctan2(-0.6, 0.1)) and np.all(np.diff(q[:, 0]) > 0)


def test_ik_path_derivatives_three_ways(rp, rp_line):
    """Taylor-mode implicit derivatives = nested autodiff through the solver's implicit jvp
    = central differences of f; the tool's g1 = J(q)·f' with MuJoCo's site Jacobian."""
    robot, m = rp
    _, path = rp_line
    nested = dataclasses.replace(path, taylor=None)
    pd = jax.jit(lambda p, s: js.path_derivatives(p, s))
    h = 1e-4
    d_ = mujoco.MjData(m)
    for s in (0.1, 0.55, 0.6, 1.05):
        d, dn = pd(path, s), pd(nested, s)
        for a, b in zip(d[:4], dn[:4], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)
        plus, minus = pd(path, s + h), pd(path, s - h)
        np.testing.assert_allclose(d.f1, (plus.f - minus.f) / (2 * h), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(d.f2, (plus.f1 - minus.f1) / (2 * h), rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(d.f3, (plus.f2 - minus.f2) / (2 * h), rtol=3e-5, atol=1e-4)  # O(h²) of FD: 6e-6
        np.testing.assert_allclose(d.tool.g2, (plus.tool.g1 - minus.tool.g1) / (2 * h), rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(d.tool.g3, (plus.tool.g2 - minus.tool.g2) / (2 * h), rtol=3e-5, atol=1e-4)
        d_.qpos[:] = np.asarray(d.f)
        mujoco.mj_kinematics(m, d_)
        mujoco.mj_comPos(m, d_)
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d_, jp, jr, 0)
        np.testing.assert_allclose(d.tool.g1, np.concatenate([jp, jr]) @ np.asarray(d.f1), atol=1e-12)
        np.testing.assert_allclose(d.tool.g1[:2], [0.0, 1.0], atol=1e-12)  # the line, by arc length


def test_ik_path_gradient_in_the_tool_path(rp):
    robot, _ = rp

    path = js.ik_path(robot, js.tool_line([0.1, -0.6, 0.0], [0.1, 0.6, 0.0]), [-1.4, 0.6], components=("x", "y"))

    def g(x0):  # moving the line: the joint path at s = 0.4, through the implicit jvp
        p = path.params
        solve = {**p["solve"], "tool": {**p["solve"]["tool"], "start": p["solve"]["tool"]["start"].at[0].set(x0)}}
        return jnp.sum(path.fn(jnp.asarray(0.4), {**p, "solve": solve}))

    grad = float(jax.grad(g)(0.1))
    fd = (float(g(0.1 + 1e-6)) - float(g(0.1 - 1e-6))) / 2e-6
    assert grad == pytest.approx(fd, rel=1e-6)


def test_ik_path_bad_input_is_named(rp):
    robot, _ = rp
    tp = js.tool_line([0.1, -0.6, 0.0], [0.1, 0.6, 0.0])
    with pytest.raises(ValueError, match="components"):
        js.ik_path(robot, tp, [-1.4, 0.6])  # six components for two joints
    with pytest.raises(ValueError, match="components"):
        js.ik_path(robot, tp, [-1.4, 0.6], components=("x", "q"))
    with pytest.raises(ValueError, match="q_start"):
        js.ik_path(robot, tp, [-1.4, 0.6, 0.0], components=("x", "y"))
    through = js.tool_line([0.0, -0.6, 0.0], [0.0, 0.6, 0.0])  # through joint 1's axis at s = 0.6
    with pytest.raises(ValueError, match="tool_path: the arm is singular at s = 0.6"):
        js.ik_path(robot, through, [-1.5, 0.6], components=("x", "y"), knots=129)  # a knot there
    with pytest.raises(ValueError, match="tool_path: the arm is singular near s = 0.6"):
        js.ik_path(robot, through, [-1.5, 0.6], components=("x", "y"), knots=128)  # between knots
    with pytest.raises(ValueError, match="tool_path: the arm is singular at s = 0"):  # it cannot move in z
        js.ik_path(robot, js.tool_line([0.1, -0.6, 0.3], [0.1, 0.6, 0.3]), [-1.4, 0.6], components=("x", "z"))
    with pytest.raises(ValueError, match="tool_path: inverse kinematics does not converge"):  # |x| ≤ d₂ = 0.3
        far = js.tool_line([0.5, -0.6, 0.0], [0.5, 0.6, 0.0])
        js.ik_path(robot, far, [-1.4, 0.3], components=("x",), fixed={1: 0.3})
    with pytest.raises(ValueError, match="fixed"):
        js.ik_path(robot, tp, [-1.4, 0.3], components=("x",), fixed={2: 0.3})
    with pytest.raises(ValueError, match="end"):
        js.tool_line([0.1, 0.0, 0.0], [0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="radius"):
        js.tool_circle([0.0, 0.0, 0.0], -1.0)
    with pytest.raises(ValueError, match="rotation"):
        js.tool_line([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], rotation=2 * np.eye(3))


def test_tool_limits_need_a_tool_pose(rp_line):
    _, path = rp_line
    plain = js.paper.thesis_path3()
    with pytest.raises(ValueError, match="tool_limits"):
        js.scale(js.Scaler(plain,
                           js.BoundsEstimator(tool_limits=js.ToolLimits(v=sym([1.0] * 6)))), js.constant_speed(1.0), 10)
    with pytest.raises(ValueError, match=r"tool_limits\.v\.lo"):
        js.scale(js.Scaler(path,
                           js.BoundsEstimator(tool_limits=js.ToolLimits(v=sym([1.0] * 3)))), js.constant_speed(1.0), 10)


RP_LIMITS = js.JointLimits(qd=js.limit([-3.0, -1.0], [3.0, 1.0]), qdd=sym([20.0, 5.0]), qddd=sym([400.0, 100.0]))
RP_TOOL = js.ToolLimits(v=sym([0.5] * 3 + [np.inf] * 3), a=sym([3.0] * 3 + [np.inf] * 3),
                        j=sym([40.0] * 3 + [np.inf] * 3))


def _excess(x, lim):
    lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
    span = np.where(np.isfinite(hi - lo), hi - lo, np.inf)
    return float(np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0) / span, initial=0.0))


@pytest.fixture(scope="module")
def rp_line_runs(rp_line):
    """The RP line scaled with a 0.8 m/s reference against a 0.5 m/s tool limit, without and
    with the velocity look-ahead."""
    _, path = rp_line
    scale = jax.jit(js.scale, static_argnums=2)
    out = {}
    for n_ahead in (0, 16):
        scaler = js.Scaler(path,
                           js.BoundsEstimator(RP_LIMITS, tool_limits=RP_TOOL, lookahead=js.Lookahead(n_ahead)), dt=DT)
        out[n_ahead] = scale(scaler, js.constant_speed(0.8), 3500)
    return out


def _recheck(m, tr):
    s = jax.tree.map(np.asarray, tr.samples)
    n = int(np.argmax(s.done)) if s.done.any() else len(s.done) - 1
    q = s.q[: n + 1]
    pos, v, a, j = js.path.sampled_tool_motion(m, q, DT)
    tool = [_excess(x, lim) for x, lim in ((v, RP_TOOL.v), (a, RP_TOOL.a), (j, RP_TOOL.j))]
    joint = [_excess(np.diff(q, n=k, axis=0) / DT**k, lim)
             for k, lim in enumerate((RP_LIMITS.qd, RP_LIMITS.qdd, RP_LIMITS.qddd), start=1)]
    return s, n, pos, v, tool, joint


@pytest.mark.slow  # ~170 s for the two runs of the fixture
def test_tool_line_without_lookahead_overshoots_the_falling_joint_velocity_bound(rp, rp_line_runs):
    """Approaching joint 1's axis, R⁺ = 3/|θ₁'| falls faster than the filter, braking within
    its acceleration and jerk bounds, can follow: θ̇₁ goes over its limit (the paper's scaler
    has no preview)."""
    _, m = rp
    _, _, _, _, tool, joint = _recheck(m, rp_line_runs[0])
    assert joint[0] > 0.01  # measured: q̇ 6.3 % of its range over
    assert max(tool) < 1e-4


@pytest.mark.slow  # ~90 s after the fixture's runs; CI keeps test_with_tool_limits_a_joint_space_path
def test_scaled_tool_line_meets_tool_and_joint_limits_near_the_singularity(rp, rp_line, rp_line_runs):
    """With the look-ahead: near joint 1's axis θ̇₁ = v/r would need 5 rad/s at the tool limit
    (3 allowed); the joint limit takes over and the tool slows down, on the path. Re-checked
    by MuJoCo's C API and finite differences of the samples."""
    _, m = rp
    tp, path = rp_line
    tr = rp_line_runs[16]
    assert np.isfinite(float(tr.traversal_time)) and not bool(tr.any_empty) and not bool(tr.any_bad)
    s, n, pos, v, tool, joint = _recheck(m, tr)
    assert max(tool) < 1e-4 and max(joint) < 1e-4  # measured ≤ 1.2e-5 (q̇ 3.00003 at most)
    p_d = np.asarray(jax.vmap(lambda x: tp(x)[0])(jnp.asarray(s.u[: n + 1])))
    assert np.max(np.linalg.norm(pos - p_d, axis=1)) < 1e-12  # on the path at every sample
    # at the tool limit away from the axis, slowed by joint 1's velocity limit near it
    speed = np.linalg.norm(v[:, :2], axis=1)
    near = np.abs(pos[:-1, 1]) < 0.02
    assert speed.max() == pytest.approx(0.5, rel=1e-3)
    assert speed[near].min() < 0.32  # θ̇₁ ≤ 3 at r = 0.1: 0.3 m/s
    kinds = s.binding.kind[:n, 1]
    assert np.any(kinds[near[:n]] == int(js.Kind.VELOCITY)) and np.any(kinds == int(js.Kind.TOOL))
    # without the scaler, the tool limit's speed would need θ̇₁ = 5 rad/s there
    f1 = np.asarray(jax.vmap(lambda x: js.path_derivatives(path, x).f1)(jnp.linspace(0.0, 1.2, 241)))
    assert np.max(np.abs(f1[:, 0])) * 0.5 > 1.6 * 3.0


def test_with_tool_limits_a_joint_space_path(rp):
    """A joint-space spline with the tool's forward kinematics attached: the tool speed limit
    binds, re-checked by MuJoCo's C API."""
    robot, m = rp
    path = js.with_tool(js.spline_path(np.array([[0.0, 0.3], [0.6, 0.8], [1.2, 0.4], [1.8, 0.7]])), robot)
    tool = js.ToolLimits(v=sym([0.6, 0.6, np.inf, np.inf, np.inf, 1.5]))
    scaler = js.Scaler(path, js.BoundsEstimator(RP_LIMITS, tool_limits=tool, lookahead=js.Lookahead(16)), dt=DT)
    tr = jax.jit(js.scale, static_argnums=2)(scaler, js.constant_speed(2.0), 3000)
    s = jax.tree.map(np.asarray, tr.samples)
    assert np.isfinite(float(tr.traversal_time)) and not bool(tr.any_empty)
    n = int(np.argmax(s.done))
    _, v, _, _ = js.path.sampled_tool_motion(m, s.q[: n + 1], DT)
    assert _excess(v, tool.v) < 1e-4
    assert np.max(np.abs(v[:, [0, 1, 5]]) / np.array([0.6, 0.6, 1.5])) > 0.99  # it binds
    assert np.any(s.binding.kind[:n, 1] == int(js.Kind.TOOL))


@pytest.mark.slow
def test_panda_line_near_the_shoulder_singularity_and_circle():
    """The example's two 7-DOF runs (examples/02_tool_space_scaling.py): limits met by the C API
    re-check, on the path, slower near the singularity where joint 1's velocity limit binds."""
    ex = repo_script("examples", "02_tool_space_scaling")
    for name, tp in ex.tool_paths().items():
        r = ex.run(name, tp, 0.3, 16, 8000)
        assert r["empty_samples"] == 0 and not r["any_bad"]
        assert max(r[k] for k in ("tool_v", "tool_a", "tool_j", "qd", "qdd", "qddd")) < 1e-4
        assert r["path_error_m"] < 1e-9
        if name == "line":
            assert r["unscaled_peak_qd_over_limit"] > 1.5  # measured 1.92
            assert r["slowest_speed_mps"] < 0.15 and r["du_max_binding"].get("velocity", 0) > 100


@pytest.mark.slow  # ~30 s; CI keeps the IK path's derivatives and gradient
def test_ik_paths_stack_and_vmap(rp, rp_line):
    """Two IK paths of the same kind batch like splines: vmapped derivatives equal single ones."""
    robot, _ = rp
    _, a = rp_line
    b = js.ik_path(robot, js.tool_line([0.2, -0.5, 0.0], [0.3, 0.5, 0.0]), [-1.2, 0.55], components=("x", "y"))
    batch = js.stack_paths([a, b])
    s = jnp.asarray([0.3, 0.7])
    d = jax.jit(jax.vmap(js.path_derivatives))(batch, s)
    for i, p in enumerate((a, b)):
        one = js.path_derivatives(p, s[i])
        for x, y in zip((d.f, d.f1, d.f2, d.f3, d.tool.g3), (one.f, one.f1, one.f2, one.f3, one.tool.g3), strict=True):
            np.testing.assert_allclose(x[i], y, rtol=1e-12, atol=1e-12)
