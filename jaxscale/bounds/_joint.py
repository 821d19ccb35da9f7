"""Constraint source: joint velocity, acceleration and jerk limits, paper (8)–(10), rows
(34)–(36): q̇ = f'·u̇, q̈ = f''·u̇² + f'·ü, q⃛ = f'''·u̇³ + 3f''·u̇ü + f'·u⃛."""

from __future__ import annotations

import jax.numpy as jnp

from ._levels import At, Levels
from ._limits import JointLimits, PathLimits
from ._path_limits import path_rows
from ._rows import Kind, Rows


def chain_rule_rows(f1, f2, f3, du, ddu, lims, kinds):
    """Rows of a quantity x(u) at the three levels: ẋ = f1·u̇, ẍ = f2·u̇² + f1·ü,
    x⃛ = f3·u̇³ + 3f2·u̇ü + f1·u⃛, one (possibly None) limit and kind per level; a None limit
    gives no row. Returns three lists of :class:`Rows` (x = u̇, ü, u⃛)."""
    du_, ddu_ = du[..., None], ddu[..., None]
    offsets = (jnp.zeros_like(f1), f2 * du_**2, f3 * du_**3 + 3.0 * f2 * du_ * ddu_)
    return tuple([] if lim is None else [Rows(kind, f1, d, lim.lo, lim.hi)]
                 for lim, d, kind in zip(lims, offsets, kinds, strict=True))


def kinematic_rows(f1, f2, f3, du, ddu, limits: JointLimits, path_limits: PathLimits):
    """Rows of the path's own limits and of the joints' velocity, acceleration and jerk limits.

    Args:
      f1: f' at u, shape (..., n_joints).
      f2: f'' at u, the same shape.
      f3: f''' at u, the same shape.
      du: the state's u̇.
      ddu: the state's ü.
      limits: the joint limits (only qd, qdd, qddd are read).
      path_limits: the limits on u̇, ü, u⃛ themselves.

    Returns:
      Three lists of :class:`Rows`, for x = u̇, x = ü, x = u⃛; the path's row first.
    """
    path = path_rows(f1, path_limits)
    vel, acc, jerk = chain_rule_rows(f1, f2, f3, du, ddu, (limits.qd, limits.qdd, limits.qddd),
                                     (Kind.VELOCITY, Kind.ACCELERATION, Kind.JERK))
    return path.vel + vel, path.acc + acc, path.jerk + jerk


class JointSource:
    """The joints' velocity, acceleration and jerk rows (a None limit: no rows)."""

    needs_terms = False
    needs_rate = False

    def __init__(self, limits: JointLimits):
        self.limits = limits

    def rows(self, at: At) -> Levels:
        d, lim = at.d, self.limits
        return Levels(*chain_rule_rows(d.f1, d.f2, d.f3, at.du, at.ddu, (lim.qd, lim.qdd, lim.qddd),
                                       (Kind.VELOCITY, Kind.ACCELERATION, Kind.JERK)))

    def jerk_rows_at_speed(self, d, v, st):
        lim = self.limits.qddd
        if lim is None:
            return []
        v_ = v[..., None]
        return [(Rows(Kind.JERK, d.f1, d.f3 * v_**3, lim.lo, lim.hi), 3.0 * d.f2 * v_)]
