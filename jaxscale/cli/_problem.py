"""Scaling problems described in JSON (``jaxscale scale PROBLEM.json -o OUT.npz``).

Format (docs/guide/problem_format.md)::

    {"robot": "rp" | "panda7" | "path/to/model.xml" | "path/to/robot.urdf"
            | {"model": "...", "joints": ["j1", ...], "hold": {"finger": 0.04},
               "friction_band": 0.3}, (optional)
     "dynamics": "rnea" | "rnea_unrolled" | "rnea_compact" | "mjx", (optional, with a robot)
     "path": {"kind": "spline", "waypoints": [[...], ...]}
           | {"kind": "rp_ellipse", "a": 0.4, "b": 0.8} | {"kind": "thesis2"} | {"kind": "thesis3"},
     "time_law": {"kind": "constant_speed", "speed": 0.5} | {"kind": "paper"}
               | {"kind": "double_s", "distance": 1, "v_max": 1, "a_max": 5, "j_max": 50},
     "limits": {"qd": [[lo, ...], [hi, ...]], "qdd": ..., "qddd": ..., "tau": ..., "taud": ...,
                "from_model": false},
     "dt": 0.001, "duration": 8.0, "lookahead_points": 16, "velocity_curve": 512}
"""

from __future__ import annotations

import math
import os
import pathlib
import time
from typing import Any, NamedTuple

import numpy as np

from .._util import memory as _memory

TOP_KEYS = {"robot", "dynamics", "path", "time_law", "limits", "dt", "duration", "lookahead_points", "velocity_curve"}
# points of the look-ahead's velocity curve when the file does not say (as the property suite)
VELOCITY_CURVE = 512
CURVE_REFINE = 8  # samples per cell of the velocity curve (Lookahead.refine's default)
LIMIT_KEYS = ("qd", "qdd", "qddd", "tau", "taud")
ROBOT_KEYS = {"model", "joints", "hold", "friction_band"}


def bytes_per_period(n_joints: int) -> int:
    """An upper estimate of the bytes the command line keeps per control period: the samples of
    :func:`~jaxscale.scale_to_end` (u̇ … u⃛, q … q⃛, τ, τ̇, the bounds, their binding rows, the
    flags), their copy when the chunks are joined, and the .npz's arrays."""
    return 3 * 8 * (48 + 8 * n_joints)


def path_bytes(n_waypoints: int, n_joints: int) -> int:
    """An upper estimate of the bytes a spline path of ``n_waypoints`` keeps while it is built
    and scaled: its waypoints, second differences, solve bands and second derivatives, and
    their copies as arguments of the compiled scan (16 arrays of n_waypoints × n_joints)."""
    return 16 * 8 * n_waypoints * max(n_joints, 1)


def plan_bytes(n_curve: int, refine: int, n_joints: int) -> int:
    """An upper estimate of the bytes the path's plan takes while it is built
    (:func:`~jaxscale.bounds.build_plan`: one feasibility search for each of its
    (n − 1)·refine + 1 samples, in one program): 600·n² bytes per sample for n joints
    (XLA's memory analysis of the program, torque and torque-rate rows on: 1.24 kB per
    sample for the 2-joint RP arm, 22.5 kB for the 7-joint arm; tests/cli/test_cli.py
    checks the RP one)."""
    return ((n_curve - 1) * refine + 1) * 600 * max(n_joints, 2) ** 2


# preview points of the look-ahead a problem file may ask for: every point is evaluated in
# every period (the default is 16), so a count in the thousands is a typo, not a plan
MAX_LOOKAHEAD_POINTS = 1024


def check_memory(key: str, what: str, need: int, hint: str = "") -> None:
    """Raise :class:`ProblemError` naming ``key`` where ``need`` bytes exceed half of this
    machine's memory (:func:`jaxscale._util.memory.physical_memory`), with ``hint`` (what to
    change) appended; nothing is allocated."""
    have = _memory.physical_memory()
    if not _memory.fits(need, have):
        raise ProblemError(_memory.too_large(key, what, need, have) + (f"; {hint}" if hint else ""))


class ProblemError(ValueError):
    """An error in a problem file; the message names the offending key."""


def _num(key: str, value: Any, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ProblemError(f"{key}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ProblemError(f"{key}: must be finite, got {value!r}")
    if positive and v <= 0:
        raise ProblemError(f"{key}: must be > 0, got {value!r}")
    return v


def _keys(key: str, d: Any, allowed: set[str]) -> dict:
    if not isinstance(d, dict):
        raise ProblemError(f"{key}: expected an object, got {type(d).__name__}")
    unknown = set(d) - allowed
    if unknown:
        raise ProblemError(f"{key}: unknown key(s) {sorted(unknown)}; allowed: {sorted(allowed)}")
    return d


class Problem(NamedTuple):
    """A problem file, built: what :func:`run_file` runs and reports."""

    scaler: Any
    law: Any
    n_steps: int
    dt: float
    joint_names: tuple  # the robot's, or "joint k" without one
    notes: tuple = ()  # what the command line tells the user (the limits taken from the model)
    warnings: tuple = ()  # what it tells the user even with -q (a configuration without guarantees)


def _robot_source(value: Any, base: pathlib.Path | None) -> tuple[str, Any, Any, dict]:
    """(model, joints, hold, further load_robot options) of the "robot" key: a name or file,
    or an object."""
    options: dict = {}
    if isinstance(value, dict):
        d = _keys("robot", value, ROBOT_KEYS)
        if "model" not in d:
            raise ProblemError("robot.model: required key is missing (the MJCF/URDF file or built-in name)")
        model, joints, hold = d["model"], d.get("joints"), d.get("hold")
        if joints is not None and not (isinstance(joints, list) and all(isinstance(j, str) for j in joints)):
            raise ProblemError(f"robot.joints: expected a list of joint names, got {joints!r}")
        if hold is not None:
            if not isinstance(hold, dict):
                raise ProblemError(f"robot.hold: expected an object {{joint: position}}, got {hold!r}")
            for k, v in hold.items():
                _num(f"robot.hold.{k}", v)
        if "friction_band" in d:
            band = _num("robot.friction_band", d["friction_band"])
            if band < 0:
                raise ProblemError(f"robot.friction_band: expected a finite velocity >= 0, got {band!r}")
            options["friction_band"] = float(band)
    else:
        model, joints, hold = value, None, None
    if not isinstance(model, str) or not model:
        raise ProblemError(f"robot: expected a built-in name or a file, got {model!r}")
    # a relative file is looked for from the working folder, then from the problem file's
    if base is not None and not model.lstrip().startswith("<") and not pathlib.Path(model).exists():
        near = base / model
        if near.exists():
            model = str(near)
    return model, joints, hold, options


def build(problem: dict, base: pathlib.Path | None = None) -> Problem:
    """The :class:`Problem` of a parsed problem file; raises ProblemError naming the key.
    ``base``: the problem file's folder (relative robot files are also looked for there)."""
    import jax.numpy as jnp

    from .. import bounds as _bounds
    from .. import dynamics as _robot
    from .. import paper as _paper
    from .. import path as _path
    from .. import scaler as _scaler
    from .. import timelaw as _timelaw

    _keys("problem", problem, TOP_KEYS)
    for k in ("path", "time_law", "dt", "duration"):
        if k not in problem:
            raise ProblemError(f"{k}: required key is missing")
    dt = _num("dt", problem["dt"], positive=True)
    duration = _num("duration", problem["duration"], positive=True)

    p = problem["path"]
    kind = _keys("path", p, {"kind", "waypoints", "a", "b"}).get("kind")
    if kind == "spline":
        waypoints = p.get("waypoints")
        if isinstance(waypoints, list) and waypoints and isinstance(waypoints[0], list):
            check_memory("path.waypoints", f"a spline of {len(waypoints)} waypoints x {len(waypoints[0])} joints",
                         path_bytes(len(waypoints), len(waypoints[0])))
        try:
            path = _path.spline_path(jnp.asarray(np.asarray(waypoints, dtype=float)))
        except (TypeError, ValueError) as err:  # ragged lists, non-numbers, shape, NaN
            raise ProblemError(f"path.waypoints: {err}") from err
    elif kind == "rp_ellipse":
        path = _paper.rp_ellipse(_num("path.a", p.get("a", 0.4), True), _num("path.b", p.get("b", 0.8), True))
    elif kind in ("thesis2", "thesis3"):
        path = _paper.thesis_path2() if kind == "thesis2" else _paper.thesis_path3()
    else:
        raise ProblemError(f"path.kind: unknown kind {kind!r}; known: spline, rp_ellipse, thesis2, thesis3")
    n_joints = int(np.asarray(path(jnp.asarray(0.0))).shape[-1])
    # refuse a horizon whose samples cannot fit, before anything is compiled or allocated
    hint = "shorten duration or raise dt (the run stops at the path end anyway)"
    if not duration / dt < 1e15:  # also an overflow to inf
        raise ProblemError(f"duration: {duration:g} s at dt {dt:g} s is {duration / dt:.3g} periods; {hint}")
    n_steps = int(math.ceil(duration / dt))
    check_memory("duration", f"{duration:g} s at dt {dt:g} s is {n_steps:.3g} periods, whose samples",
                 n_steps * bytes_per_period(n_joints), hint)

    tl = problem["time_law"]
    kind = _keys("time_law", tl, {"kind", "speed", "distance", "v_max", "a_max", "j_max"}).get("kind")
    try:
        if kind == "constant_speed":
            law = _timelaw.constant_speed(_num("time_law.speed", tl.get("speed")))
        elif kind == "paper":
            law = _paper.paper_time_law()
        elif kind == "double_s":
            names = ("distance", "v_max", "a_max", "j_max")
            law = _timelaw.double_s(*(_num(f"time_law.{k}", tl.get(k)) for k in names))
        else:
            raise ProblemError(f"time_law.kind: unknown kind {kind!r}; known: constant_speed, paper, double_s")
    except ProblemError:
        raise
    except ValueError as err:
        raise ProblemError(f"time_law.{err}") from err
    except OverflowError as err:  # e.g. a distance of 1e308: its profile's times overflow
        raise ProblemError(f"time_law: its values overflow a float ({err}); give values of a physical size") from err

    lims = {}
    limits = dict(_keys("limits", problem.get("limits", {}), {*LIMIT_KEYS, "from_model"}))
    from_model = limits.pop("from_model", False)
    if not isinstance(from_model, bool):
        raise ProblemError(f"limits.from_model: expected true or false, got {from_model!r}")
    for k, v in limits.items():
        a = np.asarray(v, dtype=float) if isinstance(v, list) else None
        if a is None or a.shape != (2, n_joints):
            raise ProblemError(f"limits.{k}: expected [[lo x{n_joints}], [hi x{n_joints}]]")
        try:
            lims[k] = _bounds.limit(a[0], a[1])  # NaN, lo > hi
        except ValueError as err:
            raise ProblemError(f"limits.{k}: {err}") from err
    robot, notes = None, []
    dynamics = problem.get("dynamics", "rnea")
    if dynamics not in _robot.DYNAMICS:
        raise ProblemError(f"dynamics: expected one of {list(_robot.DYNAMICS)}, got {dynamics!r}")
    if "dynamics" in problem and "robot" not in problem:
        raise ProblemError("dynamics: needs a robot")
    if "robot" in problem:
        model, joints, hold, options = _robot_source(problem["robot"], base)
        try:
            robot = _robot.load_robot(model, joints=joints, hold=hold, dynamics=dynamics, **options)
        except ValueError as err:
            msg = str(err)
            for key in ("joints:", "hold:"):  # the loader's own keys live under "robot" here
                if msg.startswith(key):
                    msg = f"robot.{msg}"
            raise ProblemError(msg if msg.startswith("robot") else f"robot: {msg}") from err
        if robot.n_dof != n_joints:
            raise ProblemError(f"robot: has {robot.n_dof} joints on the path ({', '.join(robot.joint_names)}) but "
                               f"the path has {n_joints}; robot.joints picks the path's joints")
        if from_model:
            found = _bounds.model_limits(robot, **lims)
            lims = {k: v for k, v in found.limits._asdict().items() if v is not None}
            notes.append("limits: " + "; ".join(f"{k} {src}" for k, src in found.source.items()))
            if found.missing:
                notes.append(f"limits: not in the model and not given: {', '.join(found.missing)}")
    elif from_model:
        raise ProblemError("limits.from_model: needs a robot")
    elif "tau" in lims or "taud" in lims:
        raise ProblemError("limits.tau/taud: need a robot")
    la = problem.get("lookahead_points", 16)
    if isinstance(la, bool) or not isinstance(la, int) or not 0 <= la <= MAX_LOOKAHEAD_POINTS:
        raise ProblemError(f"lookahead_points: expected an integer in [0, {MAX_LOOKAHEAD_POINTS}] (every point is "
                           f"evaluated in every period; the default is 16), got {la!r}")
    vc = problem.get("velocity_curve", VELOCITY_CURVE if la > 0 else 0)
    if isinstance(vc, bool) or not isinstance(vc, int) or vc < 0 or vc == 1:
        raise ProblemError(f"velocity_curve: expected 0 (none) or an integer >= 2 (points), got {vc!r}")
    if vc and not la:
        raise ProblemError("velocity_curve: only the look-ahead uses it; set lookahead_points > 0 or velocity_curve 0")
    if vc:
        check_memory("velocity_curve", f"a velocity curve of {vc} points ({(vc - 1) * CURVE_REFINE + 1} samples)",
                     plan_bytes(vc, CURVE_REFINE, n_joints))
    lookahead = _bounds.Lookahead(la, curve_points=vc, refine=CURVE_REFINE)
    scaler = _scaler.Scaler(path, _bounds.BoundsEstimator(_bounds.JointLimits(**lims), robot=robot,
                                                          lookahead=lookahead), dt=dt)
    names = robot.joint_names if robot is not None else tuple(f"joint {k}" for k in range(n_joints))
    warnings = []
    if la == 0:
        warnings.append("lookahead_points is 0 (the paper's estimator alone): the filter brakes only for the bounds "
                        "at the current state, so where a bound falls faster than it can brake a limit can be "
                        "exceeded (the run then exits 1); the default, 16, brakes ahead of time")
    return Problem(scaler, law, n_steps, dt, names, tuple(notes), tuple(warnings))


def save_npz(out: str, data: dict) -> str:
    """Write ``data`` as ``out`` (``.npz`` appended where missing, as ``np.savez`` does) through
    a temporary file beside it, renamed into place once complete: an interrupted or failed
    write leaves no partial result. Returns the file written."""
    final = npz_name(out)
    tmp = f"{final}.partial"
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **data)
        os.replace(tmp, final)
    except OSError as err:
        raise ProblemError(f"output: cannot write {final}: {err.strerror or err}") from err
    finally:  # gone once renamed; else the partial write
        pathlib.Path(tmp).unlink(missing_ok=True)
    return final


def npz_name(out: str) -> str:
    """The file ``np.savez`` writes for ``out``: ``.npz`` appended where missing."""
    return str(out) if str(out).endswith(".npz") else f"{out}.npz"


def check_output(out: str) -> None:
    """Raise :class:`ProblemError` where ``out`` cannot be written (its folder missing, or a
    folder itself), before the run rather than after it."""
    final = pathlib.Path(npz_name(out))
    folder = final.parent
    if final.is_dir():
        raise ProblemError(f"output: {final} is a folder")
    if not folder.is_dir():
        raise ProblemError(f"output: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise ProblemError(f"output: the folder {folder} is not writable")


CHUNK = 1000  # periods per compiled call of the command line's scan (it stops at the path end)


def run_file(src: str, out: str, events: list | None = None, progress=None, plot: str | None = None,
             warn=None) -> dict:
    """Run a problem file and write the .npz; returns a short summary. ``events``, if given,
    receives :func:`~jaxscale.diagnose`'s events (empty bound intervals) of the run;
    ``progress(message)``, if given, is told what the run is doing; ``plot``, if given, is a
    PNG file to draw the result into (:func:`~jaxscale.cli._plot.plot_result`); ``warn(message)``,
    if given, is told of a configuration the docs give no guarantee for, before it runs. The scan runs in chunks
    of :data:`CHUNK` periods and stops after the chunk that reaches the path end
    (:func:`~jaxscale.scale_to_end`); the summary says how many periods of the horizon ran."""
    from .._util.progress import bar
    from ..checks import diagnose
    from ..scaler import scale_to_end

    say = progress or (lambda msg: None)
    try:
        problem = _memory.read_json(src, "problem")
    except ValueError as err:
        raise ProblemError(str(err)) from err
    say(f"loading {src}")
    built = build(problem, pathlib.Path(src).parent)
    check_output(out)
    scaler, law, n = built.scaler, built.law, built.n_steps
    for note in built.notes:
        say(note)
    for w in built.warnings:
        (warn or say)(w)
    say("compiling the scaler step (the first call only: about 1 minute for a 7-DOF arm with look-ahead "
        "on 2 cores; less when the compilation cache holds it)")
    chunk, t0 = min(CHUNK, n), time.perf_counter()

    def chunk_done(k, total, u):
        if k <= chunk:  # the first chunk: its time is mostly the compilation
            say(f"compiled and ran the first {k} periods in {time.perf_counter() - t0:.1f} s")
        elif u < float(scaler.path.u_end):
            say(f"scaling: {bar(k, total)} periods, u = {u:.4g} of {float(scaler.path.u_end):.4g}")
        else:
            say(f"scaling: {bar(k, total)} periods, the path end reached")

    tr = scale_to_end(scaler, law, n, chunk=chunk, progress=chunk_done)
    s = tr.samples
    ran = len(s.t)
    done = np.nonzero(s.done)[0]
    end = int(done[0]) + 1 if done.size else ran
    data = dict(t=s.t, u=s.u, du=s.du, ddu=s.ddu, dddu=s.dddu, q=s.q, dq=s.dq, ddq=s.ddq, dddq=s.dddq)
    data.update({name: getattr(s.bounds, name) for name in s.bounds._fields})
    data["binding_kind"], data["binding_joint"] = s.binding.kind, s.binding.joint
    data["empty"] = s.empty
    if s.extra is not None:
        data["tau"], data["dtau"] = s.extra.tau, s.extra.dtau
    data = {k: v[:end] for k, v in data.items()}
    if not all(np.all(np.isfinite(v)) for v in data.values() if v.dtype.kind == "f"):
        raise ProblemError("result: non-finite values in the scaled trajectory")
    # beside the samples: the joints' names and each limit's [lo, hi] per joint (±inf allowed)
    data["joint_names"] = np.array(built.joint_names)
    n_joints = len(built.joint_names)
    data.update({f"limit_{k}": np.broadcast_to(np.stack([np.asarray(v.lo, float), np.asarray(v.hi, float)]),
                                                (2, n_joints))
                 for k, v in scaler.estimator.limits._asdict().items() if v is not None})
    save_npz(out, data)
    if plot is not None:
        from ._plot import plot_result

        say(f"plotted {plot_result(data, plot, title=pathlib.Path(src).name)}")
    if events is not None:
        events.extend(diagnose(tr, joint_names=built.joint_names))
    # samples whose velocity / acceleration / jerk interval was empty (js.diagnose says when, which
    # joint and limit) and with a non-finite reference or bound: 0 unless the limits are infeasible
    return {"steps": end, "periods_run": ran, "horizon": n, "traversal_time": float(tr.traversal_time),
            "reached_end": bool(done.size),
            "empty_intervals": int(np.count_nonzero(np.any(data["empty"], axis=-1))),
            "bad_samples": int(np.count_nonzero(np.any(s.bad[:end], axis=-1)))}
