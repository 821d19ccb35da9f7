"""The online scaler (paper Fig. 2): bounds estimator → filter → path generator, one control
period per :func:`scaler_step`; :func:`scale` scans it over a horizon, :func:`scale_to_end`
until the path end."""

from ._online import CompiledStep, GuaranteeWarning, compile_step
from ._scaler import (
    Guard,
    Sample,
    Scaler,
    ScalerState,
    Torques,
    Trajectory,
    advance_clock,
    planned_step,
    scale,
    scale_to_end,
    scaler_init,
    scaler_step,
    tied_state,
    with_estimator,
    with_plan,
    without_plan,
)
from ._validate import check_scaler

__all__ = [
    "CompiledStep",
    "GuaranteeWarning",
    "Guard",
    "Sample",
    "Scaler",
    "ScalerState",
    "Torques",
    "Trajectory",
    "advance_clock",
    "check_scaler",
    "compile_step",
    "planned_step",
    "scale",
    "scale_to_end",
    "scaler_init",
    "scaler_step",
    "tied_state",
    "with_estimator",
    "with_plan",
    "without_plan",
]
