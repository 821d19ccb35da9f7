"""Property-suite cases that once failed, re-run with the suite's own outside checks.

Each case in ``data/property_cases_rp.json`` (and ``property_cases_panda7.json``) violated
a limit in the run that its ``source`` names; ``why`` says which mechanism it exercises. They run as one vmapped batch
through ``benchmarks/property_suite.py``'s ``run_chunk`` (finite differences of the sampled
q) and ``recheck`` (MuJoCo's C inverse dynamics for τ and τ̇), with the suite's scaler
(look-ahead 16 and its 512-point velocity curve), and must now pass every check: no limit
beyond the suite's tolerance, no NaN, no empty interval, path finished.
"""

from __future__ import annotations

import json
import pathlib
import sys

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import jaxscale as js

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import property_suite as ps  # noqa: E402

TOL = 1e-3  # the suite's default, a fraction of each limit's range


def _check_recorded(name: str, n_steps: int, t_max: float) -> None:
    data = json.loads((ROOT / "tests" / "data" / f"property_cases_{name}.json").read_text())
    records = data["cases"]
    c = ps.cases_of(records)
    robot = js.load_robot(name)
    m = js.mj_model(name)
    d = mujoco.MjData(m)
    fn = jax.jit(jax.vmap(lambda cc: ps.run_chunk(robot, cc, n_steps)))
    out = jax.tree.map(np.asarray, fn(jax.tree.map(jnp.asarray, c)))
    failed = {}
    for i, r in enumerate(records):
        vals, flags = ps.recheck(out, c, i, m, d, np.asarray(robot.coulomb), float(robot.eps), TOL)
        assert r["flags_when_recorded"], "a recorded case must have failed once"
        if flags:
            failed[r["case"]] = (flags, {k: float(v) for k, v in vals.items()}, r["why"])
    print(name, "traversal times", out["T"])
    assert not failed, failed
    assert np.all(np.isfinite(out["T"])) and np.all(out["T"] < t_max)


def test_recorded_failures_now_pass_the_outside_checks():
    _check_recorded("rp", 3500, 3.4)  # all traverse in < 3 s


@pytest.mark.slow
def test_recorded_panda_failures_now_pass_the_outside_checks():
    """The 7-DOF arm (compiles in minutes on a 2-core CPU, hence slow): 1.70–2.88 s each."""
    _check_recorded("panda7", 4000, 3.2)
