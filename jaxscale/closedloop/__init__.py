"""Closed loop (paper Fig. 2): scaler → path generator → controller → plant → sensor, one
``lax.scan`` over control periods (:func:`simulate`)."""

from ._controller import Controller
from ._faults import Faults
from ._plant import Plant, PlantState, Sensor, SensorState, measure, plant_init, plant_step, saturate, sensor_init
from ._simulate import ClosedLoop, Metrics, Signals, distance_to_curve, simulate

__all__ = [
    "ClosedLoop",
    "Controller",
    "Faults",
    "Metrics",
    "Plant",
    "PlantState",
    "Sensor",
    "SensorState",
    "Signals",
    "distance_to_curve",
    "measure",
    "plant_init",
    "plant_step",
    "saturate",
    "sensor_init",
    "simulate",
]
