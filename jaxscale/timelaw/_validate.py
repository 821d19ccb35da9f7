"""Checks of a time law at the Python boundary."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._util.checks import check_finite, concrete
from ._law import evaluate_time_law


def check_time_law(time_law, n: int = 257, t_end: float | None = None) -> None:
    """ValueError if a concrete time law holds NaN/inf or goes backwards (u̇_d < 0)."""
    if not concrete(time_law):
        return
    check_finite("time_law", time_law)
    if t_end is None:
        br = np.asarray(time_law.breaks, float)
        t_end = float(br.max()) + 1.0 if br.size else 1.0
    with jax.ensure_compile_time_eval():
        t = jnp.linspace(0.0, t_end, n)
        r = jax.vmap(lambda x: evaluate_time_law(time_law, x))(t)
    du = np.asarray(r.du)
    if np.any(du < -1e-12 * max(1.0, float(np.max(np.abs(du))))):
        k = int(np.argmax(du < 0))
        raise ValueError(f"time_law: goes backwards (u̇_d = {du[k]:.3g} < 0 at t = {float(t[k]):.6g})")
