"""Rows at a speed v in closed form: the acceleration interval along the path and the
jerk-level rows as affine functions of ü (the quantities the feasibility bound, the jerk
authority and the look-ahead read at speeds other than the current one)."""

from __future__ import annotations

import jax.numpy as jnp

from ._config import Config
from ._levels import At
from ._limits import BIG
from ._rows import Rows, intersect, lower_end, rows_contain, rows_margin, upper_end
from ._sources import gather, jerk_rows_at_speed, model_terms, sources


def jerk_rows_at(scaler: Config, d, v, st):
    """Jerk-level rows at speed v as affine functions of ü, in closed form: (rows with their
    offset at ü = 0, the offsets' slopes β), every source's (path rows lo ≤ u⃛ ≤ hi with
    β = 0 first; joint jerk f'·u⃛ + 3f''v·ü + f'''v³; tool jerk, the same with f' → g1; and,
    model-based with ``st`` holding rate terms, torque rate a1·u⃛ + β(v)·ü + γ(v) last)."""
    return jerk_rows_at_speed(sources(scaler), d, v, st)


def margin_rows(rows, betas, gammas, k):
    """Jerk-level rows lo ≤ c·u⃛ + β·ü + γ ≤ hi as rows on ü at u⃛ = 0 that keep a fraction
    k of each two-sided limit free: lo + k|lo| ≤ β·ü + γ ≤ hi − k|hi| (one-sided: no row)."""
    out = []
    for r, beta, gamma in zip(rows, betas, gammas, strict=True):
        lo, hi = jnp.broadcast_to(r.lo, gamma.shape), jnp.broadcast_to(r.hi, gamma.shape)
        two_sided = (lo < 0) & (hi > 0) & (jnp.abs(lo) < BIG) & (hi < BIG)
        lo_m = jnp.where(two_sided, lo + k * jnp.abs(lo), -jnp.inf)
        hi_m = jnp.where(two_sided, hi - k * jnp.abs(hi), jnp.inf)
        out.append(Rows(r.kind, beta, gamma, lo_m, hi_m))
    return out


def authority_rows(scaler: Config, d, v, st):
    """The rows of :func:`jerk_authority` at speed v (closed form, :func:`jerk_rows_at`)."""
    rows, betas = jerk_rows_at(scaler, d, v, st)
    k = jnp.maximum(scaler.estimator.jerk_margin, 0.0)
    margin = margin_rows(rows[1:], betas[1:], [r.d for r in rows[1:]], k)
    off = scaler.estimator.jerk_margin < 0
    return [r._replace(lo=jnp.where(off, -jnp.inf, r.lo), hi=jnp.where(off, jnp.inf, r.hi)) for r in margin]


def acc_rows(scaler: Config, d, v, st):
    """The rows of the acceleration interval along the path at speed v (model-based):
    joint acceleration, path and torque rows, and the jerk-margin rows."""
    zero = jnp.zeros_like(v)
    rows = gather(sources(scaler), At(d, v, zero, model_terms(scaler, d, v, zero, st, rate=False))).acc
    return rows + authority_rows(scaler, d, v, st)


def acc_interval(scaler: Config, d, v, st):
    """Acceleration interval along the path at speed v (model-based, :func:`acc_rows`)."""
    return intersect(acc_rows(scaler, d, v, st))


def acc_lower(scaler: Config, d, v, st):
    """S⁻ at speed v alone: the lower end of :func:`acc_interval` (:func:`~jaxscale.bounds._rows.lower_end`)."""
    return lower_end(acc_rows(scaler, d, v, st))


def acc_upper(scaler: Config, d, v, st):
    """S⁺ at speed v alone, with the joint whose row sets it: (hi, joint_hi) of :func:`acc_interval`
    (:func:`~jaxscale.bounds._rows.upper_end`)."""
    return upper_end(acc_rows(scaler, d, v, st))


def acc_margin(scaler: Config, d, v, st):
    """The half-width of the largest [−m, m] the acceleration interval at speed v holds:
    min(−S⁻, S⁺) of :func:`acc_interval` (:func:`~jaxscale.bounds.rows_margin`)."""
    return rows_margin(acc_rows(scaler, d, v, st))


def acc_holds(scaler: Config, d, v, st, m):
    """Whether the acceleration interval at speed v (:func:`acc_interval`) holds [−m, m], m ≥ 0:
    the feasibility test, row by row (:func:`~jaxscale.bounds.rows_contain`)."""
    return rows_contain(acc_rows(scaler, d, v, st), m)
