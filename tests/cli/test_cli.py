"""The command line: ``jaxscale scale`` and ``jaxscale model``."""

import json
import pathlib
import shutil

import numpy as np
import pytest

import jaxscale as js
from jaxscale import cli
from jaxscale._util import memory
from jaxscale.cli import _problem

GOOD = {
    "path": {"kind": "spline", "waypoints": [[0.1, 0.2], [0.3, 0.1], [0.6, 0.4]]},
    "time_law": {"kind": "constant_speed", "speed": 0.5},
    "limits": {"qd": [[-1, -1], [1, 1]], "qdd": [[-4, -4], [4, 4]], "qddd": [[-40, -40], [40, 40]]},
    "dt": 0.001,
    "duration": 4.0,
}


def _write(tmp_path, problem):
    p = tmp_path / "problem.json"
    p.write_text(json.dumps(problem))
    return p


def test_scale_writes_npz_with_the_documented_arrays(tmp_path, capsys):
    out = tmp_path / "out.npz"
    assert cli.main(["scale", str(_write(tmp_path, GOOD)), "-o", str(out)]) == 0
    printed = capsys.readouterr()
    # the scan stopped after the chunk that reached the path end (u = 1 near t = 2.2 s of 4 s),
    # and said what it was doing on stderr
    summary = printed.out
    assert "'horizon': 4000" in summary and "'periods_run': 3000" in summary, summary
    assert "compiling the scaler step" in printed.err
    assert "scaling: [##########----------] 2000/4000 periods" in printed.err
    z = np.load(out)
    for k in ("t", "u", "du", "ddu", "dddu", "q", "dq", "ddq", "dddq",
              "du_min", "du_max", "ddu_min", "ddu_max", "dddu_min", "dddu_max"):
        assert k in z.files
    # stopped when u reached the end: the filter tracks the look-ahead's falling R⁺ with a
    # one-period lag, so u may pass u_end by a fraction of u̇·T (measured: 7e-8)
    assert z["u"][-1] == pytest.approx(1.0, abs=1e-6)
    assert np.max(np.abs(z["dq"])) <= 1.0 + 1e-9
    np.testing.assert_allclose(np.diff(z["t"]), 0.001)
    assert not np.any(z["empty"])


def test_strict_fails_an_unfinished_or_infeasible_run_and_still_writes(tmp_path, capsys):
    out = tmp_path / "out.npz"
    slow = {**GOOD, "time_law": {"kind": "constant_speed", "speed": 0.2}}  # u = 0.8 after 4 s
    assert cli.main(["scale", str(_write(tmp_path, slow)), "-o", str(out), "-q"]) == 0  # unfinished is no violation
    printed = capsys.readouterr()
    assert "'reached_end': False" in printed.out and printed.err == ""  # -q: nothing on stderr
    assert cli.main(["scale", str(_write(tmp_path, slow)), "-o", str(out), "--strict"]) == 1
    printed = capsys.readouterr()
    assert "'reached_end': False" in printed.out and "'periods_run': 4000" in printed.out
    assert "--strict: the path end was not reached" in printed.err and out.exists()
    # joint 1 must always move forward (q̇₁ ≥ 0.05) but the path turns it back: R⁻ > R⁺.
    # A run whose limits may not have held exits 1 by default, --allow-violations accepts it.
    forward = {**GOOD, "limits": {**GOOD["limits"], "qd": [[-1, 0.05], [1, 1]]}}
    out.unlink()
    assert cli.main(["scale", str(_write(tmp_path, forward)), "-o", str(out), "-q"]) == 1
    err = capsys.readouterr().err
    assert "velocity interval empty" in err and "the limits may not have held" in err, err
    assert "samples with an empty bound interval" in err and "--allow-violations" in err and out.exists()
    assert cli.main(["scale", str(_write(tmp_path, forward)), "-o", str(out), "-q", "--allow-violations"]) == 0
    assert "the limits may not have held" not in capsys.readouterr().err
    assert cli.main(["scale", str(_write(tmp_path, GOOD)), "-o", str(out), "--strict"]) == 0


def test_problem_builds_the_velocity_curve_with_the_lookahead():
    # default: the look-ahead (16 points) with the 512-point curve, 8 samples per cell
    la = _problem.build(GOOD)[0].estimator.lookahead
    assert (la.points, la.curve_points, la.refine) == (16, 512, 8)
    small = _problem.build({**GOOD, "velocity_curve": 33})[0]
    assert small.estimator.lookahead.curve_points == 33
    assert js.scaler_init(small).lookahead.plan.curve.shape == (32 * 8 + 1,)  # the plan the run reads
    assert _problem.build({**GOOD, "velocity_curve": 0})[0].estimator.lookahead.curve_points == 0
    assert _problem.build({**GOOD, "lookahead_points": 0})[0].estimator.lookahead.curve_points == 0


def test_problem_dynamics_key_picks_the_robot_dynamics():
    # the three implementations agree with each other and with MuJoCo (tests/test_rnea.py)
    assert _problem.build({**GOOD, "robot": "rp", "lookahead_points": 0})[0].estimator.robot.dynamics == "rnea_unrolled"
    for dyn in ("rnea_unrolled", "rnea_compact", "mjx"):
        robot = _problem.build({**GOOD, "robot": "rp", "dynamics": dyn, "lookahead_points": 0})[0].estimator.robot
        assert robot.dynamics == dyn


@pytest.mark.parametrize("change, key", [
    ({"robot": "no_such_robot"}, "robot"),
    ({"limits": {"qd": [[-1, -1, -1], [1, 1, 1]]}}, "limits.qd"),
    ({"limits": {"qdd": [[1, 1], [-1, -1]]}}, "limits.qdd"),
    ({"limits": {"qddd": [[float("nan"), -1], [1, 1]]}}, "limits.qddd"),
    ({"dt": -1.0}, "dt"),
    ({"colour": "red"}, "colour"),
    ({"time_law": {"kind": "constant_speed", "speed": -2}}, "speed"),
    ({"path": {"kind": "circle"}}, "path.kind"),
    ({"limits": {"tau": [[-1, -1], [1, 1]]}}, "need a robot"),
    ({"robot": "rp", "dynamics": "featherstone"}, "dynamics"),
    ({"dynamics": "mjx"}, "dynamics"),
    ({"velocity_curve": 1}, "velocity_curve"),
    ({"velocity_curve": -3}, "velocity_curve"),
    ({"velocity_curve": 2.5}, "velocity_curve"),
    ({"velocity_curve": True}, "velocity_curve"),
    ({"velocity_curve": 64, "lookahead_points": 0}, "velocity_curve"),
])
def test_bad_problem_names_the_key_and_writes_nothing(tmp_path, capsys, change, key):
    out = tmp_path / "out.npz"
    problem = {**GOOD, **change}
    assert cli.main(["scale", str(_write(tmp_path, problem)), "-o", str(out)]) == 2
    assert key in capsys.readouterr().err
    assert not out.exists()


def test_model_prints_the_builtin_path(capsys):
    assert cli.main(["model", "rp"]) == 0
    path = capsys.readouterr().out.strip()
    assert path.endswith("rp.xml")
    assert cli.main(["model", "nope"]) == 2


DATA = pathlib.Path(__file__).parents[1] / "data"


def test_a_urdf_robot_with_limits_from_the_model_and_a_plot(tmp_path, capsys):
    """A URDF found beside the problem file, its velocity and effort limits taken from the
    model; the .npz names its joints and carries the limits; ``--plot`` and ``jaxscale plot``
    draw it."""
    shutil.copy(DATA / "rp.urdf", tmp_path / "rp.urdf")
    problem = {"robot": "rp.urdf", "path": {"kind": "rp_ellipse"}, "time_law": {"kind": "constant_speed", "speed": 1.5},
               "limits": {"from_model": True, "qdd": [[-8, -8], [10, 10]], "qddd": [[-110, -110], [180, 180]]},
               "dt": 0.001, "duration": 8.0, "lookahead_points": 0}
    out, png = tmp_path / "out.npz", tmp_path / "out.png"
    assert cli.main(["scale", str(_write(tmp_path, problem)), "-o", str(out), "--plot", str(png)]) == 0
    err = capsys.readouterr().err
    assert "qd model: URDF <limit velocity>" in err and "tau model: actuatorfrcrange" in err, err
    assert "warning: lookahead_points is 0" in err  # a configuration without the guarantees
    assert "not in the model and not given: taud" in err
    z = np.load(out)
    assert list(z["joint_names"]) == ["theta1", "d2"]
    np.testing.assert_array_equal(z["limit_qd"], [[-2.5, -1.2], [2.5, 1.2]])
    np.testing.assert_array_equal(z["limit_tau"], [[-20, -20], [20, 20]])
    assert bool(np.all(np.abs(z["dq"]) <= z["limit_qd"][1] + 1e-9)) and np.max(np.abs(z["tau"])) <= 20 + 1e-6
    assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = tmp_path / "again.png"
    assert cli.main(["plot", str(out), "-o", str(again)]) == 0
    assert again.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cli.main(["plot", str(_write(tmp_path, GOOD))]) == 2
    assert "cannot read it" in capsys.readouterr().err


def test_robot_object_picks_and_holds_joints(tmp_path):
    arm = {**GOOD, "robot": {"model": str(DATA / "menagerie_panda" / "scene.xml"),
                             "joints": ["joint1", "joint2"], "hold": {"joint4": -1.5, "finger_joint1": 0.04}},
           "lookahead_points": 0}
    built = _problem.build(arm)
    assert built.joint_names == ("joint1", "joint2") and built.scaler.estimator.robot.n_dof == 2
    assert dict(built.scaler.estimator.robot.info.held)["joint4"] == -1.5


@pytest.mark.parametrize("robot, message", [
    ({"model": "rp", "joints": ["theta1", "nope"]}, "robot.joints: ['nope'] not in the model"),
    ({"model": "rp", "joints": "theta1"}, "robot.joints: expected a list"),
    ({"model": "rp", "hold": {"d2": 0.3}}, "robot.hold: only joints not on the path"),
    ({"joints": ["theta1"]}, "robot.model: required key is missing"),
    ({"model": "rp", "colour": 1}, "robot: unknown key(s) ['colour']"),
    (".", "robot: '.' is a folder"),
    ("no/such.urdf", "robot: no such MJCF/URDF file"),
])
def test_bad_robot_names_the_key_once(tmp_path, capsys, robot, message):
    out = tmp_path / "out.npz"
    path = _write(tmp_path, {**GOOD, "robot": robot})
    assert cli.main(["scale", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"jaxscale scale: error: {path}: {message}" in err, err
    assert "robot: robot" not in err and not out.exists()


def test_limits_from_the_model_need_a_robot():
    with pytest.raises(_problem.ProblemError, match="limits.from_model: needs a robot"):
        _problem.build({**GOOD, "limits": {"from_model": True}})
    with pytest.raises(_problem.ProblemError, match="limits.from_model: expected true or false"):
        _problem.build({**GOOD, "robot": "rp", "limits": {"from_model": "yes"}})


@pytest.mark.parametrize("text, key", [
    ("[" * 100000 + "]" * 100000, "nested too deeply"),
    ("[1, 2]", "problem: expected an object"),
    ('{"path": ', "cannot read it"),
    (json.dumps({**GOOD, "duration": 1e9, "dt": 1e-6}), "duration: 1e+09 s at dt 1e-06 s is 1e+15 periods"),
    (json.dumps({**GOOD, "duration": 1e308, "dt": 1e-3}), "duration: 1e+308 s at dt 0.001 s is inf periods"),
    (json.dumps({**GOOD, "duration": 1e6}), "duration: 1e+06 s at dt 0.001 s is 1e+09 periods, whose samples would"),
    (json.dumps({**GOOD, "time_law": {"kind": "double_s", "distance": 1e308, "v_max": 1, "a_max": 5, "j_max": 50}}),
     "time_law: its values overflow"),
    (json.dumps({**GOOD, "dt": "0.001"}), "dt: expected a number"),
    (json.dumps({**GOOD, "path": []}), "path: expected an object"),
    (json.dumps({**GOOD, "path": {"kind": "spline", "waypoints": "many"}}), "path.waypoints"),
    (json.dumps({**GOOD, "path": {"kind": "spline", "waypoints": [[0, 0], [1]]}}), "path.waypoints"),
    (json.dumps({**GOOD, "limits": {"qd": 5}}), "limits.qd"),
    (json.dumps({**GOOD, "limits": []}), "limits: expected an object"),
    (json.dumps({**GOOD, "time_law": {"kind": 3}}), "time_law.kind"),
    (json.dumps({**GOOD, "time_law": {"kind": "double_s", "distance": "far"}}), "time_law.distance"),
    (json.dumps({**GOOD, "lookahead_points": "16"}), "lookahead_points"),
    (json.dumps({**GOOD, "lookahead_points": 100000}), "lookahead_points: expected an integer in [0, 1024]"),
    (json.dumps({**GOOD, "velocity_curve": 10**9}), "velocity_curve: a velocity curve of 1000000000 points"),
    (json.dumps({**GOOD, "robot": 5}), "robot: expected a built-in name or a file"),
    (json.dumps({**GOOD, "robot": {"model": "rp", "hold": [1]}}), "robot.hold: expected an object"),
    (json.dumps({**GOOD, "robot": {"model": "rp", "joints": ["theta1"], "hold": {"d2": "x"}}}), "robot.hold.d2"),
    (json.dumps({**GOOD, "robot": {"model": "rp", "friction_band": -0.1}}), "robot.friction_band: expected a finite"),
    (json.dumps({**GOOD, "robot": {"model": "rp", "friction_band": "wide"}}), "robot.friction_band: expected a number"),
])
def test_hostile_problem_files_get_one_line_and_no_output(tmp_path, capsys, text, key):
    path = tmp_path / "problem.json"
    path.write_text(text)
    out = tmp_path / "out.npz"
    assert cli.main(["scale", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"jaxscale scale: error: {path}: "), err
    assert key in err and "Traceback" not in err, err
    assert not out.exists()


def test_friction_band_of_the_problem_file_reaches_the_robot():
    problem = _problem.build({**GOOD, "robot": {"model": "rp", "friction_band": 0.125}})
    assert problem.scaler.estimator.robot.friction_band == 0.125
    default = _problem.build({**GOOD, "robot": "rp"}).scaler.estimator.robot
    assert default.friction_band == js.load_robot("rp").friction_band


def test_memory_estimates_refuse_before_anything_is_allocated(tmp_path, capsys, monkeypatch):
    """The estimates against a machine of 1 MB (``physical_memory`` patched): a problem file
    too large to parse, a spline of too many waypoints; each a one-line error naming its key,
    exit status 2, no output. The same files pass on this machine."""
    waypoints = np.random.default_rng(0).uniform(0, 0.5, (3000, 2)).round(6).tolist()
    many = {**GOOD, "path": {"kind": "spline", "waypoints": waypoints}}
    text = json.dumps(many)
    out = tmp_path / "out.npz"
    path = tmp_path / "problem.json"
    path.write_text(text)
    monkeypatch.setattr(memory, "physical_memory", lambda: 2_000_000)
    assert cli.main(["scale", str(path), "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "problem: reading a JSON file of" in err, err
    assert "more than half of this machine's 0.002 GB" in err and not out.exists()
    # parsed, the 3000 waypoints' arrays (0.77 MB) do not fit half of 1 MB: refused before the
    # horizon's check (which would also refuse) and before the spline is built
    monkeypatch.setattr(memory, "physical_memory", lambda: 1_000_000)
    with pytest.raises(_problem.ProblemError, match=r"^path.waypoints: a spline of 3000 waypoints x 2 joints"):
        _problem.build(many)
    monkeypatch.undo()
    assert _problem.build(many).scaler.path.params["waypoints"].shape == (3000, 2)


@pytest.mark.parametrize("output, message", [
    ("no/such/folder/out.npz", "output: the folder no/such/folder does not exist"),
    ("taken", "output: taken.npz is a folder"),  # .npz appended, as np.savez does
])
def test_an_unwritable_output_is_refused_before_the_run(tmp_path, capsys, monkeypatch, output, message):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, GOOD)
    (tmp_path / "taken.npz").mkdir()
    assert cli.main(["scale", str(path), "-o", output, "-q"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    def broken(fh, **data):
        fh.write(b"PK\x03\x04 half a zip")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(np, "savez", broken)
    with pytest.raises(_problem.ProblemError, match="output: cannot write .*No space left on device"):
        _problem.save_npz(str(tmp_path / "out"), {"t": np.zeros(3)})
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    assert _problem.save_npz(str(tmp_path / "out"), {"t": np.zeros(3)}) == str(tmp_path / "out.npz")
    assert [p.name for p in tmp_path.iterdir()] == ["out.npz"]


FULL = {  # every key a problem file can have, valid, without the look-ahead (quick to build)
    "robot": {"model": "rp", "joints": ["theta1", "d2"], "hold": {}, "friction_band": 0.3},
    "dynamics": "rnea",
    "path": {"kind": "spline", "waypoints": [[0.1, 0.4], [0.3, 0.5], [0.6, 0.6]]},
    "time_law": {"kind": "double_s", "distance": 1, "v_max": 1, "a_max": 5, "j_max": 50},
    "limits": {"qd": [[-1, -1], [1, 1]], "qdd": [[-4, -4], [4, 4]], "qddd": [[-40, -40], [40, 40]],
               "tau": [[-20, -20], [20, 20]], "taud": [[-500, -500], [500, 500]], "from_model": False},
    "dt": 0.001, "duration": 4.0, "lookahead_points": 0, "velocity_curve": 0,
}
WRONG = [None, True, "x", [1], [[1]], {"a": 1}, float("nan"), -1, 0, 1e308]


def _key_paths(d, prefix=()):
    for k, v in d.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _key_paths(v, (*prefix, k))


@pytest.mark.parametrize("key", [".".join(k) for k in _key_paths(FULL)])
def test_a_wrong_value_in_any_field_is_a_problem_error_naming_it(key):
    """Each key of a full problem file given each of ten wrong values (types, NaN, signs, a
    float's largest): either still a valid problem, or a ProblemError whose message starts
    with the key or its parent object — never another exception."""
    _problem.build(FULL)  # the file itself is valid
    *parents, last = key.split(".")
    for bad in WRONG:
        problem = json.loads(json.dumps(FULL))
        d = problem
        for k in parents:
            d = d[k]
        d[last] = bad
        try:
            _problem.build(problem)
        except _problem.ProblemError as err:
            assert str(err).startswith((key, parents[0] if parents else key)), (key, bad, str(err))


@pytest.mark.slow  # compiling the plan's program alone: ~1 min on 2 cores
def test_the_plan_estimate_bounds_what_xla_allocates():
    """``plan_bytes`` against XLA's memory analysis of the plan's program (arguments,
    outputs and temporaries) for the RP arm with its torque and torque-rate rows."""
    from jaxscale.bounds import _curve

    built = _problem.build({**GOOD, "robot": "rp", "lookahead_points": 16, "velocity_curve": 0,
                            "limits": {**GOOD["limits"], "tau": [[-20, -20], [20, 20]],
                                       "taud": [[-500, -500], [500, 500]]}})
    n, refine = 16, _problem.CURVE_REFINE
    m = _curve._plan.lower(built.scaler, n, refine).compile().memory_analysis()
    used = m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes
    assert 0 < used <= _problem.plan_bytes(n, refine, 2), (used, _problem.plan_bytes(n, refine, 2))
