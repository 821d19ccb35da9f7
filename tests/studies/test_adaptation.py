"""Bound-scaling on the thesis' Path 3 (issue 7, item 1): global ψ adapted over executions,
the local mechanism with look-ahead, and nothing at all — re-checked by finite differences."""


import jax
import numpy as np
import pytest

import jaxscale as js

DT = 1e-3
N = 6000
LIMITS = js.JointLimits(qd=js.limit([-3.0, -3.0], [3.0, 3.0]), qdd=js.limit([-30.0, -30.0], [30.0, 30.0]),
                        qddd=js.limit([-150.0, -150.0], [150.0, 150.0]))
LAW = js.constant_speed(1.5)  # 1.5 revolutions per second: far beyond the limits
_scale = jax.jit(js.scale, static_argnums=2)


def fd_check(tr):
    """(worst excess of FD q̇, q̈, q⃛ over the limits as a fraction of their range, empty samples)."""
    s = jax.tree.map(np.asarray, tr.samples)
    n = int(np.argmax(s.done)) if s.done.any() else N - 1
    q = s.q[: n + 1]
    worst = 0.0
    for k, lim in enumerate((LIMITS.qd, LIMITS.qdd, LIMITS.qddd), start=1):
        x = np.diff(q, n=k, axis=0) / DT**k
        lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
        worst = max(worst, float(np.max(np.maximum(np.maximum(x - hi, lo - x), 0.0) / (hi - lo))))
    return worst, int(np.sum(s.empty[:n].any(-1)))


@pytest.fixture(scope="module")
def path3():
    base = js.Scaler(js.paper.thesis_path3(), js.BoundsEstimator(LIMITS), dt=DT)
    return base, js.scaler.with_estimator(base, feasibility_margin=-1.0, jerk_margin=-1.0)


def test_without_bound_scaling_the_limits_are_violated(path3):
    _, off = path3
    excess, empty = fd_check(_scale(off, LAW, N))
    assert excess > 1.0 and empty > 100  # measured: q⃛ 114 × its range over, 489 empty samples


def test_psi_adapted_over_executions_meets_the_limits(path3):
    _, off = path3
    hist = js.studies.adapt_psi(off, LAW, N, cycles=8)
    psi = hist.converged
    assert 0.1 < hist.edge < 0.5  # measured 0.266 (the thesis: 0.18 on its Path 3, its own limits)
    assert psi == pytest.approx(0.95 * hist.edge)
    failed = [p for p, ok in zip(hist.psi, hist.clean, strict=True) if not ok]
    assert min(failed) > hist.edge and min(failed) - hist.edge < 0.05  # the largest clean ψ, to 5 %
    tr = _scale(js.scaler.with_estimator(off, psi=psi), LAW, N)
    excess, empty = fd_check(tr)
    assert excess < 1e-6 and empty == 0
    assert np.isfinite(float(tr.traversal_time))


@pytest.mark.slow  # ~50 s; CI keeps the ψ adaptation over executions
def test_local_mechanism_with_lookahead_meets_the_limits_at_psi_one_and_saves_time(path3):
    base, off = path3
    ahead = js.scaler.with_estimator(base, lookahead=js.Lookahead(16))
    tr = _scale(ahead, LAW, N)
    excess, empty = fd_check(tr)
    assert excess < 1e-6 and empty == 0
    # against ψ-scaling alone at its adapted value (0.95 × the edge 0.266)
    t_psi = float(_scale(js.scaler.with_estimator(off, psi=0.95 * 0.266), LAW, N).traversal_time)
    assert float(tr.traversal_time) < 0.9 * t_psi  # measured 2.67 s against 3.49 s (example, ψ 0.252)
    # the local mechanism without the look-ahead reacts too late on this path
    excess_local, _ = fd_check(_scale(base, LAW, N))
    assert excess_local > 0.1


def test_adapt_psi_names_bad_arguments(path3):
    base, _ = path3
    for kw, name in [({"psi0": 0.0}, "psi0"), ({"psi0": 1.5}, "psi0"), ({"shrink": 1.0}, "shrink"),
                     ({"grow": 1.0}, "grow"), ({"cycles": 0}, "cycles"), ({"tol": 0.0}, "tol"),
                     ({"backoff": 1.0}, "backoff")]:
        with pytest.raises(ValueError, match=name):
            js.studies.adapt_psi(base, LAW, 10, **kw)


def test_is_clean_needs_authority_of_both_signs():
    ok = js.studies.CycleCheck(True, False, 0.0, 1.0, 1.0, 1.0)
    assert js.studies.is_clean(ok, 0.0, 0.0)
    assert not js.studies.is_clean(ok._replace(jerk_authority=0.0), 0.0, 0.0)  # U⁻ = 0: cannot brake
    assert not js.studies.is_clean(ok._replace(empty=True), 0.0, 0.0)
    assert not js.studies.is_clean(ok._replace(excess=1e-3), 0.0, 0.0)
    assert not js.studies.is_clean(ok._replace(finished=False), 0.0, 0.0)
    assert not js.studies.is_clean(ok, 20.0, 0.0)  # the thesis' Ũ = 20


# The thesis' thresholds: Ũ = 20 on jerk bounds of Ū = 500 keeps 4 % of the jerk free; with a
# jerk margin of that order, the look-ahead's full braking capability and a small κ, the
# look-ahead at ψ = 1 beats ψ-scaling alone on Path 3 (by 36 %) and is within 5 % of it on
# Path 2.
THESIS_THRESHOLDS = {"jerk_margin": 0.05, "feasibility_margin": 0.02, "lookahead": js.Lookahead(16, safety=1.0)}


@pytest.mark.slow  # ~50 s per path; CI keeps the ψ adaptation over executions
@pytest.mark.parametrize("name, psi", [("path2", 0.95 * 0.5625), ("path3", 0.95 * 0.266)])
def test_lookahead_with_the_thesis_thresholds_against_psi_alone(name, psi):
    """ψ at the value adapt_psi converges to (0.95 × the measured edge; the example re-runs the
    adaptation), re-checked clean here, against the look-ahead at ψ = 1."""
    path = {"path2": js.paper.thesis_path2(), "path3": js.paper.thesis_path3()}[name]
    base = js.Scaler(path, js.BoundsEstimator(LIMITS), dt=DT)
    off = js.scaler.with_estimator(base, feasibility_margin=-1.0, jerk_margin=-1.0)
    tr_psi = _scale(js.scaler.with_estimator(off, psi=psi), LAW, N)
    tr_ahead = _scale(js.scaler.with_estimator(base, **THESIS_THRESHOLDS), LAW, N)
    for tr in (tr_psi, tr_ahead):
        excess, empty = fd_check(tr)
        assert excess < 1e-6 and empty == 0
    # measured: Path 2 1.668 s against 1.608 s; Path 3 2.225 s against 3.488 s. Path 2 was
    # 1.583 s before the velocity guard took the rate of a falling R⁺ (docs/theory/filter.md §3):
    # the guard's lag had let the motion ride above the look-ahead's braking curve.
    slack = {"path2": 1.05, "path3": 1.0}[name]
    assert float(tr_ahead.traversal_time) < slack * float(tr_psi.traversal_time)
