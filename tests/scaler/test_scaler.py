"""The online scaler and whole-horizon scaling: limits met, vmap, grad."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import check_limits_by_finite_differences

import jaxscale as js

RP_LIMITS = js.JointLimits(
    qd=js.limit([-0.8, -0.8], [2.5, 2.5]),
    qdd=js.limit([-8.0, -8.0], [10.0, 10.0]),
    qddd=js.limit([-110.0, -110.0], [180.0, 180.0]),
)
scale_jit = jax.jit(js.scale, static_argnums=2)


def test_rp_ellipse_kinematic_limits_met():
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(RP_LIMITS, lookahead=js.Lookahead(16)), dt=1e-3)
    tr = scale_jit(sc, js.paper.paper_time_law(), 9000)
    s = tr.samples
    assert np.isfinite(float(tr.traversal_time)) and not bool(tr.any_empty)
    n = int(np.argmax(np.asarray(s.done))) + 1
    # At the samples (analytic chain rule of the scaled u): every limit met to round-off.
    for x, lim in ((s.dq, RP_LIMITS.qd), (s.ddq, RP_LIMITS.qdd), (s.dddq, RP_LIMITS.qddd)):
        x = np.asarray(x[:n])
        span = np.asarray(lim.hi - lim.lo)
        assert np.max((x - np.asarray(lim.hi)) / span) <= 1e-5
        assert np.max((np.asarray(lim.lo) - x) / span) <= 1e-5
    # Re-checked outside jaxscale, by finite differences of the sampled q_d; the differences
    # are centred half a step to 1.5 steps away from the samples: O(T) agreement.
    check_limits_by_finite_differences(s, RP_LIMITS, 1e-3, n, rtol=3e-3)
    # u_d of (42) reaches 2π at t = (2π + 0.5)/1.5 = 4.52 s; braking to rest adds to it
    assert (2 * np.pi + 0.5) / 1.5 < float(tr.traversal_time) < 5.2
    # u never goes backwards, ends exactly at 2π
    assert np.min(np.asarray(s.du)) >= -1e-12
    assert float(s.u[-1]) == pytest.approx(2 * np.pi, abs=1e-9)


def test_without_lookahead_the_motion_overshoots_the_path_end():
    """Without the look-ahead nothing brakes for the path end in time: u runs past 2π. The
    falling joint-velocity bound itself is now followed (the guard's bound rate; before it,
    q̇₁ reached 2.60 for a limit of 2.5)."""
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(RP_LIMITS), dt=1e-3)
    tr = scale_jit(sc, js.paper.paper_time_law(), 9000)
    assert float(tr.samples.u[-1]) > 2 * np.pi + 0.1
    assert float(jnp.max(tr.samples.dq[:, 0])) <= 2.5 + 1e-5 * 3.3


def _spline_batch(n_paths, seed=0):
    rng = np.random.default_rng(seed)
    ws = np.cumsum(rng.normal(scale=0.3, size=(n_paths, 6, 2)), axis=1)
    return js.stack_paths([js.spline_path(w) for w in ws])


@pytest.mark.slow  # ~70 s; CI keeps test_vmap_over_limits_and_time_laws
def test_vmap_over_paths_equals_loop():
    lim = js.JointLimits(qd=js.limit([-1.0, -1.0], [1.0, 1.0]), qdd=js.limit([-3.0, -3.0], [3.0, 3.0]),
                         qddd=js.limit([-30.0, -30.0], [30.0, 30.0]))
    paths = _spline_batch(1000)
    law = js.constant_speed(0.5)
    n = 60

    def run(path):
        tr = js.scale(js.Scaler(path, js.BoundsEstimator(lim), dt=0.01), law, n)
        return tr.samples.u, tr.samples.dddq

    batched = jax.jit(jax.vmap(run))(paths)
    single = jax.jit(run)
    for i in range(1000):
        p = jax.tree.map(lambda x: x[i], paths)
        u, j = single(p)
        np.testing.assert_allclose(batched[0][i], u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batched[1][i], j, rtol=1e-9, atol=1e-9)


def test_vmap_over_limits_and_time_laws():
    path = js.paper.thesis_path2()
    speeds = jnp.asarray([0.2, 0.5, 1.0])
    scales = jnp.asarray([0.5, 1.0, 2.0])
    laws = js.stack_time_laws([js.constant_speed(float(s)) for s in speeds])
    base = js.JointLimits(qd=js.limit([-1.0, -1.0], [1.0, 1.0]), qdd=js.limit([-5.0, -5.0], [5.0, 5.0]),
                          qddd=js.limit([-50.0, -50.0], [50.0, 50.0]))

    def run(law, k):
        lim = jax.tree.map(lambda x: x * k, base)
        return js.scale(js.Scaler(path, js.BoundsEstimator(lim), dt=1e-3), law, 300).samples.u[-1]

    out = jax.jit(jax.vmap(run))(laws, scales)
    for i in range(3):
        lim = jax.tree.map(lambda x, k=scales[i]: x * k, base)
        sc = js.Scaler(path, js.BoundsEstimator(lim), dt=1e-3)
        want = js.scale(sc, js.constant_speed(float(speeds[i])), 300).samples.u[-1]
        assert float(out[i]) == pytest.approx(float(want), rel=1e-12)


@functools.partial(jax.jit, static_argnums=())
def _objective(params):
    qd_scale, radius, psi = params
    path = js.paper.thesis_path2(25.0, 1.0)
    path = js.Path(path.fn, {**path.params, "a": path.params["a"] * radius}, path.u_end)
    lim = js.JointLimits(qd=js.Limit(jnp.asarray([-1.0, -1.0]) * qd_scale, jnp.asarray([1.0, 1.0]) * qd_scale),
                         qdd=js.limit([-5.0, -5.0], [5.0, 5.0]), qddd=js.limit([-60.0, -60.0], [60.0, 60.0]))
    sc = js.Scaler(path, js.BoundsEstimator(lim, psi=psi), dt=1e-3)
    tr = js.scale(sc, js.constant_speed(3.0), 500)
    return jnp.mean(tr.samples.u)


def test_grad_matches_central_finite_differences():
    x0 = jnp.asarray([1.0, 1.0, 0.9])
    g = jax.grad(_objective)(x0)
    assert np.all(np.isfinite(np.asarray(g)))
    for i in range(3):
        h = 1e-6
        e = jnp.zeros(3).at[i].set(h)
        fd = (_objective(x0 + e) - _objective(x0 - e)) / (2 * h)
        assert float(g[i]) == pytest.approx(float(fd), rel=2e-3, abs=1e-8), i
    assert abs(float(g[0])) > 1e-4  # the velocity limit binds: its gradient is not trivially zero


def test_online_step_matches_scale():
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(RP_LIMITS), dt=1e-3)
    law = js.paper.paper_time_law()
    tr = scale_jit(sc, law, 200)
    step = jax.jit(js.scaler_step)
    st = js.scaler_init(sc)
    for k in range(200):
        ref = js.reference_at(law, st.t, sc.path.u_end)
        st, smp = step(sc, st, ref)
        if k % 50 == 0:
            assert float(smp.u) == pytest.approx(float(tr.samples.u[k]), abs=1e-12)
    assert float(st.filter.u) == pytest.approx(float(tr.samples.u[-1] + 0), abs=1e-2)
    # the ahead-of-time step of a control loop: the same samples, references as plain floats
    fast = js.compile_step(sc)
    st = js.scaler_init(sc)
    for k in range(200):
        ref = js.reference_at(law, st.t, sc.path.u_end)
        st, smp = fast(st, js.Reference(*(float(x) for x in ref)))
        if k % 50 == 0:
            assert float(smp.u) == pytest.approx(float(tr.samples.u[k]), abs=1e-12)
            assert float(smp.dddu) == pytest.approx(float(tr.samples.dddu[k]), abs=1e-9)
    # the state it returned is passed back unpacked; a copy of it is packed: the same step
    ref = js.Reference(0.5, 1.0, 0.0)
    copy = jax.tree.map(jnp.asarray, st)
    a, b = fast(st, ref), fast(copy, ref)
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        assert isinstance(x, np.ndarray) and x.dtype == np.asarray(y).dtype
        np.testing.assert_array_equal(x, y)
    # every leaf (binding kinds and joints, empty flags, the look-ahead's watch point) as the
    # jitted step gives it: shape, dtype, value
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(step(sc, st, ref)), strict=True):
        y = np.asarray(y)
        assert x.shape == y.shape and x.dtype == y.dtype
        if np.issubdtype(y.dtype, np.floating):
            np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-12)
        else:
            np.testing.assert_array_equal(x, y)
    with pytest.raises(TypeError, match="measurement"):
        fast(st, ref, object())
    with pytest.raises(TypeError, match=r"state\.t: compiled for float64"):  # a state of another dtype
        fast(js.scaler_init(sc, jnp.float32(0.0)), js.Reference(0.0, 0.0, 0.0))


def test_working_precision_is_the_start_points_with_the_lookahead():
    """A float64 scaler started from a float32 u0 runs in float32 (the filter state's dtype):
    the look-ahead's watch point is carried in it too (it was float64, and the scan's carry
    changed dtype). Traced only: the carry's dtypes are fixed at trace time."""
    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(js.paper.rp_limits(), robot=js.load_robot("rp"),
                                      lookahead=js.Lookahead(4)), dt=1e-3)
    tr = jax.eval_shape(lambda u0: js.scale(sc, js.constant_speed(1.0), 20, u0), jnp.float32(0.0))
    assert tr.samples.u.dtype == jnp.float32 and tr.samples.du.dtype == jnp.float32


def test_float32_scale_runs_and_meets_limits():
    path = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), js.paper.rp_ellipse())
    lim = jax.tree.map(lambda x: jnp.asarray(x, jnp.float32), RP_LIMITS)
    sc = js.Scaler(path, js.BoundsEstimator(lim, lookahead=js.Lookahead(16)), dt=jnp.float32(1e-3))
    tr = scale_jit(sc, js.paper.paper_time_law(), 9000, jnp.float32(0.0))
    s = tr.samples
    assert s.u.dtype == jnp.float32
    # the clock is a compensated sum: within one rounding of k·dt at every sample (a plain
    # float32 sum t + dt is 2.5e-4 s behind after 6000 periods)
    k_dt = np.arange(9000) * float(np.float32(1e-3))
    assert np.max(np.abs(np.asarray(s.t, float) - k_dt)) <= float(np.spacing(np.float32(9.0)))
    n = int(np.argmax(np.asarray(s.done))) + 1
    assert n < 9000
    for x, lim_ in ((s.dq, lim.qd), (s.ddq, lim.qdd), (s.dddq, lim.qddd)):
        span = np.asarray(lim_.hi - lim_.lo)
        x = np.asarray(x[:n])
        assert np.max((x - np.asarray(lim_.hi)) / span) <= 1e-3
        assert np.max((np.asarray(lim_.lo) - x) / span) <= 1e-3


def test_compile_step_picks_its_form_by_the_small_loop_threshold(monkeypatch):
    """The one-trip loop only where XLA:CPU emits it as one call: XLA_FLAGS sets a positive
    small-while-loop threshold, or jaxlib ≥ 0.12 sets a large one by default (elsewhere the
    loop's body runs the plain step's kernels); both forms give the same step."""
    from jaxscale.scaler import _online
    from jaxscale.scaler._online import CompiledStep, small_loops

    threshold = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold="
    for version, flags, want in (((0, 10), "--xla_cpu_use_fusion_emitters=false", False),
                                 ((0, 11), "", False),
                                 (None, "", False),
                                 ((0, 10), threshold + "1000000", True),
                                 ((0, 12), "", True),
                                 ((1, 0), "", True),
                                 ((0, 12), threshold + "0", False)):
        monkeypatch.setattr(_online, "jaxlib_version", lambda v=version: v)
        monkeypatch.setenv("XLA_FLAGS", flags)
        assert small_loops() is want, (version, flags)
    monkeypatch.setattr(_online, "jaxlib_version", lambda: (0, 10))
    monkeypatch.setenv("XLA_FLAGS", threshold + "1000000")
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(RP_LIMITS), dt=1e-3)  # kinematic: compiles fast
    st = js.scaler_init(sc)
    forms = [CompiledStep(sc, st), CompiledStep(sc, st, loop=False)]  # the flag's choice, and forced
    assert [f.loop for f in forms] == [True, False]
    states = [st, st]
    for k in range(50):
        ref = js.Reference(0.02 * k, 1.0, 0.0)
        out = [f(s, ref) for f, s in zip(forms, states, strict=True)]
        for x, y in zip(jax.tree.leaves(out[0]), jax.tree.leaves(out[1]), strict=True):
            np.testing.assert_allclose(np.asarray(x, float), np.asarray(y, float), rtol=1e-12, atol=1e-12)
        states = [o[0] for o in out]


def test_compile_step_loop_form_keeps_the_whole_step_in_its_loop():
    """In its one-trip loop (``loop=True``) no part of the step is hoisted out of the loop into
    top-level kernels: outside the loop the program only slices the state for the loop's start
    and reads the trip count, at most 8 kernels in all, which XLA:CPU runs in order on the
    calling thread (more, and it hands them to its thread pool). So under XLA:CPU's
    small-while-loop threshold the step is one kernel call, made on the calling thread.
    Without an optimization barrier in the body, XLA hoisted the parts that depend on the
    reference and on ψ alone (15 kernels that read the input on this scaler); with the barrier
    but XLA's loop-invariant code motion on, it hoisted the step's constants (the plan's grid,
    index masks): 21 top-level kernels on the RP step with look-ahead 16 and torque rows."""
    import re

    from helpers import repo_script

    from jaxscale.scaler._online import CompiledStep

    sk = repo_script("benchmarks", "step_kernels")
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(RP_LIMITS, lookahead=js.Lookahead(16, curve_points=64)),
                   dt=1e-3)
    hlo = CompiledStep(sc, js.scaler_init(sc), loop=True).compiled.as_text()
    comps, entry = sk._computations(hlo)
    # the loop: a while, or (jaxlib >= 0.12, whose default threshold holds the step) a call of
    # one, which XLA:CPU emits as one kernel
    def is_loop(line):
        op = sk.opcode(line)
        return op == "while" or (op == "call" and 'xla_cpu_small_call="true"' in line)

    reads, kernels = set(), []  # the entry's instructions that read the input, and those of them that are kernels
    for line in comps[entry]:
        name, op = sk._NAME.match(line), sk.opcode(line)
        if name is None:
            continue
        if op == "parameter" or reads & set(re.findall(r"%([\w.\-]+)", line.split("=", 1)[1])):
            reads.add(name.group(1))
            if op is not None and op not in sk.SKIP and not is_loop(line):
                kernels.append(op)
    assert any(is_loop(line) for line in comps[entry])
    assert len(kernels) <= 4, kernels
    assert sk.kernels(hlo, (comps, entry))[0] <= 8
