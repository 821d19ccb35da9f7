"""Predictive jerk-level rows: the rows at the end of the period, t_{k+1}, and at each end
with the other end's f''' (a spline knot inside the period)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..path import PathDerivatives
from ._at_speed import jerk_rows_at
from ._config import Config
from ._rows import Kind, Rows


def end_rows(scaler: Config, d, v, ddu, st, T):
    """Jerk-level rows at the end of the period, t_{k+1}, where ü_{k+1} = ü + T·u⃛ (T = 0: at t_k).

    The jerk u⃛ is held over the period while u, u̇, ü move; the joint jerk and the torque
    rate at its end differ from their values at t_k by O(T·u⃛), and by a jump where f'''
    jumps (a spline knot). These rows, at the predicted (u_{k+1}, u̇_{k+1}) with u⃛ = 0 and
    exact in ü_{k+1}, bound them there too (closed form, :func:`jerk_rows_at`)."""
    rows, betas = jerk_rows_at(scaler, d, v, st)
    a = ddu[..., None]
    return [r._replace(c=r.c + T * bt, d=r.d + bt * a) for r, bt in zip(rows[1:], betas[1:], strict=True)]


def with_f3_of(d: PathDerivatives, other: PathDerivatives) -> PathDerivatives:
    """d with the third derivative (f''', and the tool's g3) of ``other``."""
    tool = d.tool if d.tool is None else d.tool._replace(g3=other.tool.g3)
    return d._replace(f3=other.f3, tool=tool)


def crossed_rows(scaler: Config, d, d_p, du, du_p, ddu, terms, T):
    """Jerk-level rows at each end of the period with the other end's f''' (and g3).

    A C² path's f''' may jump inside the period (a cubic spline's knot): the joint jerk
    f'·u⃛ + 3f''u̇ü + f'''u̇³ and the torque rate then follow one expression before the jump
    and another after it, and the rows at t_k (this end's f''') and at t_{k+1} (that end's)
    check each expression at one end only, and the motion inside the period can go over
    while both end rows hold. Each expression is linear in t to
    O(T²) over the period, so checking both at both ends bounds it throughout. Off the jumps
    the other end's f''' differs by O(u̇T·f⁗): the rows nearly repeat the end rows.

    The torque-rate rows (model-based mode only, ``terms`` = (torque terms at t_k, speed
    terms at t_{k+1}), as ``end_rows``): f''' enters τ̇ only through M(q)·f'''·u̇³ (in b2 at
    t_k, in the speed terms' db at t_{k+1}), so each end's row is its own row plus
    M(q)·Δf'''·u̇³ — one product M(q)·x per end, both in one batched pass.
    """
    d_back, d_fwd = with_f3_of(d, d_p), with_f3_of(d_p, d)
    # at t_k: the end rows of a period of length 0 (the state (u̇, ü) itself)
    back = end_rows(scaler, d_back, du, ddu, None, 0.0)
    taud = scaler.estimator.limits.taud
    if terms is None or terms[1] is None or terms[1].db is None or taud is None:
        return back + end_rows(scaler, d_fwd, du_p, ddu, None, T)
    tt, st = terms
    delta = d_p.f3 - d.f3
    m_x = jax.vmap(scaler.estimator.robot.mass_times)(jnp.stack([d.f, d_p.f]), jnp.stack([delta, -delta]))
    back_rate = Rows(Kind.TORQUE_RATE, tt.a1, tt.b2 + m_x[0] * du[..., None] ** 3, taud.lo, taud.hi)
    # jerk_rows_at puts the torque-rate row last
    *fwd, fwd_rate = end_rows(scaler, d_fwd, du_p, ddu, st._replace(db=st.db + m_x[1]), T)
    return back + fwd + [back_rate, fwd_rate]
