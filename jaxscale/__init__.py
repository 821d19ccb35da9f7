"""jaxscale: online trajectory scaling for robot manipulators, in JAX.

Block diagram (paper Fig. 2): time-law generator → bounds estimator → scaling filter →
path generator → controller → plant. One private module per block; this is the flat
public API.
"""

from ._adaptation import CycleCheck, PsiAdaptation, adapt_psi, check_cycle, is_clean
from ._bounds import (
    BIG,
    Binding,
    BoundsReport,
    JointLimits,
    Kind,
    Limit,
    PathLimits,
    Rows,
    ToolLimits,
    limit,
    row_interval,
)
from ._controller import Controller, rp_gains
from ._diagnostics import Event, check_metrics, check_trajectory, diagnose
from ._filter import Bounds, FilterState, Reference, filter_init, filter_step
from ._kinematics import Chain, forward_kinematics, kinematic_chain
from ._montecarlo import Draws, Study, draw, load_study, run_sample, run_study, sample_closed_loop, write_study
from ._path import (
    Path,
    PathDerivatives,
    ToolDerivatives,
    path_derivatives,
    rp_ellipse,
    spline_path,
    stack_paths,
    thesis_path2,
    thesis_path3,
)
from ._plant import Plant, PlantState, Sensor, SensorState, measure, plant_init, plant_step, saturate, sensor_init
from ._robot import (
    BUILTIN_MODELS,
    Measurement,
    Robot,
    TorqueTerms,
    load_robot,
    mj_model,
    model_path,
    panda_limits,
    perturb_robot,
)
from ._scaler import (
    Sample,
    Scaler,
    ScalerState,
    Torques,
    Trajectory,
    compile_step,
    estimate_bounds,
    reference_at,
    scale,
    scaler_init,
    scaler_step,
    with_velocity_curve,
)
from ._scenarios import PAPER_ERRORS, SCENARIOS, paper_scenario, rp_limits
from ._sharding import batch_axes, batch_mesh, replicate, scale_batch, shard_batch, sharded_vmap, simulate_batch
from ._simulate import ClosedLoop, Metrics, Signals, distance_to_curve, simulate
from ._timelaw import (
    TimeLaw,
    constant_speed,
    double_s,
    evaluate_time_law,
    paper_time_law,
    piecewise_polynomial,
    stack_time_laws,
)
from ._tool import ToolPath, ik_path, sampled_tool_motion, tool_circle, tool_line, with_tool
from ._tuning import Weights as TuningWeights
from ._tuning import apply_params as apply_tuning_params
from ._tuning import initial_params as tuning_initial_params
from ._tuning import objective as tuning_objective
from ._tuning import objective_value_and_grad as tuning_value_and_grad
from ._tuning import tune, value_and_grad_fwd
from ._validate import check_scaler, check_time_law

__version__ = "0.1.0"
