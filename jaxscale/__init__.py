"""jaxscale: online trajectory scaling for robot manipulators, in JAX.

Block diagram (paper Fig. 2), one subpackage per block: time law (:mod:`jaxscale.timelaw`)
→ bounds estimator (:mod:`jaxscale.bounds`) → scaling filter (:mod:`jaxscale.filter`) →
path generator (:mod:`jaxscale.path`) → controller → plant (:mod:`jaxscale.closedloop`),
with the robot's dynamics in :mod:`jaxscale.dynamics` and the online scaler, which chains
estimator, filter and path generator for one control period, in :mod:`jaxscale.scaler`.
Around them: :mod:`jaxscale.checks` (validation, diagnosis), :mod:`jaxscale.paper` (the
source documents' scenarios and the demo), :mod:`jaxscale.studies` (Monte-Carlo, tuning,
ψ adaptation, sharded batches); :mod:`jaxscale.testing` (the randomised property suite) and
:mod:`jaxscale.cli` are imported on their own.

The common path is flat (``js.Scaler``, ``js.scale``, ``js.limit``, ...); the rest lives in
the namespaces (``js.paper.rp_ellipse``, ``js.studies.tune``, ``js.bounds.Rows``, ...).
"""

from . import bounds, checks, closedloop, dynamics, filter, paper, path, scaler, studies, timelaw
from .bounds import (
    Binding,
    Bounds,
    BoundsEstimator,
    BoundsReport,
    JointLimits,
    Kind,
    Limit,
    Lookahead,
    PathLimits,
    ToolLimits,
    estimate_bounds,
    limit,
    model_limits,
)
from .checks import Event, check_metrics, check_scaler, check_time_law, check_trajectory, diagnose
from .closedloop import ClosedLoop, Controller, Metrics, Plant, Sensor, Signals, simulate
from .dynamics import Measurement, Robot, load_robot, mj_model, model_path, perturb_robot
from .filter import FilterState, filter_init, filter_step
from .path import (
    Path,
    PathDerivatives,
    ToolPath,
    ik_path,
    path_derivatives,
    spline_path,
    stack_paths,
    tool_circle,
    tool_line,
    with_tool,
)
from .scaler import (
    Sample,
    Scaler,
    ScalerState,
    Torques,
    Trajectory,
    compile_step,
    scale,
    scale_to_end,
    scaler_init,
    scaler_step,
)
from .studies import batch_axes, scale_batch, simulate_batch
from .timelaw import (
    Reference,
    TimeLaw,
    constant_speed,
    double_s,
    evaluate_time_law,
    piecewise_polynomial,
    reference_at,
    stack_time_laws,
)

__version__ = "0.1.0"

__all__ = [
    # namespaces
    "bounds",
    "checks",
    "closedloop",
    "dynamics",
    "filter",
    "paper",
    "path",
    "scaler",
    "studies",
    "timelaw",
    # time law
    "Reference",
    "TimeLaw",
    "constant_speed",
    "double_s",
    "evaluate_time_law",
    "piecewise_polynomial",
    "reference_at",
    "stack_time_laws",
    # path
    "Path",
    "PathDerivatives",
    "ToolPath",
    "ik_path",
    "path_derivatives",
    "spline_path",
    "stack_paths",
    "tool_circle",
    "tool_line",
    "with_tool",
    # dynamics
    "Measurement",
    "Robot",
    "load_robot",
    "mj_model",
    "model_path",
    "perturb_robot",
    # bounds estimator
    "Binding",
    "Bounds",
    "BoundsEstimator",
    "BoundsReport",
    "JointLimits",
    "Kind",
    "Limit",
    "Lookahead",
    "PathLimits",
    "ToolLimits",
    "estimate_bounds",
    "limit",
    "model_limits",
    # filter
    "FilterState",
    "filter_init",
    "filter_step",
    # scaler
    "Sample",
    "Scaler",
    "ScalerState",
    "Torques",
    "Trajectory",
    "compile_step",
    "scale",
    "scale_to_end",
    "scaler_init",
    "scaler_step",
    # closed loop
    "ClosedLoop",
    "Controller",
    "Metrics",
    "Plant",
    "Sensor",
    "Signals",
    "simulate",
    # checks
    "Event",
    "check_metrics",
    "check_scaler",
    "check_time_law",
    "check_trajectory",
    "diagnose",
    # batches
    "batch_axes",
    "scale_batch",
    "simulate_batch",
]
