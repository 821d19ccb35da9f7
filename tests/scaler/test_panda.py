"""The 7-DOF Panda-like arm: dynamics against the C API, random spline paths with all five limits."""

import pathlib

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import LONG_RUN

import jaxscale as js

ROBOT = js.load_robot("panda7")
# The same dynamics as array operations over the bodies (equal to ROBOT's to rounding, checked
# below): the scaler test's step compiles ~4.5x faster with it.
COMPACT = js.load_robot("panda7", dynamics="rnea_compact")
LIMITS = js.paper.panda_limits()
HOME = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])
EPS = 0.05


def _c_inverse(m, d, q, dq, ddq):
    d.qpos[:], d.qvel[:], d.qacc[:] = q, dq, ddq
    mujoco.mj_inverse(m, d)
    return d.qfrc_inverse.copy() + np.asarray(ROBOT.coulomb) * np.tanh(dq / EPS)


def test_panda_inverse_dynamics_and_torque_rate_match_c_api():
    m = js.mj_model("panda7")
    d = mujoco.MjData(m)
    assert ROBOT.n_dof == 7
    tau_rate, tau_rate_c = jax.jit(ROBOT.torque_rate), jax.jit(COMPACT.torque_rate)
    rng = np.random.default_rng(0)
    h = 1e-6
    for _ in range(10):
        q = rng.uniform(m.jnt_range[:, 0], m.jnt_range[:, 1])
        dq, ddq, dddq = rng.normal(size=7), 3 * rng.normal(size=7), 30 * rng.normal(size=7)
        tau, dtau = tau_rate(q, dq, ddq, dddq)
        np.testing.assert_allclose(np.asarray(tau), _c_inverse(m, d, q, dq, ddq), rtol=1e-5, atol=1e-8)
        tau_c, dtau_c = tau_rate_c(q, dq, ddq, dddq)
        np.testing.assert_allclose(np.asarray(tau_c), np.asarray(tau), rtol=1e-12, atol=1e-11)
        np.testing.assert_allclose(np.asarray(dtau_c), np.asarray(dtau), rtol=1e-12, atol=1e-10)
        fd = (_c_inverse(m, d, q + h * dq, dq + h * ddq, ddq + h * dddq)
              - _c_inverse(m, d, q - h * dq, dq - h * ddq, ddq - h * dddq)) / (2 * h)
        np.testing.assert_allclose(np.asarray(dtau), fd, rtol=1e-5, atol=1e-5)


@pytest.mark.slow  # ~350 s on 2 cores; the 7-DOF property suite covers the same limits at scale
def test_panda_random_splines_all_five_limits():
    rng = np.random.default_rng(0)
    paths = [js.spline_path(HOME + rng.uniform(-0.5, 0.5, (5, 7))) for _ in range(3)]
    # three paths with the feasibility margin on, and the first once more with it off
    batch = js.stack_paths(paths + paths[:1])
    margins = jnp.asarray([0.3, 0.3, 0.3, -1.0])

    def run(path, margin):
        sc = js.Scaler(path,
                       js.BoundsEstimator(LIMITS, robot=COMPACT, feasibility_margin=margin,
                                          lookahead=js.Lookahead(16, safety=0.5)), dt=1e-3)
        return js.scale(sc, js.constant_speed(2.0), 3000)

    # LLVM level 1 (LONG_RUN) for this program of 4 × 3000 steps: alone the test took 188 s at
    # level 0, 117 s at 1, 127 s at 2 (set by XLA_FLAGS; the default is 3), 134 s with the option
    tr = jax.jit(jax.vmap(run), compiler_options=LONG_RUN)(batch, margins)
    s = tr.samples
    ratio = lambda x, lim: np.max(np.abs(np.asarray(x)) / np.asarray(lim.hi), axis=(1, 2))  # noqa: E731
    # Without the feasibility bound the acceleration interval turns empty or gets S⁻ > 0 at
    # high speed (Coriolis and f''u̇² terms); the velocity overshot by 4.8 % on path 0 until the
    # look-ahead took its braking authority from the torque rows at the preview points too.
    # Measured now: 1.0000001 without the bound; with it, see below.
    assert ratio(s.dq, LIMITS.qd)[3] <= 1 + 1e-3
    ok = slice(0, 3)
    T = np.asarray(tr.traversal_time)[ok]
    assert np.all(np.isfinite(T)) and np.all(T < 3.0)
    # the predictive rows neglect the T²/2·u⃛ term of u̇_{k+1}: measured excess 1.3e-4 of the limit
    assert np.all(ratio(s.ddq, LIMITS.qdd)[ok] <= 1 + 1e-3)
    assert np.all(ratio(s.dddq, LIMITS.qddd)[ok] <= 1 + 1e-4)
    assert np.all(ratio(s.extra.tau, LIMITS.tau)[ok] <= 1 + 1e-4)
    assert np.all(ratio(s.extra.dtau, LIMITS.taud)[ok] <= 1 + 1e-4)
    # R⁺ falls along these paths while the torque rate caps the jerk; the look-ahead hands
    # the filter the bound at the point where braking can start (measured 8.9e-5 over; it
    # was 0.94 % before the look-ahead accounted for the acceleration ramp and a falling bound).
    assert np.all(ratio(s.dq, LIMITS.qd)[ok] <= 1 + 2e-4)
    # τ re-checked with MuJoCo's C inverse dynamics on the sampled q, q̇, q̈ of one path.
    m = js.mj_model("panda7")
    d = mujoco.MjData(m)
    n = int(np.argmax(np.asarray(s.done[0]))) + 1
    q, dq, ddq = (np.asarray(x[0, :n]) for x in (s.q, s.dq, s.ddq))
    tau = np.array([_c_inverse(m, d, q[k], dq[k], ddq[k]) for k in range(n)])
    np.testing.assert_allclose(np.asarray(s.extra.tau[0, :n]), tau, rtol=1e-6, atol=1e-6)
    assert np.max(np.abs(tau) / np.asarray(LIMITS.tau.hi)) <= 1 + 1e-4
    print("traversal times", T, "velocity ratio", ratio(s.dq, LIMITS.qd)[ok])


@pytest.mark.slow  # ~100 s; CI compares with TOPP-RA on the RP robot (benchmarks/toppra_compare.py)
def test_panda_minimum_time_with_jerk_not_binding_keeps_q_dd_near_toppra():
    """toppra_compare's Panda spline 1 (the second path above), q̇ and q̈ limits, the jerk
    limit at 100× (not binding), u_d = u_end from t = 0: the benchmark's scaler and outside
    re-check. Its look-ahead once took the braking authority at the preview points at the
    speed now only; near the maximum-velocity curve that authority falls steeply with the
    speed, the bound fell from 0.79 to 0.70 as u̇ rose from 0.748 to 0.754, the filter
    (free to switch ü every period) chattered above it and crossed the curve, and q̈ went
    2.7 × its range over (measured with the code of 17ad841). Now q̈ and q̇ hold to 1e-3 of
    their ranges, within 1.10 × TOPP-RA's time on the same limits (measured 1.055)."""
    from jaxscale.testing import peers as tc

    prob = next(p for p in tc.problems(2) if p["name"] == "panda7")
    path = prob["paths"][1]
    T_ref = tc.run_toppra(path, prob, "va", 100)[0]
    assert T_ref is not None and 1.0 < T_ref < 3.0
    T, viol = tc.run_jaxscale(path, prob, "va", int(np.ceil(1.5 * T_ref / tc.DT)), 0.1)
    print("T", T, "TOPP-RA", T_ref, "violations", viol)
    assert viol["qd"] <= 1e-3 and viol["qdd"] <= 1e-3
    assert viol["fd_qd"] <= 1e-2  # the output's own q̇ against differences of its q
    assert T <= 1.10 * T_ref


@pytest.mark.parametrize("name", ["rp", "panda7"])
def test_builtin_models_listed(name):
    assert js.model_path(name).is_file()


INFLECTION = """
import json, pathlib, sys
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
import jaxscale as js
from jaxscale.cli import _problem

sym = lambda x: [[-v for v in x], list(x)]
lim = js.paper.panda_limits()
problem = {
    "robot": {"model": sys.argv[1], "joints": [f"joint{i}" for i in range(1, 8)],
              "hold": {"finger_joint1": 0.04, "finger_joint2": 0.04}},
    "path": {"kind": "spline", "waypoints": [
        [0, -0.6, 0, -2.2, 0, 1.6, 0.8], [0.4, -0.3, 0.2, -1.9, 0.1, 1.8, 0.6],
        [0.8, 0.0, 0.3, -1.6, -0.1, 2.0, 0.4], [1.0, 0.2, 0.1, -1.4, 0.0, 2.1, 0.2]]},
    "time_law": {"kind": "constant_speed", "speed": 0.5},
    "limits": {"from_model": True,
               **{k: sym(np.asarray(getattr(lim, k).hi).tolist()) for k in ("qd", "qdd", "qddd", "taud")}},
    "dt": 0.001, "duration": 6.0}
scaler = _problem.build(problem).scaler
state = tuple(jnp.asarray(x) for x in (0.5, 0.4999999999999998, -6.82822318335057e-13, 0.5))  # u, u̇, ü, watch
est = jax.jit(lambda u, du, ddu, w: js.estimate_bounds(scaler, u, du, ddu, None, w).report)(*state)
b = est.bounds
print(json.dumps({"empty": np.asarray(est.empty).tolist(), "S": [float(b.ddu_min), float(b.ddu_max)]}))
"""


@pytest.mark.slow  # ~1.5 min: compiles the 7-DOF estimator with the look-ahead
def test_no_empty_interval_at_a_joints_inflection_in_the_compiled_estimator():
    """The state where ``jaxscale scale`` on a Menagerie-style Panda (tests/data, fingers held)
    flagged an empty acceleration interval, S⁻ = +3.5e19 > S⁺ = −3.5e19, at t = 1 s: joint 5's
    spline has its inflection at u = 0.5 (f''₅ = 0), where the jerk-margin rows' ü coefficient
    came out ±1e-19 in the compiled estimator (0 eagerly, and 0 under the tests' LLVM
    optimisation level 0, which is why this runs in a process of its own with the command
    line's XLA flags). Rows whose admissible ü lie beyond ±BIG are now the zero-coefficient
    case (``row_interval``; tests/bounds/test_bounds.py has the unit test)."""
    import json
    import os
    import subprocess
    import sys

    from jaxscale._util.env import default_xla_flags

    model = pathlib.Path(__file__).parents[1] / "data" / "menagerie_panda" / "scene.xml"
    env = {**os.environ, "XLA_FLAGS": default_xla_flags()}
    out = subprocess.run([sys.executable, "-c", INFLECTION, str(model)], env=env, capture_output=True, text=True,
                         timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert not any(got["empty"]), got
    lo, hi = got["S"]
    assert -10.0 < lo < 0.0 < hi < 10.0, got
