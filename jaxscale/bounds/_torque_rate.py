"""Constraint source: torque-rate limits τ̇⁻ ≤ a1·u⃛ + b2 ≤ τ̇⁺ (paper (31)); at a speed v in
closed form τ̇ = a1·u⃛ + β(v)·ü + γ(v) (:func:`~jaxscale.bounds.rate_at_speed`)."""

from __future__ import annotations

from ._levels import At, Levels
from ._limits import Limit
from ._rows import Kind, Rows
from ._torque import rate_at_speed


class TorqueRateSource:
    """Torque-rate rows, from the torque terms' rate b2 an :class:`At` carries (none where it
    carries no rate)."""

    needs_terms = True
    needs_rate = True

    def __init__(self, robot, limit: Limit):
        self.robot, self.limit = robot, limit

    def rows(self, at: At) -> Levels:
        if at.terms is None or not at.rate:
            return Levels([], [], [])
        t, lim = at.terms, self.limit
        return Levels([], [], [Rows(Kind.TORQUE_RATE, t.a1, t.b2, lim.lo, lim.hi)])

    def jerk_rows_at_speed(self, d, v, st):
        if st is None or st.da1 is None:
            return []
        beta, gamma = rate_at_speed(self.robot, st, d, v)
        return [(Rows(Kind.TORQUE_RATE, st.a1, gamma, self.limit.lo, self.limit.hi), beta)]
