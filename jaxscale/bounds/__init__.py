"""Bounds estimator (paper Fig. 2): limits → bounds R±, S±, U± on u̇, ü, u⃛.

Every limit is a group of :class:`Rows` ``lo ≤ c·x + d ≤ hi`` on the scalar of its level;
the bounds are the intersection of each level's rows, with the binding row reported
(:class:`Binding`). The rows come from the constraint sources (:class:`Source`, one module
each): the path's own limits (``_path_limits``), the joints' velocity, acceleration and jerk
(``_joint``), the tool frame (``_tool``), torque (``_torque``) and torque rate
(``_torque_rate``), and the opt-in joint power (``_joint_power``); :func:`sources` lists a
configuration's. The estimator's configuration is :class:`BoundsEstimator` with its
:class:`Lookahead` (``_config``); :func:`estimate_bounds` (``_estimator``) is a chain of
stages: the rows at the current and the predicted state (``_predictive``), then jerk
authority (``_authority``), the feasibility bound (``_feasibility``) and the velocity
look-ahead (``_lookahead``, with ``_braking`` and the path's plan of ``_curve``,
:func:`build_plan`); ``_at_speed`` holds the rows at a speed v in closed form that the
last three read.
"""

from ._config import BoundsEstimator, Lookahead, LookaheadState, check_lookahead
from ._curve import Plan, TermTable, build_plan, check_plan
from ._estimator import Estimate, estimate_bounds
from ._joint import JointSource, kinematic_rows
from ._joint_power import JointPowerSource
from ._levels import At, Levels
from ._limits import BIG, JointLimits, Limit, PathLimits, ToolLimits, limit
from ._model_limits import ModelLimits, model_limits
from ._path_limits import PathSource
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
    rows_contain,
    rows_margin,
)
from ._sources import Source, sources
from ._tool import ToolSource, tool_rows
from ._torque import (
    SpeedTerms,
    TorqueSource,
    TorqueTerms,
    friction_band,
    rate_at_speed,
    speed_terms,
    torque_at_speed,
    torque_terms,
)
from ._torque_rate import TorqueRateSource

__all__ = [
    "BIG",
    "At",
    "Binding",
    "BoundsEstimator",
    "Bounds",
    "BoundsReport",
    "Estimate",
    "Interval",
    "JointLimits",
    "JointPowerSource",
    "JointSource",
    "Kind",
    "Levels",
    "Limit",
    "Lookahead",
    "LookaheadState",
    "ModelLimits",
    "PathLimits",
    "PathSource",
    "Plan",
    "Rows",
    "Source",
    "SpeedTerms",
    "TermTable",
    "ToolLimits",
    "ToolSource",
    "TorqueRateSource",
    "TorqueSource",
    "TorqueTerms",
    "build_plan",
    "check_lookahead",
    "check_plan",
    "estimate_bounds",
    "friction_band",
    "intersect",
    "kinematic_rows",
    "limit",
    "model_limits",
    "rate_at_speed",
    "report_of",
    "resolve_crossed",
    "row_interval",
    "rows_contain",
    "rows_margin",
    "sources",
    "speed_terms",
    "tool_rows",
    "torque_at_speed",
    "torque_terms",
]
