"""Checks: input validation at the Python boundary (errors name the argument) and diagnosis
of a run (empty bound intervals, flags that raise under ``checkify``)."""

from ..scaler import check_scaler
from ..timelaw import check_time_law
from ._diagnostics import Event, check_metrics, check_trajectory, diagnose

__all__ = ["Event", "check_metrics", "check_scaler", "check_time_law", "check_trajectory", "diagnose"]
