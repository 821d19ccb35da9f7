"""Bounds estimator (paper Fig. 2): limits → bounds R±, S±, U± on u̇, ü, u⃛.

Every limit is a group of :class:`Rows` ``lo ≤ c·x + d ≤ hi`` on the scalar of its level;
the bounds are the intersection of each level's rows, with the binding row reported
(:class:`Binding`). The constraint sources (one module each): the path's own limits, the
joints' velocity, acceleration and jerk (``_kinematic``), the tool frame (``_kinematic``),
torque and torque rate (``_torque``). The estimator (``_estimator``) is a chain of stages,
each ``report = stage(...)``: the rows at the current and the predicted state
(``_predictive``), jerk authority (``_authority``), the feasibility bound
(``_feasibility``) and the velocity look-ahead (``_lookahead``, with ``_braking`` and the
velocity curve of ``_curve``).
"""

from ._curve import with_velocity_curve
from ._estimator import Estimate, estimate_bounds
from ._kinematic import kinematic_rows, tool_rows
from ._limits import BIG, JointLimits, Limit, PathLimits, ToolLimits, limit
from ._rows import (
    Binding,
    Bounds,
    BoundsReport,
    Interval,
    Kind,
    Rows,
    intersect,
    report_of,
    resolve_crossed,
    row_interval,
)
from ._torque import SpeedTerms, TorqueTerms, rate_at_speed, speed_terms, torque_at_speed, torque_terms

__all__ = [
    "BIG",
    "Binding",
    "Bounds",
    "BoundsReport",
    "Estimate",
    "Interval",
    "JointLimits",
    "Kind",
    "Limit",
    "PathLimits",
    "Rows",
    "SpeedTerms",
    "ToolLimits",
    "TorqueTerms",
    "estimate_bounds",
    "intersect",
    "kinematic_rows",
    "limit",
    "rate_at_speed",
    "report_of",
    "resolve_crossed",
    "row_interval",
    "speed_terms",
    "tool_rows",
    "torque_at_speed",
    "torque_terms",
    "with_velocity_curve",
]
