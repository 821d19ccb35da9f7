"""Constraint source: tool-frame limits on twist, acceleration and jerk (thesis (3.9)–(3.11)),
the joint rows' form with f' → g1, the tool path's derivatives (:class:`~jaxscale.path.ToolDerivatives`)."""

from __future__ import annotations

from ._joint import chain_rule_rows
from ._levels import At, Levels
from ._limits import ToolLimits
from ._rows import Kind, Rows


def tool_rows(g1, g2, g3, du, ddu, limits: ToolLimits):
    """Tool rows of the three levels: twist g1·u̇, acceleration g2·u̇² + g1·ü, jerk
    g3·u̇³ + 3g2·u̇ü + g1·u⃛ (thesis (3.9)–(3.11)). Returns three lists of :class:`Rows`."""
    return chain_rule_rows(g1, g2, g3, du, ddu, (limits.v, limits.a, limits.j), (Kind.TOOL,) * 3)


class ToolSource:
    """The tool's twist, acceleration and jerk rows; the path must carry its tool pose."""

    needs_terms = False
    needs_rate = False

    def __init__(self, limits: ToolLimits):
        self.limits = limits

    def rows(self, at: At) -> Levels:
        t = at.d.tool
        return Levels(*tool_rows(t.g1, t.g2, t.g3, at.du, at.ddu, self.limits))

    def jerk_rows_at_speed(self, d, v, st):
        lim = self.limits.j
        if lim is None:
            return []
        t, v_ = d.tool, v[..., None]
        return [(Rows(Kind.TOOL, t.g1, t.g3 * v_**3, lim.lo, lim.hi), 3.0 * t.g2 * v_)]
