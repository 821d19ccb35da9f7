"""Violations are never silent, on a UR5e-like arm (tests/data/ur5e_like.xml, written from
Universal Robots' published DH parameters, masses and limits): with the look-ahead off the
bounds of a fast spline become inconsistent and ``jaxscale scale`` exits 1 saying where;
with the default look-ahead the same problem keeps every limit, re-checked outside jaxscale."""

import json
import pathlib

import mujoco
import numpy as np
import pytest

import jaxscale as js
from jaxscale import cli

MODEL = pathlib.Path(__file__).parent.parent / "data" / "ur5e_like.xml"
WAYPOINTS = [[0.0, -1.57, 1.57, -1.57, -1.57, 0.0], [1.2, -1.0, 1.0, -1.2, -1.2, 0.8],
             [2.0, -1.9, 2.1, -0.6, -1.9, 1.6], [0.4, -0.8, 0.6, -2.0, -0.9, 2.4]]
LIMITS = {"qd": [[-3.14] * 6, [3.14] * 6], "qdd": [[-8] * 3 + [-12] * 3, [8] * 3 + [12] * 3],
          "qddd": [[-80] * 3 + [-150] * 3, [80] * 3 + [150] * 3], "from_model": True}  # τ: the model's ±150, ±28


def _problem(tmp_path, **extra):
    p = {"robot": str(MODEL), "path": {"kind": "spline", "waypoints": WAYPOINTS},
         "time_law": {"kind": "constant_speed", "speed": 1.0}, "limits": LIMITS, "dt": 0.001, "duration": 6.0,
         **extra}
    path = tmp_path / "problem.json"
    path.write_text(json.dumps(p))
    return path


def test_the_model_is_what_the_datasheet_gives():
    robot = js.load_robot(MODEL)
    assert robot.joint_names == ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
    lim = js.model_limits(robot).limits.tau
    np.testing.assert_array_equal(np.asarray(lim.hi), [150, 150, 150, 28, 28, 28])
    m = mujoco.MjModel.from_xml_path(str(MODEL))
    d = mujoco.MjData(m)
    # the tool against the standard DH chain T = Π Rz(θ) Tz(d) Tx(a) Rx(α), computed here
    dh_d, dh_a = [0.1625, 0, 0, 0.1333, 0.0997, 0.0996], [0, -0.425, -0.3922, 0, 0, 0]
    dh_alpha = [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0]
    for q in np.random.default_rng(0).uniform(-np.pi, np.pi, (5, 6)):
        T = np.eye(4)
        for th, dd, aa, al in zip(q, dh_d, dh_a, dh_alpha, strict=True):
            ct, st, ca, sa = np.cos(th), np.sin(th), np.cos(al), np.sin(al)
            T = T @ np.array([[ct, -st * ca, st * sa, aa * ct], [st, ct * ca, -ct * sa, aa * st],
                              [0, sa, ca, dd], [0, 0, 0, 1]])
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(d.site("tool").xpos, T[:3, 3], atol=1e-9)
    assert m.body_subtreemass[1] == pytest.approx(3.761 + 8.058 + 2.846 + 1.37 + 1.3 + 0.365)


def test_look_ahead_off_exits_1_and_says_where(tmp_path, capsys):
    out = tmp_path / "out.npz"
    assert cli.main(["scale", str(_problem(tmp_path, lookahead_points=0)), "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err
    assert "warning: lookahead_points is 0" in err
    assert "acceleration interval empty" in err and "'elbow'" in err
    assert "the limits may not have held" in err and "--allow-violations" in err
    assert out.exists() and np.any(np.load(out)["empty"])  # the run is kept, flagged
    assert cli.main(["scale", str(_problem(tmp_path, lookahead_points=0)), "-o", str(out), "-q",
                     "--allow-violations"]) == 0


@pytest.mark.slow
def test_the_default_look_ahead_keeps_every_limit(tmp_path):
    out = tmp_path / "out.npz"
    assert cli.main(["scale", str(_problem(tmp_path)), "-o", str(out), "-q"]) == 0
    d = np.load(out)
    assert not np.any(d["empty"])
    q, dt = d["q"], 0.001
    m = js.mj_model(str(MODEL))
    data = mujoco.MjData(m)
    tau = []
    for k in range(q.shape[0]):
        data.qpos[:], data.qvel[:], data.qacc[:] = q[k], d["dq"][k], d["ddq"][k]
        mujoco.mj_inverse(m, data)
        tau.append(data.qfrc_inverse.copy())

    def excess(x, key):
        lo, hi = np.asarray(LIMITS[key][0], float), np.asarray(LIMITS[key][1], float)
        return np.max(np.maximum(np.maximum(x - hi, lo - x), 0) / (hi - lo))

    assert excess(np.diff(q, axis=0) / dt, "qd") <= 1e-3
    assert excess(np.diff(q, 2, axis=0) / dt**2, "qdd") <= 1e-3
    assert excess(np.diff(q, 3, axis=0) / dt**3, "qddd") <= 1e-3
    t_hi = np.array([150, 150, 150, 28, 28, 28.0])
    assert np.max(np.maximum(np.abs(np.array(tau)) - t_hi, 0) / (2 * t_hi)) <= 1e-3
