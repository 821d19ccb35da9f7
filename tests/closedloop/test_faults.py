"""Sensor and actuator faults in the closed loop (``ClosedLoop.faults``): injected, detected
by the loop's guard, ridden out within the limits, reported."""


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


START, STEPS = 2200, 2600  # a fault from 2.2 s on (the scaler cruising), 0.4 s of it and after


@pytest.fixture(scope="module")
def runs():
    """One vmapped closed loop of the paper's "full" scenario per fault, signals recorded:
    {kind: (signals, metrics as floats)}."""
    rows = [("none", 0.0), ("lost", 50), ("frozen", 50), ("bias", 0.002), ("actuator", 0.8)]
    sig, m = study.simulate_rows(rows, START, STEPS, record=True)
    table = study.records(rows, m)
    return {k: (jax.tree.map(lambda x, i=i: x[i], sig), table[i]) for i, (k, _) in enumerate(rows)}


def test_each_fault_is_ridden_out_within_the_limits(runs):
    table = {k: r for k, (_, r) in runs.items()}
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


@pytest.mark.parametrize("kind, code", [("lost", _faults.LOST), ("frozen", _faults.FROZEN)])
def test_a_rejected_measurement_brakes_the_scaler(runs, kind, code):
    sig, _ = runs[kind]
    fault = np.asarray(sig.fault)
    window = slice(START, START + 50)
    assert np.all(fault[window] == code) and not np.any(fault[:START]) and not np.any(fault[START + 50:])
    du, ddu = np.asarray(sig.du), np.asarray(sig.ddu)
    assert np.all(ddu[START + 10:START + 50] <= 1e-9)  # braking (a stop at the current u) while blind
    assert du[START + 49] < du[START] - 0.05
    none, _ = runs["none"]
    assert np.asarray(none.u)[START + 50] > np.asarray(sig.u)[START + 50]  # behind the run without the fault
    assert np.all(np.isfinite(np.asarray(sig.tau_cmd)))


@pytest.mark.slow
def test_the_guard_changes_nothing_without_a_fault(runs):
    """``faults`` given but none injected: the same run as without (to rounding: the faults'
    runs are one vmapped program)."""
    cl, law, _ = js.paper.paper_scenario("full")
    sig, m = jax.jit(lambda c: js.simulate(c, law, STEPS))(cl)
    ref, _ = runs["none"]
    for name in ("u", "du", "q", "tau_cmd"):
        np.testing.assert_allclose(np.asarray(getattr(sig, name)), np.asarray(getattr(ref, name)), rtol=1e-9,
                                   atol=1e-12, err_msg=name)


def test_each_fault_is_reported_with_when_and_what(runs):
    """``js.checks.diagnose_loop`` on the recorded runs: the rejected periods as one event of
    the right kind and times, the weak actuator's clipping with its joints, the bias step's
    empty interval; nothing for the run without faults."""
    names = js.load_robot("rp").joint_names
    limits = js.paper.paper_scenario("full")[0].scaler.estimator.limits
    events = {kind: js.checks.diagnose_loop(sig, names, limits=limits) for kind, (sig, _) in runs.items()}
    assert events["none"] == []
    for kind in ("lost", "frozen"):
        (ev,) = events[kind]
        t = np.asarray(runs[kind][0].t)
        assert ev.kind == f"measurement {kind}" and ev.n_periods == 50, ev
        assert (ev.t_first, ev.t_last) == (float(t[START]), float(t[START + 49])), ev
        assert "braked toward a stop" in str(ev) and "for 50 periods" in str(ev)
    clips = events["actuator"]
    assert clips and {ev.kind for ev in clips} == {"torque clipped"}
    assert all(set(ev.joints) <= set(names) and ev.joints for ev in clips)
    for kind, (_, record) in runs.items():  # the clipped periods are those the metrics count
        assert sum(ev.n_periods for ev in events[kind] if ev.kind == "torque clipped") == record["clipped"], kind
    # the bias step's empty jerk interval (the torque rate cannot be kept, above)
    assert "jerk interval empty" in {ev.kind for ev in events["bias"]}
    sig = runs["actuator"][0]
    with pytest.raises(ValueError, match="signals: expected one unbatched run"):
        js.checks.diagnose_loop(jax.tree.map(lambda x: x[None], sig))
