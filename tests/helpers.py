"""Shared, compiled-once helpers for the tests."""

import dataclasses
import functools
import importlib
import os
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

import jaxscale as js

# For ``jax.jit(..., compiler_options=LONG_RUN)``: LLVM level 1 for one program where
# conftest set level 0 (XLA's HLO passes and fusion are the same at both); a user's own
# XLA_FLAGS are left alone. For the programs that run thousands of periods, level 0's slower
# code costs more than level 1's longer compile: test_property_cases' recorded cases took
# 129 s alone at level 0, 88 s at 1.
LONG_RUN = ({"xla_backend_optimization_level": 1}
            if "--xla_backend_optimization_level=0" in os.environ.get("XLA_FLAGS", "") else {})


ROOT = pathlib.Path(__file__).resolve().parents[1]


def repo_script(folder: str, name: str):
    """The module ``folder/name.py`` of this repository (``benchmarks``, ``examples``), with
    its folder on ``sys.path``: the scripts import their siblings by name."""
    where = str(ROOT / folder)
    if where not in sys.path:
        sys.path.insert(0, where)
    return importlib.import_module(name)


@functools.partial(jax.jit, static_argnames=())
def run_filter(state, refs, bounds, dt):
    """Scan filter_step over per-step references and bounds (leading time axis)."""

    def body(s, x):
        r, b = x
        s2 = js.filter_step(s, r, b, dt)
        return s2, s2

    _, out = jax.lax.scan(body, state, (refs, bounds))
    return out


def const_bounds(n, v=(-1.0, 1.0), a=(-5.0, 5.0), j=(-50.0, 50.0)):
    f = lambda x: jnp.full((n,), x, jnp.float64)  # noqa: E731
    return js.Bounds(f(v[0]), f(v[1]), f(a[0]), f(a[1]), f(j[0]), f(j[1]))


def step_ref(n, target):
    z = jnp.zeros((n,))
    return js.Reference(jnp.full((n,), target), z, z, z)


def settle_index(out, target, tol=1e-9):
    """Number of steps after which u == target, u̇ == 0, ü == 0 (within tol) for good.

    ``out[i]`` is the state after i + 1 steps.
    """
    u, du, ddu = (np.asarray(x) for x in (out.u, out.du, out.ddu))
    ok = (np.abs(u - target) <= tol * max(1.0, abs(target))) & (np.abs(du) <= 1e-7) & (np.abs(ddu) <= 1e-6)
    bad = np.nonzero(~ok)[0]
    return 0 if bad.size == 0 else int(bad[-1]) + 2


def check_limits_by_finite_differences(samples, limits, dt, n, rtol):
    """Re-check q_d's velocity, acceleration and jerk from differences of sampled q."""
    q = np.asarray(samples.q[:n])
    worst = {}
    for order, lim in ((1, limits.qd), (2, limits.qdd), (3, limits.qddd)):
        fd = np.diff(q, order, axis=0) / dt**order
        lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
        span = hi - lo
        worst[order] = float(np.max(np.maximum(fd - hi, lo - fd) / span))
        assert worst[order] <= rtol, (order, worst[order])
    return worst


def planning(scaler, n: int, refine: int = 8):
    """``scaler`` whose look-ahead reads a plan of ``n`` points, ``refine`` samples per cell
    (:func:`js.scaler_init` builds it)."""
    la = dataclasses.replace(scaler.estimator.lookahead, curve_points=n, refine=refine)
    return js.scaler.with_estimator(scaler, lookahead=la)
