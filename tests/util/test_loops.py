"""The rolled (CPU) and unrolled (GPU) loop variants compute the same thing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale._util import loops as _loops


def _bisection(style, x):
    def body(c):
        lo, hi = c
        mid = 0.5 * (lo + hi)
        below = mid * mid <= x
        return jnp.where(below, mid, lo), jnp.where(below, hi, mid)

    with _loops.style(style):
        return jax.jit(lambda y: _loops.rounds(50, body, (jnp.zeros_like(y), jnp.full_like(y, 4.0)),
                                               until_converged=lambda c: jnp.all(c[1] - c[0] < 1e-300)))(x)


def test_fixed_rounds_match_between_variants_and_sqrt():
    x = jnp.linspace(0.1, 3.0, 7)
    lo_r, _ = _bisection("rolled", x)
    lo_u, _ = _bisection("unrolled", x)
    np.testing.assert_array_equal(lo_r, lo_u)
    np.testing.assert_allclose(lo_r, np.sqrt(np.asarray(x)), rtol=1e-13)
    with pytest.raises(ValueError, match="name"):
        with _loops.style("fast"):
            pass


def test_by_platform_traces_one_variant_where_only_the_cpu_can_lower(monkeypatch):
    """With style None, a CPU-only jax traces the rolled loop alone; where another backend
    could lower the trace, both variants are traced behind a platform switch."""
    def jaxpr():
        return str(jax.make_jaxpr(lambda x: _loops.rounds(8, lambda c: c * 0.5 + 1.0, x))(jnp.ones(3)))

    if jax.default_backend() == "cpu":
        text = jaxpr()
        assert "platform_index" not in text and text.count("scan[") == 1, text
    monkeypatch.setattr(_loops, "_cpu_only", lambda: False)
    text = jaxpr()
    assert "platform_index" in text and text.count("scan[") == 1 and text.count("mul") == 9, text


@pytest.mark.slow  # ~120 s: the GPU's loop form traced on the CPU
def test_scaler_trajectory_is_the_same_with_unrolled_loops():
    """The whole RP scaler (kinematic rows, feasibility bound, look-ahead): the filter's
    ramp-length search stops early when rolled and runs all its rounds when unrolled; the
    results agree. (Kinematic rows keep the two compilations short; the loops are the same.)"""
    lim = js.paper.rp_limits()._replace(tau=None, taud=None)
    sc = js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(lim, lookahead=js.Lookahead(4)), dt=1e-3)
    law = js.TimeLaw(jnp.asarray([-1e30, 0.0]), jnp.asarray([[0.0, 0.0], [0.0, 1.5]]))
    out, loops = {}, {}
    for style in ("rolled", "unrolled"):
        with _loops.style(style):
            st = js.scaler_init(sc, 0.0)
            jaxpr = jax.make_jaxpr(lambda s: js.scaler_step(sc, s, js.reference_at(law, s.t, 1.0)))(st)
            loops[style] = str(jaxpr).count("while[")  # the ramp-length searches that stop early
            tr = jax.jit(lambda s, t: js.scale(s, t, 150))(sc, law)  # a fresh function: no shared trace
        out[style] = np.stack([np.asarray(tr.samples.u), np.asarray(tr.samples.dddu)])
    assert loops["rolled"] >= 3 and loops["unrolled"] == 0, loops
    assert np.all(np.isfinite(out["rolled"])) and np.ptp(out["rolled"][1]) > 0
    np.testing.assert_allclose(out["unrolled"], out["rolled"], rtol=1e-12, atol=1e-12)


def test_tie_keeps_every_value_and_derivative():
    """The tie changes no bit of the carry (−0.0, ±inf, nan, integers, booleans), even with
    non-finite inputs, adds nothing to derivatives, and makes the carry batched under vmap."""
    init = (jnp.asarray([0.0, -0.0, 1.5, jnp.inf, -jnp.inf, jnp.nan]), jnp.asarray([3, -2], jnp.int32),
            jnp.asarray([True, False]), jnp.asarray(-0.0, jnp.float32))
    deps = jnp.asarray([1.0, jnp.inf, jnp.nan, -2.0])
    out = jax.jit(lambda d: _loops.tie_to(d)(init))(deps)
    for x, y in zip(init, out, strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape
        assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
    batched = jax.vmap(lambda d: _loops.tie_to(d)(init))(jnp.stack([deps, 2 * deps, 3 * deps]))
    assert all(x.shape == (3, *y.shape) for x, y in zip(batched, init, strict=True))
    jac = jax.jacfwd(lambda d: _loops.tie_to(d)((jnp.zeros(2), 2.0 * d[0])))(deps)
    np.testing.assert_array_equal(jac[0], np.zeros((2, 4)))
    np.testing.assert_array_equal(jac[1], [2.0, 0.0, 0.0, 0.0])
    assert _loops.tie_to(np.ones(2))(init) is init  # nothing traced: nothing to tie to


def test_vmapped_scale_batches_its_scan_body_once():
    """scale's initial state (u = 0 at rest) is tied to the scaler, so vmap batches the
    period's body in one pass of scan's fixpoint instead of two (docs/dev/architecture.md, loops)."""
    import sys

    batching = pytest.importorskip("jax._src.interpreters.batching")
    sizes = []  # the bodies scan's batching rule batches (jax < 0.12 calls batch_jaxpr, later batch_jaxpr_axes)
    names = [n for n in ("batch_jaxpr", "batch_jaxpr_axes") if hasattr(batching, n)]
    originals = {n: getattr(batching, n) for n in names}

    def counting(name):
        def f(jaxpr, *args, **kwargs):
            if sys._getframe(1).f_code.co_name == "_scan_batching_rule":
                sizes.append(len(jaxpr.jaxpr.eqns))
            return originals[name](jaxpr, *args, **kwargs)
        return f

    sc = js.Scaler(js.paper.rp_ellipse(),
                   js.BoundsEstimator(js.paper.rp_limits()._replace(tau=None, taud=None)), dt=1e-3)
    law = js.constant_speed(1.0)
    limits = jax.tree.map(lambda x: jnp.stack([x, 0.9 * x]), sc.estimator.limits)
    for n in names:
        setattr(batching, n, counting(n))
    try:
        jax.make_jaxpr(jax.vmap(
            lambda lim: js.scale(js.scaler.with_estimator(sc, limits=lim), law, 20).traversal_time))(limits)
    finally:
        for n in names:
            setattr(batching, n, originals[n])
    assert sizes, "scan's batching rule no longer calls batching.batch_jaxpr or batch_jaxpr_axes"
    assert sizes.count(max(sizes)) == 1, sorted(sizes)[-4:]
