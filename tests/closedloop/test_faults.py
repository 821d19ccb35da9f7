"""Sensor and actuator faults in the closed loop (``ClosedLoop.faults``): injected, detected
by the loop's guard, ridden out within the limits, reported."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale.closedloop import _faults
from jaxscale.testing import faults as study

TOL = 1e-3  # of each limit's range: the commanded torque, and the set-point's q̇, q̈, q⃛


def test_inject_and_the_guard():
    f = js.closedloop.Faults(drop_start=3, drop_periods=2, freeze_start=10, freeze_periods=1, bias_start=20,
                             bias=jnp.asarray([0.1, 0.0]))
    meas = (jnp.asarray([1.0, 2.0]), jnp.asarray([0.5, 0.5]), jnp.asarray([0.0, 1.0]))
    last = (jnp.asarray([0.9, 1.9]), jnp.asarray([0.4, 0.4]), jnp.asarray([0.1, 1.1]))
    for k, want in ((2, meas), (3, None), (4, None), (5, meas), (10, last)):
        got = _faults.inject(f, jnp.asarray(k), meas, last)
        if want is None:
            assert all(np.all(np.isnan(np.asarray(x))) for x in got)
            assert int(_faults.verdict(got, last, True)) == _faults.LOST
        else:
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    frozen = _faults.inject(f, jnp.asarray(10), meas, last)
    assert int(_faults.verdict(frozen, last, jnp.asarray(True))) == _faults.FROZEN
    assert int(_faults.verdict(frozen, last, jnp.asarray(False))) == _faults.OK  # at rest: repeats are fine
    biased = _faults.inject(f, jnp.asarray(25), meas, last)
    np.testing.assert_allclose(np.asarray(biased[0]), [1.1, 2.0])
    assert int(_faults.verdict(biased, last, True)) == _faults.OK  # a bias is not detectable here


@pytest.fixture(scope="module")
def table():
    rows = [("none", 0.0), ("lost", 50), ("frozen", 50), ("bias", 0.002), ("actuator", 0.8)]
    return {r["kind"]: r for r in study.run(rows, start=2200, n_steps=6000, log=lambda *a: None)}


def test_each_fault_is_ridden_out_within_the_limits(table):
    for kind, r in table.items():
        assert not r["any_nan"], (kind, r)
        keys = ("viol_qd", "viol_qdd", "viol_qddd", "viol_tau") + (() if kind == "bias" else ("viol_taud",))
        for key in keys:
            assert r[key] <= TOL, (kind, key, r[key])
        assert bool(r["any_empty"]) == (kind == "bias"), (kind, r)
    # a bias step steps the feedback K_p·b: no jerk keeps the commanded torque's rate then, and
    # the scaler says so (an empty interval) rather than pass it silently
    assert table["bias"]["viol_taud"] > TOL
    assert table["lost"]["fault_periods"] == 50 and table["frozen"]["fault_periods"] == 50
    assert table["none"]["fault_periods"] == 0 and table["bias"]["fault_periods"] == 0
    assert table["none"]["clipped"] == 0 and table["actuator"]["clipped"] > 0  # the weak actuator saturates
    # a bias moves the tool off the path (by about the bias times the arm's reach)
    assert table["bias"]["error_curve"] > 10 * table["none"]["error_curve"]
    # the braking while blind is recovered: the reference is far ahead, the time is lost nowhere else
    for kind in ("lost", "frozen"):
        assert abs(table[kind]["traversal_time"] - table["none"]["traversal_time"]) <= 0.01


def test_the_guard_changes_nothing_without_a_fault(table):
    """``faults`` given but none injected: the same run, number for number, as without."""
    cl, law, _ = js.paper.paper_scenario("full")
    m = jax.jit(lambda c: js.simulate(c, law, 6000, record=False))(cl)
    for name in m._fields:
        if name != "fault_periods":  # the table's runs are one vmapped program: rounding differs
            np.testing.assert_allclose(float(getattr(m, name)), table["none"][name], rtol=1e-9, err_msg=name)


def test_lost_measurements_brake_the_scaler():
    cl, law, _ = js.paper.paper_scenario("full")
    f = js.closedloop.Faults(drop_start=2200, drop_periods=100, bias=jnp.zeros(2))
    sig, m = jax.jit(lambda c: js.simulate(c, law, 2400))(dataclasses.replace(cl, faults=f))
    fault = np.asarray(sig.fault)
    assert np.all(fault[2200:2300] == _faults.LOST) and not np.any(fault[:2200]) and not np.any(fault[2300:])
    du, ddu = np.asarray(sig.du), np.asarray(sig.ddu)
    assert np.all(ddu[2210:2290] <= 1e-9)  # braking (a stop at the current u) while blind
    assert du[2299] < du[2200] - 0.1
    assert np.all(np.diff(du[2205:2300]) <= 1e-12)
    assert np.all(np.isfinite(np.asarray(sig.tau_cmd)))
