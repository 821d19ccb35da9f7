"""Checks: input validation at the Python boundary (errors name the argument) and diagnosis
of a run (empty bound intervals, flags that raise under ``checkify``)."""

from ..scaler import check_scaler
from ..timelaw import check_time_law
from ._diagnostics import Event, LoopEvent, check_metrics, check_trajectory, diagnose, diagnose_loop

__all__ = ["Event", "LoopEvent", "check_metrics", "check_scaler", "check_time_law", "check_trajectory", "diagnose",
           "diagnose_loop"]
