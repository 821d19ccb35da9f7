"""Limits on the joints, the path and the tool; ``limit`` builds a checked pair."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array

# "No limit" is represented by this finite value, so gradients through rows stay finite.
BIG = 1e10
"""The "no limit" magnitude: limits and bounds are clipped to ±BIG, so ±inf means none."""


class Limit(NamedTuple):
    """A (lo, hi) pair; broadcastable arrays, ±inf (or None) for no limit."""

    lo: Array
    hi: Array


class JointLimits(NamedTuple):
    """Joint limits, each a :class:`Limit` of shape (n_joints,) or None (no limit).

    Attributes:
      qd: joint velocity.
      qdd: joint acceleration.
      qddd: joint jerk.
      tau: generalised force (torque rows: needs a robot).
      taud: generalised-force rate (torque-rate rows: needs a robot).
    """

    qd: Limit | None = None
    qdd: Limit | None = None
    qddd: Limit | None = None
    tau: Limit | None = None
    taud: Limit | None = None


class PathLimits(NamedTuple):
    """User limits on u̇, ü, u⃛ themselves; u̇ ≥ 0 by default (no backward motion)."""

    du: Limit = Limit(0.0, jnp.inf)
    ddu: Limit = Limit(-jnp.inf, jnp.inf)
    dddu: Limit = Limit(-jnp.inf, jnp.inf)


class ToolLimits(NamedTuple):
    """Tool-frame limits (thesis (3.9)–(3.11)), each a :class:`Limit` of shape (6,) or None.

    Components [v_x, v_y, v_z, ω_x, ω_y, ω_z] in the world frame: v: linear and angular
    velocity (m/s, rad/s), a: acceleration, j: jerk. Use ±inf for an unlimited component.
    """

    v: Limit | None = None
    a: Limit | None = None
    j: Limit | None = None


def limit(lo, hi) -> Limit:
    """Build a validated :class:`Limit` (raises on NaN or lo > hi)."""
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if np.any(np.isnan(lo_a)) or np.any(np.isnan(hi_a)):
        raise ValueError("limit: lo/hi contain NaN")
    if np.any(lo_a > hi_a):
        raise ValueError(f"limit: lower limit above upper limit (lo={lo_a}, hi={hi_a})")
    return Limit(jnp.asarray(lo_a), jnp.asarray(hi_a))


def scaled(lim: Limit | None, psi) -> Limit | None:
    if lim is None:
        return None
    # clip first: inf·ψ would give an infinite derivative (and NaN gradients) in ψ
    big = BIG
    return Limit(jnp.clip(lim.lo, -big, big) * psi, jnp.clip(lim.hi, -big, big) * psi)
