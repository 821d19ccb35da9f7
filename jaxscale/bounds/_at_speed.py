"""Rows at a speed v in closed form: the acceleration interval along the path and the
jerk-level rows as affine functions of ü (the quantities the feasibility bound, the jerk
authority and the look-ahead read at speeds other than the current one)."""

from __future__ import annotations

import jax.numpy as jnp

from ._config import Config
from ._kinematic import kinematic_levels
from ._limits import BIG
from ._rows import Kind, Rows, intersect
from ._torque import rate_at_speed, torque_rows


def jerk_rows_at(scaler: Config, d, v, st):
    """Jerk-level rows at speed v as affine functions of ü, in closed form: (rows with their
    offset at ü = 0, the offsets' slopes β). Path rows lo ≤ u⃛ ≤ hi (β = 0), joint jerk
    f'·u⃛ + 3f''v·ü + f'''v³, tool jerk (the same with f' → g1), and (model-based, ``st``
    with rate terms) torque rate
    a1·u⃛ + β(v)·ü + γ(v) (:func:`~jaxscale.bounds.rate_at_speed`)."""
    lim, pl = scaler.limits, scaler.path_limits
    v_ = v[..., None]
    one = jnp.ones_like(v_)
    rows = [Rows(Kind.PATH, one, 0.0 * one, jnp.asarray(pl.dddu.lo)[..., None],
                         jnp.asarray(pl.dddu.hi)[..., None])]
    betas = [0.0 * one]
    if lim.qddd is not None:
        rows.append(Rows(Kind.JERK, d.f1, d.f3 * v_**3, lim.qddd.lo, lim.qddd.hi))
        betas.append(3.0 * d.f2 * v_)
    tl = scaler.tool_limits
    if tl is not None and tl.j is not None:
        t = d.tool
        rows.append(Rows(Kind.TOOL, t.g1, t.g3 * v_**3, tl.j.lo, tl.j.hi))
        betas.append(3.0 * t.g2 * v_)
    if st is not None and st.da1 is not None and lim.taud is not None:
        beta, gamma = rate_at_speed(scaler.robot, st, d, v)
        rows.append(Rows(Kind.TORQUE_RATE, st.a1, gamma, lim.taud.lo, lim.taud.hi))
        betas.append(beta)
    return rows, betas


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
    k = jnp.maximum(scaler.jerk_margin, 0.0)
    margin = margin_rows(rows[1:], betas[1:], [r.d for r in rows[1:]], k)
    off = scaler.jerk_margin < 0
    return [r._replace(lo=jnp.where(off, -jnp.inf, r.lo), hi=jnp.where(off, jnp.inf, r.hi)) for r in margin]


def acc_interval(scaler: Config, d, v, st):
    """Acceleration interval along the path at speed v (model-based), for the feasibility test:
    joint acceleration, path and torque rows, and the jerk-margin rows."""
    _, _, acc, _ = kinematic_levels(scaler, d, v, jnp.zeros_like(v))
    return intersect(acc + torque_rows(scaler, d, v, st) + authority_rows(scaler, d, v, st))
