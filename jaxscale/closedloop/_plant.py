"""Plant block: the true robot with saturating actuators, and its sensors.

The plant integrates MJX forward dynamics (``mjx.forward``; smooth Coulomb friction as in
:mod:`jaxscale.dynamics`) with the classical fourth-order Runge–Kutta method, ``substeps``
steps per control period T, the applied torque held constant over the period (zero-order
hold). Actuators saturate: the applied torque is first rate-limited, τ_k ∈ τ_{k−1} + T·[τ̇⁻, τ̇⁺]
(when ``taud`` is given), then clipped to [τ⁻, τ⁺] (when ``tau`` is given).

The sensor returns q (exact) and q̇ with optional white Gaussian noise; q̈ is estimated by
a first-order low-pass filter of the measured q̇ (cut-off ``cutoff_hz``) followed by a
backward difference, as in the paper's §V.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..bounds import Limit
from ..dynamics import Robot

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class Plant:
    """The true robot and its actuator limits (a pytree; ``substeps`` is static)."""

    robot: Robot
    tau: Limit | None = None
    taud: Limit | None = None
    substeps: int = 2


jax.tree_util.register_dataclass(Plant, data_fields=["robot", "tau", "taud"], meta_fields=["substeps"])


class PlantState(NamedTuple):
    """The plant's joint position and velocity and the torque it applied over the last period."""

    q: Array
    dq: Array
    tau: Array  # torque applied over the last period (the rate limiter's memory)


def plant_init(plant: Plant, q0, dq0=None, tau0=None) -> PlantState:
    """The plant at position q0, velocity dq0 (default 0), last applied torque tau0 (default 0)."""
    q0 = jnp.asarray(q0, float)
    zero = jnp.zeros_like(q0)
    return PlantState(q0, zero if dq0 is None else jnp.asarray(dq0, q0.dtype),
                      zero if tau0 is None else jnp.asarray(tau0, q0.dtype))


def saturate(plant: Plant, tau_prev, tau_cmd, dt) -> Array:
    """Applied torque: rate-limited from ``tau_prev`` (if ``taud``), then clipped (if ``tau``)."""
    tau = tau_cmd
    if plant.taud is not None:
        tau = jnp.clip(tau, tau_prev + dt * plant.taud.lo, tau_prev + dt * plant.taud.hi)
    if plant.tau is not None:
        tau = jnp.clip(tau, plant.tau.lo, plant.tau.hi)
    return tau


def plant_step(plant: Plant, state: PlantState, tau_cmd, dt) -> tuple[PlantState, Array]:
    """Apply ``tau_cmd`` (after saturation) over one control period; returns (state, applied τ)."""
    tau = saturate(plant, state.tau, tau_cmd, dt)
    h = dt / plant.substeps

    def f(x):
        q, dq = x
        return dq, plant.robot.forward_dynamics(q, dq, tau)

    def rk4(x, _):
        k1 = f(x)
        k2 = f(jax.tree.map(lambda a, b: a + 0.5 * h * b, x, k1))
        k3 = f(jax.tree.map(lambda a, b: a + 0.5 * h * b, x, k2))
        k4 = f(jax.tree.map(lambda a, b: a + h * b, x, k3))
        return jax.tree.map(lambda a, b1, b2, b3, b4: a + h / 6.0 * (b1 + 2 * b2 + 2 * b3 + b4),
                            x, k1, k2, k3, k4), None

    (q, dq), _ = jax.lax.scan(rk4, (state.q, state.dq), None, length=plant.substeps)
    return PlantState(q, dq, tau), tau


@dataclasses.dataclass(frozen=True)
class Sensor:
    """Velocity noise (standard deviation per joint) and the q̈ estimator's low-pass cut-off."""

    noise_std: Array | float = 0.0
    cutoff_hz: Array | float = 50.0


jax.tree_util.register_dataclass(Sensor, data_fields=["noise_std", "cutoff_hz"], meta_fields=[])


class SensorState(NamedTuple):
    """The sensor's memory: the low-pass filtered measured q̇ and the noise key."""

    dq_filtered: Array  # low-pass filtered measured q̇
    key: Array  # PRNG key of the velocity noise


def sensor_init(q0, key=None) -> SensorState:
    """The sensor's state at rest at q0; ``key``: PRNG key of the velocity noise (default PRNGKey(0))."""
    key = jax.random.PRNGKey(0) if key is None else key
    return SensorState(jnp.zeros_like(jnp.asarray(q0, float)), key)


def measure(sensor: Sensor, state: SensorState, q, dq, dt) -> tuple[SensorState, tuple[Array, Array, Array]]:
    """(q, q̇ + noise, q̈ estimate): low-pass filter of the measured q̇, then backward difference."""
    key, sub = jax.random.split(state.key)
    dq_m = dq + sensor.noise_std * jax.random.normal(sub, dq.shape, dq.dtype)
    alpha = 1.0 - jnp.exp(-2.0 * jnp.pi * sensor.cutoff_hz * dt)
    y = state.dq_filtered + alpha * (dq_m - state.dq_filtered)
    ddq = (y - state.dq_filtered) / dt
    return SensorState(y, key), (q, dq_m, ddq)
