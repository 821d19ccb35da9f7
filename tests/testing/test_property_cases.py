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

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from helpers import LONG_RUN, ROOT

import jaxscale as js
from jaxscale.testing import cases as ps

TOL = 1e-3  # the suite's default, a fraction of each limit's range


def _check_recorded(name: str, n_steps: int, t_max: float) -> None:
    data = json.loads((ROOT / "tests" / "data" / f"property_cases_{name}.json").read_text())
    records = data["cases"]
    c = ps.cases_of(records)
    robot = js.load_robot(name)
    m = js.mj_model(name)
    d = mujoco.MjData(m)
    fn = jax.jit(jax.vmap(lambda cc: ps.run_chunk(robot, cc, n_steps)), compiler_options=LONG_RUN)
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
    """The 7-DOF arm (compiles in minutes on a 2-core CPU, hence slow): 1.70–3.60 s each."""
    _check_recorded("panda7", 4000, 3.7)


def test_a_run_split_over_calls_draws_the_same_cases():
    """``--first-chunk K`` continues a run cut short: its chunks are those of one long run."""
    long = ps.chunks("rp", 3, 7)
    _, second, third = next(long), next(long), next(long)
    resumed = ps.chunks("rp", 3, 7, first_chunk=1)
    for want in (second, third):
        got = next(resumed)
        for a, b in zip(jax.tree.leaves(want), jax.tree.leaves(got), strict=True):
            np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="first_chunk"):
        ps.chunks("rp", 3, 7, first_chunk=-1)


def test_a_chunk_run_in_two_passes_gives_the_output_of_one(monkeypatch):
    """``split_steps``: the stragglers resumed from their carry (in padded batches of
    ``straggler_batch``) give, case for case, the figures of one uninterrupted pass; cases
    the horizon stops are not resumed. A 2.6 s horizon, so that some cases end inside it
    and some do not (the RP cases take 1.4–4 s).

    To rounding: each compiled program rounds in its own last bits (fusion differs with
    what it returns), and thousands of closed-loop steps carry that into the excesses
    that are rounding themselves (~1e-8 of a range); 1e-6 is a thousandth of the suite's
    tolerance. The traversal time and the flags must agree exactly."""
    monkeypatch.setitem(ps.STEPS, "rp", 2600)
    quiet = lambda *_: None  # noqa: E731
    one = ps.run("rp", 3, 3, 11, TOL, log=quiet)
    two = ps.run("rp", 3, 3, 11, TOL, log=quiet, split_steps=1000, straggler_batch=2)
    assert two["stragglers"] == 3 and two["split_steps"] == 1000  # every case still moving at 1 s
    assert one["stragglers"] == 0 and one["split_steps"] == 0
    for a, b in zip(one["per_case"], two["per_case"], strict=True):
        assert (a["case"], a["T"], a["flags"]) == (b["case"], b["T"], b["flags"])
        for k in ps.KEYS:
            assert abs(a[k] - b[k]) <= 1e-6, (a, b)
    assert two["counts"] == one["counts"] and two["periods"] == one["periods"]
    times = [r["T"] for r in one["per_case"]]
    print("traversal times", times)
    assert np.isinf(times).any() and np.isfinite(times).any()  # both kinds of end are exercised
    with pytest.raises(ValueError, match="split_steps"):
        ps.run("rp", 3, 3, 11, TOL, split_steps=-1)


def _part(first, cases, periods, unfinished, worst_taud, failures):
    counts = {k: 0 for k in (*ps.KEYS, "nan", "unfinished", "empty")}
    counts["unfinished"], counts["taud"] = unfinished, int(worst_taud > TOL)
    worst = {k: 0.0 for k in ps.KEYS} | {"taud": worst_taud}
    return {"robot": "rp", "seed": 3, "chunk": 4, "curve": 512, "tol": TOL, "steps": 12000,
            "first_case": first, "cases": cases, "failed": len(failures), "violated": len(failures),
            "seconds": 10.0, "counts": counts, "worst": worst,
            "worst_cases": {"taud": {"case": failures[0]}} if worst_taud > TOL else {},
            "failures": [{"case": c} for c in failures], "periods": {str(k): v for k, v in periods.items()}}


def test_merge_adds_up_disjoint_ranges():
    a = _part(0, 8, {2500: 3, 2600: 4}, 1, 0.0, [])
    b = _part(8, 4, {2400: 1, 3000: 2, 2600: 1}, 0, 0.02, [9, 11])
    m = ps.merge([b, a])  # any order
    assert m["ranges"] == [[0, 8], [8, 12]] and m["cases"] == 12 and m["failed"] == 2
    assert m["counts"]["unfinished"] == 1 and m["counts"]["taud"] == 1
    assert m["worst"]["taud"] == 0.02 and m["worst_cases"]["taud"]["case"] == 9
    assert [f["case"] for f in m["failures"]] == [9, 11]
    t = [2.5] * 3 + [2.6] * 4 + [np.inf] + [2.4] + [3.0] * 2 + [2.6]
    assert m["periods"] == {2400: 1, 2500: 3, 2600: 5, 3000: 2}
    assert m["traversal_time_median"] == pytest.approx(np.median(t))
    with pytest.raises(ValueError, match="overlap"):
        ps.merge([a, _part(6, 4, {}, 0, 0.0, [])])
    with pytest.raises(ValueError, match="seed"):
        ps.merge([a, b | {"seed": 4}])
