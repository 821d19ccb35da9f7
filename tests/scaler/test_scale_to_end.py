"""scale_to_end: the samples of scale, period by period, computed only up to the path end.

The two are separately compiled programs of the same step: XLA may order a few operations
differently, so floats agree to 1e-12 relative (measured: 1 ulp), flags exactly."""

import jax
import numpy as np
import pytest

import jaxscale as js

LIMITS = js.JointLimits(qd=js.limit([-1, -1], [1, 1]), qdd=js.limit([-4, -4], [4, 4]),
                        qddd=js.limit([-40, -40], [40, 40]))
SCALER = js.Scaler(js.spline_path(np.array([[0.1, 0.2], [0.3, 0.1], [0.6, 0.4]])),
                   js.BoundsEstimator(LIMITS, lookahead=js.Lookahead(0)), dt=1e-3)
LAW = js.constant_speed(0.5)
N = 4000  # u reaches the end near t = 2.2 s


def same(a, b, k):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        if np.issubdtype(x.dtype, np.floating):
            np.testing.assert_allclose(x, y[:k], rtol=1e-12, atol=1e-14)
        else:
            np.testing.assert_array_equal(x, y[:k])


@pytest.fixture(scope="module")
def full():
    return jax.tree.map(np.asarray, jax.jit(js.scale, static_argnums=2)(SCALER, LAW, N))


def test_stops_after_the_chunk_that_reaches_the_end_with_the_same_samples(full):
    calls = []
    tr = js.scale_to_end(SCALER, LAW, N, chunk=700, progress=lambda *a: calls.append(a))
    k = len(tr.samples.t)
    first_done = int(np.argmax(full.samples.done))
    assert full.samples.done[-1] and k < N and k % 700 == 0 and k - 700 <= first_done < k
    same(tr.samples, full.samples, k)
    assert int(np.argmax(tr.samples.done)) == first_done
    assert tr.traversal_time == full.traversal_time
    assert [c[0] for c in calls] == list(range(700, k + 1, 700)) and all(c[1] == N for c in calls)
    assert calls[-1][2] == pytest.approx(float(tr.samples.u[-1]))


def test_a_horizon_too_short_runs_whole_and_is_cut_at_max_steps(full):
    tr = js.scale_to_end(SCALER, LAW, 1500, chunk=700)  # 3 chunks computed, 1500 periods kept
    assert len(tr.samples.t) == 1500 and not np.any(tr.samples.done) and tr.traversal_time == np.inf
    same(tr.samples, full.samples, 1500)


@pytest.mark.parametrize("kw, name", [({"chunk": 0}, "chunk"), ({"max_steps": 2.5}, "max_steps")])
def test_bad_arguments_are_named(kw, name):
    args = {"max_steps": 10, **kw}
    with pytest.raises(ValueError, match=name):
        js.scale_to_end(SCALER, LAW, args.pop("max_steps"), **args)


def test_chunks_after_the_first_reuse_its_program():
    """The first state from scaler_init was uncommitted to a device while each chunk returns a
    committed one: with torque rows, the second chunk compiled the program again (7 s for the
    RP arm here, ~40 s with its look-ahead). The first state is now put on the device."""
    from jaxscale.scaler import _scaler

    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"),
                                      lookahead=js.Lookahead(0)), dt=1e-3)
    _scaler._scan_chunk_jit.clear_cache()
    tr = js.scale_to_end(sc, js.paper.paper_time_law(), 150, chunk=50)
    assert len(tr.samples.t) == 150
    assert _scaler._scan_chunk_jit._cache_size() == 1


def test_a_jitted_step_compiles_once_from_the_initial_state():
    """The same cause for a user's own loop of ``jax.jit(js.scaler_step)``: its second call
    compiled the step again (5 s for the RP arm with torque rows, here)."""
    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"),
                                      lookahead=js.Lookahead(0)), dt=1e-3)
    law = js.paper.paper_time_law()
    step = jax.jit(lambda *a: js.scaler_step(*a))  # its own cache (jit caches by function)
    st = js.scaler_init(sc)
    for _ in range(3):
        st, _ = step(sc, st, js.reference_at(law, st.t, sc.path.u_end))
    assert step._cache_size() == 1
