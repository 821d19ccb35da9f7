"""Sensor faults of the closed loop and the loop's measurement guard.

Injected faults (:class:`Faults`): the measurement lost (NaN) or frozen at its last value
for some periods, and a bias step on the measured position. The guard (on when a
:class:`~jaxscale.closedloop.ClosedLoop` has ``faults``) rejects a measurement that is not
finite, or that repeats the last one exactly while the set-point moves (frozen). A rejected
period runs on the model: the controller and the torque rows take as the measurement the
last set-point less the tracking error of the last accepted measurement (the feedback held
rather than switched off, which would step the commanded torque), and the scaler's reference
becomes a stop at the current u, so that it brakes within its bounds until measurements come
back; then the time law resumes and the lost time is recovered. When they come back the
feedback steps by the error that built up while blind, which the torque-rate limit need not
allow. A bias is not detectable this way: it enters the controller's feedback, which the
torque rows of controller mode include, so the commanded torque stays within its limits. A
weaker actuator than the model is a :class:`~jaxscale.closedloop.Plant` with lower limits.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

Array = jax.Array

OK, LOST, FROZEN = 0, 1, 2  # the guard's verdict on a period's measurement (Signals.fault)


@dataclasses.dataclass(frozen=True)
class Faults:
    """Faults injected into the measurements, and the guard that detects them (a pytree).

    Attributes:
      drop_start: first period (index k) whose measurement is lost (NaN); −1: none.
      drop_periods: how many periods it stays lost.
      freeze_start: first period whose measurement repeats the last one delivered; −1: none.
      freeze_periods: how many periods it stays frozen.
      bias_start: first period from which ``bias`` is added to the measured q; −1: none.
      bias: the bias on each joint's measured position (rad or m).
    """

    drop_start: Array | int = -1
    drop_periods: Array | int = 0
    freeze_start: Array | int = -1
    freeze_periods: Array | int = 0
    bias_start: Array | int = -1
    bias: Array | float = 0.0


jax.tree_util.register_dataclass(
    Faults, data_fields=["drop_start", "drop_periods", "freeze_start", "freeze_periods", "bias_start", "bias"],
    meta_fields=[])


def _within(k, start, periods):
    return (start >= 0) & (k >= start) & (k < start + periods)


def inject(faults: Faults, k, meas, last):
    """The measurement of period k with the faults applied: ``meas`` and ``last`` (the one
    delivered at k − 1) are (q, q̇, q̈)."""
    q, dq, ddq = meas
    biased = (faults.bias_start >= 0) & (k >= faults.bias_start)
    q = q + jnp.where(biased, jnp.asarray(faults.bias, q.dtype), 0.0)
    frozen = _within(k, faults.freeze_start, faults.freeze_periods)
    out = tuple(jnp.where(frozen, b, a) for a, b in zip((q, dq, ddq), last, strict=True))
    lost = _within(k, faults.drop_start, faults.drop_periods)
    return tuple(jnp.where(lost, jnp.nan, x) for x in out)


def verdict(meas, last, moving) -> Array:
    """The guard's verdict on a measurement: LOST where some value is not finite, FROZEN where
    it repeats ``last`` exactly while the set-point ``moving``, else OK."""
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in meas]))
    same = jnp.all(jnp.stack([jnp.all(a == b) for a, b in zip(meas, last, strict=True)]))
    return jnp.where(~finite, LOST, jnp.where(same & moving, FROZEN, OK)).astype(jnp.int32)
