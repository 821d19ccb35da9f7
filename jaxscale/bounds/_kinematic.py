"""Kinematic constraint sources: the path's own limits on u̇, ü, u⃛, the joint velocity,
acceleration and jerk limits and the tool-frame limits, as rows of the three levels."""

from __future__ import annotations

import jax.numpy as jnp

from ._config import Config
from ._limits import JointLimits, PathLimits, ToolLimits, scaled
from ._rows import Kind, Rows


def kinematic_rows(f1, f2, f3, du, ddu, limits: JointLimits, path_limits: PathLimits):
    """Rows of joint velocity, acceleration, jerk and user limits (FORMULATION §2 table).

    Returns three lists of :class:`Rows`: for x = u̇, x = ü, x = u⃛.
    """
    one = jnp.ones(f1.shape[:-1] + (1,), f1.dtype)
    zero = jnp.zeros_like(one)
    pl = path_limits

    def path_row(lim):
        return Rows(Kind.PATH, one, zero, jnp.asarray(lim.lo)[..., None], jnp.asarray(lim.hi)[..., None])

    vel, acc, jerk = chain_rule_rows(f1, f2, f3, du, ddu, (limits.qd, limits.qdd, limits.qddd),
                                      (Kind.VELOCITY, Kind.ACCELERATION, Kind.JERK))
    return [path_row(pl.du)] + vel, [path_row(pl.ddu)] + acc, [path_row(pl.dddu)] + jerk


def chain_rule_rows(f1, f2, f3, du, ddu, lims, kinds):
    """Rows of a quantity x(u) at the three levels: ẋ = f1·u̇, ẍ = f2·u̇² + f1·ü,
    x⃛ = f3·u̇³ + 3f2·u̇ü + f1·u⃛ (FORMULATION §2 table), one (possibly None) limit and kind per
    level; a None limit gives no row."""
    du_, ddu_ = du[..., None], ddu[..., None]
    offsets = (jnp.zeros_like(f1), f2 * du_**2, f3 * du_**3 + 3.0 * f2 * du_ * ddu_)
    return tuple([] if lim is None else [Rows(kind, f1, d, lim.lo, lim.hi)]
                 for lim, d, kind in zip(lims, offsets, kinds, strict=True))


def tool_rows(g1, g2, g3, du, ddu, limits: ToolLimits):
    """Tool rows of the three levels (thesis (3.9)–(3.11)), from the tool path's derivatives
    g1…g3 (:class:`~jaxscale.ToolDerivatives`): twist g1·u̇, acceleration g2·u̇² + g1·ü,
    jerk g3·u̇³ + 3g2·u̇ü + g1·u⃛ — the joint rows' form with f' → g1."""
    return chain_rule_rows(g1, g2, g3, du, ddu, (limits.v, limits.a, limits.j), (Kind.TOOL,) * 3)


def kinematic_levels(scaler: Config, d, du, ddu):
    """(ψ-scaled joint limits, kinematic rows of the three levels) at d and (u̇, ü)."""
    limits = scaler.limits._replace(qd=scaled(scaler.limits.qd, scaler.psi))
    pl = scaler.path_limits._replace(du=scaled(scaler.path_limits.du, scaler.psi))
    vel, acc, jerk = kinematic_rows(d.f1, d.f2, d.f3, du, ddu, limits, pl)
    if scaler.tool_limits is not None:
        tl = scaler.tool_limits._replace(v=scaled(scaler.tool_limits.v, scaler.psi))
        t = d.tool
        tv, ta, tj = tool_rows(t.g1, t.g2, t.g3, du, ddu, tl)
        vel, acc, jerk = vel + tv, acc + ta, jerk + tj
    return limits, vel, acc, jerk
