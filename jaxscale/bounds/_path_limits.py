"""Constraint source: the user's limits on u̇, ü, u⃛ themselves (thesis (3.15)–(3.17))."""

from __future__ import annotations

import jax.numpy as jnp

from ._levels import At, Levels
from ._limits import PathLimits
from ._rows import Kind, Rows


def path_rows(f1, limits: PathLimits) -> Levels:
    """Rows lo ≤ x ≤ hi on x = u̇, ü, u⃛ (c = 1, d = 0), shaped as f' without its joint axis."""
    one = jnp.ones(f1.shape[:-1] + (1,), f1.dtype)
    zero = jnp.zeros_like(one)

    def row(lim):
        return Rows(Kind.PATH, one, zero, jnp.asarray(lim.lo)[..., None], jnp.asarray(lim.hi)[..., None])

    return Levels([row(limits.du)], [row(limits.ddu)], [row(limits.dddu)])


class PathSource:
    """The limits on u̇, ü, u⃛ themselves (binding joint −1)."""

    needs_terms = False
    needs_rate = False

    def __init__(self, limits: PathLimits):
        self.limits = limits

    def rows(self, at: At) -> Levels:
        return path_rows(at.d.f1, self.limits)

    def jerk_rows_at_speed(self, d, v, st):
        one = jnp.ones_like(v[..., None])
        pl = self.limits
        row = Rows(Kind.PATH, one, 0.0 * one, jnp.asarray(pl.dddu.lo)[..., None], jnp.asarray(pl.dddu.hi)[..., None])
        return [(row, 0.0 * one)]
