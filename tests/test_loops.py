"""The rolled (CPU) and unrolled (GPU) loop variants compute the same thing."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxscale as js
from jaxscale import _loops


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


def test_scaler_trajectory_is_the_same_with_unrolled_loops():
    """The whole RP scaler (kinematic rows, feasibility bound, look-ahead): the filter's
    ramp-length search stops early when rolled and runs all its rounds when unrolled; the
    results agree. (Kinematic rows keep the two compilations short; the loops are the same.)"""
    sc = js.Scaler(js.rp_ellipse(), js.rp_limits()._replace(tau=None, taud=None), dt=1e-3, lookahead_points=4)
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
