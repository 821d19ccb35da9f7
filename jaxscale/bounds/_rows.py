"""Rows and their intersection: the algebra every constraint source shares.

Every limit is a *row* ``lo ≤ c·x + d ≤ hi`` on the scalar x = u̇, ü or u⃛ of its level
(paper (32)–(36)). A row's admissible set is an interval (empty when c = 0 and
d ∉ [lo, hi]); the bounds handed to the filter, (37)–(39), are the intersection over the
rows of each level. Each group of rows is tagged with a :class:`Kind`, so that the
estimator reports which joint and which kind of limit binds each bound.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._limits import BIG, Limit

Array = jax.Array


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
    POWER = 10  # joint mechanical power τ·q̇ (:class:`~jaxscale.bounds.JointPowerSource`)


class Rows(NamedTuple):
    """A group of rows lo ≤ c·x + d ≤ hi, arrays of shape (..., m), all of one kind."""

    kind: int
    c: Array
    d: Array
    lo: Array
    hi: Array


class Interval(NamedTuple):
    """The intersection of a group of rows on one variable: [lo, hi], whether it is empty, and
    the kind (:class:`Kind`) and joint of the row that sets each end."""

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


class Bounds(NamedTuple):
    """Bounds on u̇ (R⁻, R⁺), ü (S⁻, S⁺) and u⃛ (U⁻, U⁺) for one control step."""

    du_min: Array | float
    du_max: Array | float
    ddu_min: Array | float
    ddu_max: Array | float
    dddu_min: Array | float
    dddu_max: Array | float


class BoundsReport(NamedTuple):
    """What the bounds estimator returns for one step: the bounds, which limit binds each,
    which of the three intervals is empty, the jerk a ramp ü → 0 can count on
    (``ramp_jerk``) and the look-ahead's watch point (``watch``)."""

    bounds: Bounds
    binding: Binding
    empty: Array  # (..., 3): velocity, acceleration, jerk interval empty
    # The jerk a ramp of ü to 0 can count on throughout (U⁻ while ü > 0, U⁺ while ü < 0):
    # no larger in size than the jerk bound now, and than its value at the ramp's end.
    # None: the jerk bounds themselves (see ``jerk_authority`` in ``_authority``).
    ramp_jerk: Limit | None = None
    # The u where the look-ahead's anticipated S⁺ inside the ramp ü → 0 is tightest (+inf:
    # none), read again at the next step (``LookaheadState.watch``). None: no look-ahead.
    watch: Array | None = None


def _finite(x, dtype):
    return jnp.clip(jnp.asarray(x, dtype), -BIG, BIG)


_TAG = 1 << 16  # a binding tag's kind unit (a level's rows number fewer: joint + 1 < _TAG)


def _row_terms(c, d, lo, hi):
    """A row's terms broadcast together, in floats (a row of integers is solved in floats)."""
    c, d, lo, hi = jnp.broadcast_arrays(c, d, lo, hi)
    dtype = jnp.result_type(float, c, d, lo, hi)
    return tuple(x.astype(dtype) for x in (c, d, lo, hi))


def row_interval(c, d, lo, hi):
    """Admissible x of one row lo ≤ c·x + d ≤ hi: (x_lo, x_hi, empty) (docs/theory/formulation.md §2).

    c = 0: every x where lo ≤ d ≤ hi, none (``empty``) where not. Invariant: a row whose
    admissible x all lie beyond ±BIG (the "no limit" value) is that c = 0 case, returned as
    (−BIG, BIG, empty): such a c is rounding noise on a coefficient that is zero (a joint at
    an inflection of its path, f'' = 0), and the row, violated at every x a filter can reach,
    bounds nothing. A row with a NaN among c, d, lo, hi gives NaN ends (which
    :func:`intersect` carries to the bound), whatever c is.
    """
    c, d, lo, hi = _row_terms(c, d, lo, hi)
    full = lambda v: lax.full_like(c, v)  # noqa: E731
    pos, neg = c > 0, c < 0
    zero = ~(pos | neg)  # c = 0, or c NaN
    cs = lax.select(c == 0, full(1.0), c)  # a NaN c stays: a and b NaN
    a, b = (lo - d) / cs, (hi - d) / cs
    # c = 0: unbounded, unless a NaN term made a or b NaN (x == x: not NaN); c NaN: a, b
    x_lo = lax.select(pos, a, lax.select(neg, b, lax.select(a == a, full(-BIG), a)))
    x_hi = lax.select(pos, b, lax.select(neg, a, lax.select(b == b, full(BIG), b)))
    far = (x_lo > BIG) | (x_hi < -BIG)
    empty = (zero & ((d < lo) | (d > hi))) | far
    return lax.select(far, full(-BIG), x_lo), lax.select(far, full(BIG), x_hi), empty


def intersect(groups: Sequence[Rows]) -> Interval:
    """Intersection of the intervals of all rows of one level, with the binding rows.

    The result is that of max/argmax over the concatenated rows: the first binding row wins
    a tie, and a NaN in any row propagates to the bound (and is its binding row). It is
    taken as a pairwise tree over the rows side by side: ⌈log2 m⌉ rounds of element-wise
    selects on neighbouring blocks, which XLA fuses with the rows themselves (no array
    reduction, arg-max or gather, each of which ends a fusion: a kernel on the CPU), in a
    program that grows with log2 m rather than with the m rows. Invariant: a round keeps
    the left block's row unless the right block's is NaN or strictly beyond it and the
    left's is not NaN, so each block holds its first NaN row, else its first extreme row.
    Each group's intervals are solved where the group is (:func:`row_interval`); only the
    selects run on the rows side by side.
    """
    (lo, hi), empty, (tags_lo, tags_hi) = _binding_tree(groups, (True, True))
    unit = jnp.asarray(_TAG, tags_lo.dtype)  # tags of rows are ≥ 0: lax.div/rem are floor and mod
    return Interval(lo, hi, (lo > hi) | empty, lax.div(tags_lo, unit), lax.rem(tags_lo, unit) - 1,
                    lax.div(tags_hi, unit), lax.rem(tags_hi, unit) - 1)


def upper_end(groups: Sequence[Rows]) -> tuple[Array, Array]:
    """The upper end of the intersection of the rows of one level and the joint of the row that
    sets it, alone: ``(iv.hi, iv.joint_hi)`` of ``iv = intersect(groups)`` exactly (the same
    tree on the upper ends, without the lower ends' half).
    """
    (hi,), _, (tags,) = _binding_tree(groups, (False, True))
    return hi, lax.rem(tags, jnp.asarray(_TAG, tags.dtype)) - 1


def _binding_tree(groups: Sequence[Rows], sides: tuple[bool, bool]):
    """:func:`intersect`'s tree: the ends asked for (``sides``: lower, upper), each with its
    binding tag (kind·_TAG + joint + 1), and whether any row is empty."""
    dtype = jnp.result_type(*[g.c for g in groups])
    x_los, x_his, emps, kinds, joints = [], [], [], [], []
    for g in groups:
        x_lo, x_hi, e = row_interval(*_clipped(g, dtype))
        x_los.append(x_lo), x_his.append(x_hi), emps.append(e)
        m = x_lo.shape[-1]
        kinds += [int(g.kind)] * m
        joints += [-1] * m if g.kind == Kind.PATH else list(range(m))
    shape = jnp.broadcast_shapes(*[x.shape[:-1] for x in x_los])
    lo, hi, empty = (_side_by_side(xs, shape) for xs in (x_los, x_his, emps))
    n = len(kinds)
    if n >= _TAG:
        raise ValueError(f"groups: {n} rows on one level, at most {_TAG - 1}")
    width = _pow2(n)  # padded to a power of two: pads never bind
    # the lower ends and the negated upper ends side by side: one tree takes the max of both
    # (negation is exact, NaN stays NaN), each row's kind and joint as one tag,
    # kind·_TAG + joint + 1 (pads: −1)
    ends = [x for x, want in zip((lo, -hi), sides, strict=True) if want]
    vals = _pad_last(jnp.stack(ends), width, jnp.asarray(-jnp.inf, lo.dtype))
    empty = _pad_last(empty, width, jnp.asarray(False))
    tags = np.full(width, -1)
    tags[:n] = np.asarray(kinds) * _TAG + np.asarray(joints) + 1
    tags = jnp.broadcast_to(jnp.asarray(tags), vals.shape)
    while width > 1:
        (v_l, v_r), (t_l, t_r), (e_l, e_r) = ((x[..., 0::2], x[..., 1::2]) for x in (vals, tags, empty))
        right = ((v_r != v_r) | (v_r > v_l)) & (v_l == v_l)  # x != x: NaN
        vals, tags, empty = lax.select(right, v_r, v_l), lax.select(right, t_r, t_l), e_l | e_r
        width //= 2
    vals, tags = vals[..., 0], tags[..., 0]
    out = [vals[0]] if sides[0] else []
    if sides[1]:
        out.append(-vals[-1])
    return out, empty[..., 0], list(tags)


def rows_contain(groups: Sequence[Rows], m) -> Array:
    """Whether the intersection of the rows of one level holds [−m, m] (m ≥ 0, batch-shaped):
    every row's admissible interval (:func:`row_interval`) holds it and none is empty.

    Invariant: for m ≥ 0 this is ``iv.lo <= -m & iv.hi >= m & ~iv.empty`` of
    ``iv = intersect(groups)`` (a NaN row holds nothing), with the rows solved as there,
    taken row by row: an AND over the rows side by side instead of the max/min and binding
    tags, as a pairwise tree of elementwise ANDs (like :func:`intersect`'s selects, no
    array reduction).
    """
    m = jnp.asarray(m, jnp.result_type(*[g.c for g in groups]))[..., None]
    return _tree(_solved(groups, m.shape[:-1], solve=_row_hold) >= m, lax.bitwise_and, jnp.asarray(True))  # pads hold


def rows_margin(groups: Sequence[Rows]) -> Array:
    """The authority of the rows of one level: the largest m such that every row's admissible
    interval (:func:`row_interval`) holds [−m, m], the least over the rows of min(−x_lo, x_hi)
    (negative where some row excludes 0; NaN where a row has a NaN term).

    Invariant: it is ``min(-iv.lo, iv.hi)`` of ``iv = intersect(groups)`` exactly, emptiness
    aside (an empty row counts by its ends, as in the intersection's lo and hi): each row's
    min(−x_lo, x_hi) in closed form, min(d − lo, hi − d)/|c| (:func:`_row_margin`), the rows
    side by side as in :func:`rows_contain`, taken as a pairwise tree of element-wise minima
    (NaN-propagating, like the intersection's selects; no array reduction).
    """
    m = _solved(groups, solve=_row_margin)
    return _tree(m, jnp.minimum, jnp.asarray(jnp.inf, m.dtype))  # pads bound nothing


def _row_margin(c, d, lo, hi):
    """min(−x_lo, x_hi) of :func:`row_interval`'s (x_lo, x_hi), exactly, in fewer operations.

    For c ≠ 0, −x_lo and x_hi are (d − lo)/|c| and (hi − d)/|c| whatever c's sign (IEEE
    subtraction and division are exact under negation), and the row lies beyond ±BIG
    (row_interval's clip to (−BIG, BIG)) exactly where one of them is below −BIG; for c = 0
    it is BIG; NaN where row_interval's ends are.
    """
    c, d, lo, hi = _row_terms(c, d, lo, hi)
    big = lax.full_like(c, BIG)
    below, above = d - lo, hi - d
    q_lo, q_hi = below / jnp.abs(c), above / jnp.abs(c)
    far = (q_lo < -big) | (q_hi < -big)
    gap = jnp.minimum(below, above)  # NaN where d, lo or hi is
    return lax.select(c == 0, lax.select(gap == gap, big, gap), lax.select(far, big, jnp.minimum(q_lo, q_hi)))


def _row_hold(c, d, lo, hi):
    """A row's containment test value: for m ≥ 0, :func:`row_interval`'s admissible interval
    of the row holds [−m, m] (and the row is not empty) exactly where ``_row_hold(...) >= m``.

    For c ≠ 0 it is min(d − lo, hi − d)/|c|, :func:`_row_margin`'s closed form: x_lo ≤ −m
    and x_hi ≥ m is min(−x_lo, x_hi) ≥ m (negation and IEEE division commute), and a row
    beyond ±BIG (row_interval's empty ``far`` row) has a value below −BIG, so it holds no
    m ≥ 0 without the clip; NaN where a term is. For c = 0: BIG where lo ≤ d ≤ hi, −inf
    elsewhere (also where d or a limit is NaN).
    """
    c, d, lo, hi = _row_terms(c, d, lo, hi)
    below, above = d - lo, hi - d
    size = jnp.abs(c)
    at_zero = lax.select(jnp.minimum(below, above) >= 0, lax.full_like(c, BIG), lax.full_like(c, -jnp.inf))
    return lax.select(c == 0, at_zero, jnp.minimum(below / size, above / size))


def lower_end(groups: Sequence[Rows]) -> Array:
    """The lower end of the intersection of the rows of one level alone: the greatest x_lo
    over the rows (NaN where a row has a NaN term).

    Invariant: it is ``intersect(groups).lo``, with the rows solved side by side as in
    :func:`rows_contain` and taken as a pairwise tree of element-wise maxima (NaN-propagating,
    like the intersection's selects), without the upper end and the binding tags.
    """
    x_lo, _, _ = _solved(groups)
    return _tree(x_lo, jnp.maximum, jnp.asarray(-jnp.inf, x_lo.dtype))  # pads bound nothing


def _solved(groups: Sequence[Rows], *batch, solve=row_interval):
    """Every row of the groups solved side by side (``solve``, by default :func:`row_interval`:
    (x_lo, x_hi, empty), on the rows joined along the last axis, broadcast to their batch
    shape and ``batch``'s)."""
    dtype = jnp.result_type(*[g.c for g in groups])
    terms = [_clipped(g, dtype) for g in groups]
    shape = jnp.broadcast_shapes(*[t[0].shape[:-1] for t in terms], *batch)
    return solve(*(_side_by_side(xs, shape) for xs in zip(*terms, strict=True)))


def _tree(x, op, fill) -> Array:
    """``op`` (associative, element-wise) over the last axis of ``x`` as a pairwise tree:
    padded with ``fill`` to a power of two, ⌈log2 m⌉ rounds on neighbouring entries."""
    width = _pow2(x.shape[-1])
    x = _pad_last(x, width, fill)
    while width > 1:
        x = op(x[..., 0::2], x[..., 1::2])
        width //= 2
    return x[..., 0]


def _clipped(g: Rows, dtype) -> tuple[Array, Array, Array, Array]:
    """A group's (c, d, lo, hi) in ``dtype``, d and the limits clipped to ±BIG and broadcast
    to c's shape: the terms :func:`row_interval` solves."""
    c = jnp.asarray(g.c, dtype)
    return (c, *(jnp.broadcast_to(_finite(x, dtype), c.shape) for x in (g.d, g.lo, g.hi)))


def _side_by_side(xs, shape) -> Array:
    """Arrays (..., m_i) broadcast to the batch ``shape`` and joined along the rows."""
    return jnp.concatenate([jnp.broadcast_to(x, tuple(shape) + x.shape[-1:]) for x in xs], -1)


def _pow2(n: int) -> int:
    """The least power of two ≥ n (1 for n ≤ 1)."""
    return 1 << max(n - 1, 0).bit_length()


def _pad_last(x, width: int, fill) -> Array:
    """``x`` padded with ``fill`` along its last axis to ``width`` entries."""
    pad = [(0, 0, 0)] * x.ndim
    pad[-1] = (0, width - x.shape[-1], 0)
    return lax.pad(x, fill, pad)


def report_of(vel: Sequence[Rows], acc: Sequence[Rows], jerk: Sequence[Rows]) -> BoundsReport:
    """Bounds (37)–(39) from the rows of each level, with binding rows and empty flags."""
    iv, ia, ij = intersect(vel), intersect(acc), intersect(jerk)
    bounds = Bounds(iv.lo, iv.hi, ia.lo, ia.hi, ij.lo, ij.hi)
    kind = jnp.stack([iv.kind_lo, iv.kind_hi, ia.kind_lo, ia.kind_hi, ij.kind_lo, ij.kind_hi], -1)
    joint = jnp.stack([iv.joint_lo, iv.joint_hi, ia.joint_lo, ia.joint_hi, ij.joint_lo, ij.joint_hi], -1)
    empty = jnp.stack([iv.empty, ia.empty, ij.empty], -1)
    return BoundsReport(bounds, Binding(kind, joint), empty)


def tag(binding: Binding, bound: str, where, kind, joint) -> Binding:
    """Binding with ``bound`` (a field of :class:`Bounds`: ``"du_max"``, ...) set to
    (kind, joint) where ``where``."""
    # a select on a one-hot column, not a scatter: XLA:CPU keeps a step without scatters in
    # one kernel (jaxscale.scaler._online)
    col = jnp.arange(len(Bounds._fields)) == Bounds._fields.index(bound)
    sel = col & jnp.asarray(where)[..., None]
    return Binding(jnp.where(sel, jnp.asarray(kind, binding.kind.dtype)[..., None], binding.kind),
                   jnp.where(sel, jnp.asarray(joint, binding.joint.dtype)[..., None], binding.joint))


def lower_du_max(report: BoundsReport, v, kind) -> BoundsReport:
    """R⁺ ← min(R⁺, v), tagging the binding kind where v is the smaller."""
    b = report.bounds
    return report._replace(bounds=b._replace(du_max=jnp.minimum(b.du_max, v)),
                           binding=tag(report.binding, "du_max", v < b.du_max, int(kind), -1))


def resolve_crossed(bounds: Bounds) -> Bounds:
    """Safe behaviour on an empty acceleration interval (S⁻ > S⁺): some row is violated
    whatever the filter does, so it brakes: both sides become min(S⁺, 0) (the smaller bound,
    and never a forced acceleration, which made the motion run away when S⁺ > 0). Velocity
    and jerk pairs are resolved by the filter (midpoint)."""
    crossed = bounds.ddu_min > bounds.ddu_max
    s = jnp.minimum(bounds.ddu_max, 0.0)
    return bounds._replace(ddu_min=jnp.where(crossed, s, bounds.ddu_min),
                           ddu_max=jnp.where(crossed, s, bounds.ddu_max))
