"""The bounds estimator's configuration: :class:`BoundsEstimator` with its :class:`Lookahead`.

Both are pytrees (arrays are leaves, the integers that set shapes are static), so that a
study can ``vmap`` or differentiate over limits, ψ, margins and the look-ahead's safety.
Neither holds anything derived from the others: the path's plan, which is, is built from
the scaler by :func:`~jaxscale.bounds.build_plan` and kept in the scaler's state
(:class:`LookaheadState`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import jax
import numpy as np

from ._limits import JointLimits, PathLimits, ToolLimits

Array = jax.Array

# The stages' configuration: a :class:`jaxscale.Scaler` (path, control period T and its
# ``estimator``). A type alias, so that this package does not import the scaler built on it.
Config = Any


@dataclasses.dataclass(frozen=True)
class Lookahead:
    """The velocity look-ahead: R⁺ lowered to the largest speed from which the filter can
    still brake, with its jerk, to every velocity bound within a horizon ahead
    (docs/theory/bounds.md).

    Attributes:
      points: preview points N (static; 0: no look-ahead, the paper's estimator alone).
      horizon: preview length τ in seconds at the speed v_h = max(u̇, the peak speed of the
        ramp ü → 0); the points lie at u + s₀ + v_h·τ·(i/N)², i = 0…N (s₀: the ramp's length).
      safety: factor ∈ (0, 1] on the braking jerk and acceleration the look-ahead counts on.
      curve_points: points n of the path's plan (static; 0: none): R⁺ sampled once along the
        whole path on n − 1 braking cells (:func:`~jaxscale.bounds.build_plan`); the
        look-ahead then brakes to every cell in its horizon, not only to its preview points,
        and reads R⁺ and the speed terms at its points from the plan instead of searching
        and evaluating the dynamics there. Needs ``points`` > 0.
      refine: samples of R⁺ per braking cell of the plan (static): a cell's target is the
        least of its samples, so that dips narrower than a cell are kept.
      plan_chunk: samples of the plan evaluated at once while it is built (static; 0: all
        at once, the fastest). The build's working memory is that of this many samples per
        path instead of all (n − 1)·``refine`` + 1: for large batches of paths
        (docs/guide/batches.md#plans). The plan is the same to rounding for every value.
    """

    points: int = 0
    horizon: Array | float = 0.5
    safety: Array | float = 0.8
    curve_points: int = 0
    refine: int = 8
    plan_chunk: int = 0


jax.tree_util.register_dataclass(Lookahead, data_fields=["horizon", "safety"],
                                 meta_fields=["points", "curve_points", "refine", "plan_chunk"])


@dataclasses.dataclass(frozen=True)
class BoundsEstimator:
    """The bounds estimator (paper Fig. 2): which limits give rows, and the options of each
    stage (rows → jerk authority → feasibility → look-ahead, :func:`~jaxscale.bounds.estimate_bounds`).

    Attributes:
      limits: joint limits (velocity, acceleration, jerk, torque, torque rate).
      path_limits: user limits on u̇, ü, u⃛.
      psi: global factor ψ ∈ (0, 1] on the joint, path and tool velocity limits (thesis ch. 2).
      robot: dynamics model for the torque rows (``None``: kinematic rows only).
      predictive: evaluate the velocity and acceleration rows at the predicted next state
        (u_{k+1}, u̇_{k+1}), the state these bounds actually constrain, instead of at the
        current one (the paper's choice); static. Removes the O(T) lag between bound and limit.
      feasibility_margin: κ ∈ [0, 1), or a negative value to switch it off. R⁺ is lowered to
        the largest u̇ at which the acceleration interval [S⁻, S⁺] (joint acceleration,
        torque and path rows along the path, and the jerk-margin rows) still contains
        [−κ m, κ m], with m the smaller of −S⁻ and S⁺ at u̇ = 0: the maximum-velocity curve of
        the acceleration rows, with a margin (the thesis' local bound-scaling R̃⁺,
        docs/theory/bounds.md §5). Without it, the f''u̇² and Coriolis terms can make S⁻ > 0
        at high speed: the filter could then only accelerate.
      jerk_margin: κ_j ∈ [0, 1), or negative to switch it off: the fraction of each two-sided
        jerk-level limit (joint jerk, torque rate) kept free at u⃛ = 0, which bounds ü (the
        thesis' thresholds Ũ on the jerk bounds,
        :func:`~jaxscale.bounds._authority.jerk_authority`). Without it, the f'''u̇³ and
        torque-rate terms can make U⁻ > 0: the filter could then not brake.
      tool_limits: limits on the tool's twist, acceleration and jerk (thesis (3.9)–(3.11));
        the path must carry its tool pose (:func:`~jaxscale.ik_path`, :func:`~jaxscale.with_tool`).
      constraints: further constraint sources (:class:`~jaxscale.bounds.Source`, each a
        pytree), after the built-in ones (:func:`~jaxscale.bounds.sources`): a limit type of
        your own.
      lookahead: the velocity look-ahead (:class:`Lookahead`; off by default).
    """

    limits: JointLimits = JointLimits()
    path_limits: PathLimits = PathLimits()
    psi: Array | float = 1.0
    robot: Any = None
    predictive: bool = True
    feasibility_margin: Array | float = 0.1
    jerk_margin: Array | float = 0.2
    tool_limits: ToolLimits | None = None
    constraints: tuple = ()
    lookahead: Lookahead = Lookahead()


jax.tree_util.register_dataclass(
    BoundsEstimator,
    data_fields=["limits", "path_limits", "psi", "robot", "feasibility_margin", "jerk_margin", "tool_limits",
                 "constraints", "lookahead"],
    meta_fields=["predictive"],
)


def check_lookahead(la: Lookahead) -> None:
    """Check the look-ahead's static settings (errors name ``estimator.lookahead.<field>``):
    ``points``, ``curve_points`` and ``plan_chunk`` integers ≥ 0, ``curve_points`` not 1 (a
    plan needs two points), ``refine`` an integer ≥ 1."""
    if not isinstance(la, Lookahead):
        raise TypeError(f"estimator.lookahead: expected a jaxscale.Lookahead, got {type(la).__name__}")
    for field in ("points", "curve_points", "refine", "plan_chunk"):
        v = getattr(la, field)
        if not isinstance(v, int | np.integer) or isinstance(v, bool) or v < (1 if field == "refine" else 0):
            least = "an integer >= 1 (samples per braking cell)" if field == "refine" else "an integer >= 0"
            raise ValueError(f"estimator.lookahead.{field}: expected {least}, got {v!r}")
    if la.curve_points == 1:
        raise ValueError("estimator.lookahead.curve_points: the plan needs at least 2 points (0: none), got 1")


class LookaheadState(NamedTuple):
    """What the look-ahead carries from one step to the next.

    Attributes:
      watch: the u where the ramp's anticipated S⁺ was tightest at the last step
        (``BoundsReport.watch``; +inf: none), read again at this step.
      plan: the path's plan (:class:`~jaxscale.bounds.Plan`) the scaler was started with
        (None: ``Lookahead.curve_points`` is 0). Derived from the scaler's path, limits, ψ
        and model; :func:`~jaxscale.scaler_init` builds it, inside the traced function when
        those are traced.
    """

    watch: Array | float = float("inf")
    plan: Any = None
