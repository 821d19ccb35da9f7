"""Bounds estimator: limits → bounds R±, S±, U± on u̇, ü, u⃛ (FORMULATION §2, (32)–(39)).

Every limit is a *row* ``lo ≤ c·x + d ≤ hi`` on the scalar x = u̇, ü or u⃛ of its level.
A row's admissible set is an interval (empty when c = 0 and d ∉ [lo, hi]); the bounds
handed to the filter are the intersection over the rows of each level. Joint kinematic
rows, user (path) rows, and — in :mod:`jaxscale._robot` — torque and torque-rate rows are
all :class:`Rows` groups, tagged with a :class:`Kind` so the estimator can report which
joint and which kind of limit binds each bound.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._filter import Bounds

Array = jax.Array

# "No limit" is represented by this finite value, so gradients through rows stay finite.
BIG = 1e10


class Kind(enum.IntEnum):
    """Kind of limit that a row represents (reported as the binding kind)."""

    NONE = -1
    PATH = 0  # user limits on u̇, ü, u⃛ themselves (3.15)–(3.17)
    VELOCITY = 1  # joint velocity (8), (34)
    ACCELERATION = 2  # joint acceleration (9), (35)
    JERK = 3  # joint jerk (10), (36)
    TORQUE = 4  # generalised force (6), (24)
    TORQUE_RATE = 5  # generalised-force derivative (7), (31)
    TOOL = 6  # tool-frame rows (thesis ch. 3)
    LOOKAHEAD = 7  # R⁺ lowered by the velocity look-ahead (braking to a bound ahead)
    FEASIBILITY = 8  # R⁺ lowered so that [S⁻, S⁺] keeps a braking and accelerating margin
    JERK_MARGIN = 9  # S± bounded so that the jerk-level rows keep authority of both signs


class Rows(NamedTuple):
    """A group of rows lo ≤ c·x + d ≤ hi, arrays of shape (..., m), all of one kind."""

    kind: int
    c: Array
    d: Array
    lo: Array
    hi: Array


class Interval(NamedTuple):
    lo: Array
    hi: Array
    empty: Array  # lo > hi, or a c = 0 row whose d is outside its limits
    kind_lo: Array
    joint_lo: Array
    kind_hi: Array
    joint_hi: Array


class Binding(NamedTuple):
    """Which kind of limit (:class:`Kind`) and which joint (−1: none) binds each bound."""

    kind: Array  # (..., 6) in the order of Bounds' fields
    joint: Array  # (..., 6)


class BoundsReport(NamedTuple):
    bounds: Bounds
    binding: Binding
    empty: Array  # (..., 3): velocity, acceleration, jerk interval empty
    # The jerk a ramp of ü to 0 can count on throughout (U⁻ while ü > 0, U⁺ while ü < 0):
    # no larger in size than the jerk bound now, and than its value at the ramp's end.
    # None: the jerk bounds themselves (see ``_scaler._jerk_authority``).
    ramp_jerk: Limit | None = None
    # The u where the look-ahead's anticipated S⁺ inside the ramp ü → 0 is tightest (+inf:
    # none), read again at the next step (``ScalerState.watch``). None: no look-ahead.
    watch: Array | None = None


class Limit(NamedTuple):
    """A (lo, hi) pair; broadcastable arrays, ±inf (or None) for no limit."""

    lo: Array
    hi: Array


class JointLimits(NamedTuple):
    """Joint limits, each a :class:`Limit` of shape (n_joints,) or None.

    qd: velocity, qdd: acceleration, qddd: jerk, tau: generalised force,
    taud: generalised-force rate.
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


def limit(lo, hi) -> Limit:
    """Build a validated :class:`Limit` (raises on NaN or lo > hi)."""
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if np.any(np.isnan(lo_a)) or np.any(np.isnan(hi_a)):
        raise ValueError("limit: lo/hi contain NaN")
    if np.any(lo_a > hi_a):
        raise ValueError(f"limit: lower limit above upper limit (lo={lo_a}, hi={hi_a})")
    return Limit(jnp.asarray(lo_a), jnp.asarray(hi_a))


def _finite(x, dtype):
    return jnp.clip(jnp.asarray(x, dtype), -BIG, BIG)


def row_interval(c, d, lo, hi):
    """Admissible x of one row: (x_lo, x_hi, empty) (FORMULATION §2)."""
    pos, neg = c > 0, c < 0
    zero = ~(pos | neg)
    cs = jnp.where(zero, 1.0, c)
    a, b = (lo - d) / cs, (hi - d) / cs
    x_lo = jnp.where(pos, a, jnp.where(neg, b, -BIG))
    x_hi = jnp.where(pos, b, jnp.where(neg, a, BIG))
    empty = zero & ((d < lo) | (d > hi))
    return x_lo, x_hi, empty


def intersect(groups: Sequence[Rows]) -> Interval:
    """Intersection of the intervals of all rows of one level, with the binding rows.

    The rows' joint axes are short (one entry per joint), so the max/min over them and the
    binding row are taken column by column as element-wise selects, which XLA fuses with
    the rows themselves (an array reduction, an arg-max and a gather each end a fusion: on
    the CPU an unbatched step paid a kernel for each). The result is that of max/argmax over
    the concatenated rows: the first binding row wins a tie, and a NaN in any row propagates
    to the bound (and is its binding row).
    """
    dtype = jnp.result_type(*[g.c for g in groups])
    cols = []
    for g in groups:
        c = jnp.asarray(g.c, dtype)
        d, lo, hi = (jnp.broadcast_to(_finite(x, dtype), c.shape) for x in (g.d, g.lo, g.hi))
        x_lo, x_hi, empty = row_interval(c, d, lo, hi)
        for j in range(c.shape[-1]):
            joint = -1 if g.kind == Kind.PATH else j
            cols.append((x_lo[..., j], x_hi[..., j], empty[..., j], int(g.kind), joint))
    shape = jnp.broadcast_shapes(*[col[0].shape for col in cols])
    b = lambda x: jnp.broadcast_to(x, shape)  # noqa: E731
    lo, hi, empty = b(cols[0][0]), b(cols[0][1]), b(cols[0][2])
    k_lo = k_hi = jnp.full(shape, cols[0][3])
    j_lo = j_hi = jnp.full(shape, cols[0][4])
    for x_lo, x_hi, e, kind, joint in cols[1:]:
        up = jnp.isnan(x_lo) | (x_lo > lo)  # strict: the first of equal rows stays binding
        down = jnp.isnan(x_hi) | (x_hi < hi)
        up, down = up & ~jnp.isnan(lo), down & ~jnp.isnan(hi)  # a NaN bound stays NaN
        lo, k_lo, j_lo = jnp.where(up, x_lo, lo), jnp.where(up, kind, k_lo), jnp.where(up, joint, j_lo)
        hi, k_hi, j_hi = jnp.where(down, x_hi, hi), jnp.where(down, kind, k_hi), jnp.where(down, joint, j_hi)
        empty = empty | e
    return Interval(lo, hi, (lo > hi) | empty, k_lo, j_lo, k_hi, j_hi)


def kinematic_rows(f1, f2, f3, du, ddu, limits: JointLimits, path_limits: PathLimits):
    """Rows of joint velocity, acceleration, jerk and user limits (FORMULATION §2 table).

    Returns three lists of :class:`Rows`: for x = u̇, x = ü, x = u⃛.
    """
    one = jnp.ones(f1.shape[:-1] + (1,), f1.dtype)
    zero = jnp.zeros_like(one)
    pl = path_limits

    def path_row(lim):
        return Rows(Kind.PATH, one, zero, jnp.asarray(lim.lo)[..., None], jnp.asarray(lim.hi)[..., None])

    vel, acc, jerk = _chain_rule_rows(f1, f2, f3, du, ddu, (limits.qd, limits.qdd, limits.qddd),
                                      (Kind.VELOCITY, Kind.ACCELERATION, Kind.JERK))
    return [path_row(pl.du)] + vel, [path_row(pl.ddu)] + acc, [path_row(pl.dddu)] + jerk


def _chain_rule_rows(f1, f2, f3, du, ddu, lims, kinds):
    """Rows of a quantity x(u) at the three levels: ẋ = f1·u̇, ẍ = f2·u̇² + f1·ü,
    x⃛ = f3·u̇³ + 3f2·u̇ü + f1·u⃛ (FORMULATION §2 table), one (possibly None) limit and kind per
    level; a None limit gives no row."""
    du_, ddu_ = du[..., None], ddu[..., None]
    offsets = (jnp.zeros_like(f1), f2 * du_**2, f3 * du_**3 + 3.0 * f2 * du_ * ddu_)
    return tuple([] if lim is None else [Rows(kind, f1, d, lim.lo, lim.hi)]
                 for lim, d, kind in zip(lims, offsets, kinds, strict=True))


class ToolLimits(NamedTuple):
    """Tool-frame limits (thesis (3.9)–(3.11)), each a :class:`Limit` of shape (6,) or None.

    Components [v_x, v_y, v_z, ω_x, ω_y, ω_z] in the world frame: v: linear and angular
    velocity (m/s, rad/s), a: acceleration, j: jerk. Use ±inf for an unlimited component.
    """

    v: Limit | None = None
    a: Limit | None = None
    j: Limit | None = None


def tool_rows(g1, g2, g3, du, ddu, limits: ToolLimits):
    """Tool rows of the three levels (thesis (3.9)–(3.11)), from the tool path's derivatives
    g1…g3 (:class:`~jaxscale.ToolDerivatives`): twist g1·u̇, acceleration g2·u̇² + g1·ü,
    jerk g3·u̇³ + 3g2·u̇ü + g1·u⃛ — the joint rows' form with f' → g1."""
    return _chain_rule_rows(g1, g2, g3, du, ddu, (limits.v, limits.a, limits.j), (Kind.TOOL,) * 3)


def estimate(vel: Sequence[Rows], acc: Sequence[Rows], jerk: Sequence[Rows]) -> BoundsReport:
    """Bounds (37)–(39) from the rows of each level, with binding rows and empty flags."""
    iv, ia, ij = intersect(vel), intersect(acc), intersect(jerk)
    bounds = Bounds(iv.lo, iv.hi, ia.lo, ia.hi, ij.lo, ij.hi)
    kind = jnp.stack([iv.kind_lo, iv.kind_hi, ia.kind_lo, ia.kind_hi, ij.kind_lo, ij.kind_hi], -1)
    joint = jnp.stack([iv.joint_lo, iv.joint_hi, ia.joint_lo, ia.joint_hi, ij.joint_lo, ij.joint_hi], -1)
    empty = jnp.stack([iv.empty, ia.empty, ij.empty], -1)
    return BoundsReport(bounds, Binding(kind, joint), empty)
