"""The paper's §V scenarios on the RP manipulator (docs/theory/formulation.md §6), one call each.

Control period T = 1 ms; the plant is integrated by RK4 with 2 sub-steps (0.5 ms).

- ``"direct"`` (a): time law (42) applied directly, no scaling; the plant clips τ.
- ``"gf_only"`` (b): a scaler with torque limits only (no jerk or torque-rate bound, like
  the paper's ref. [17]): torques become bang-bang; the plant clips τ.
- ``"full"`` (c): all five limits, exact model; the plant clips τ and limits τ̇.
- ``"uncertain"`` (d): as (c), but the plant's masses and inertias are 20 % above those of
  the model that the controller and the bounds estimator use, whose viscous friction is
  zero and Coulomb friction 1 instead of 2 (Fig. 7).
- ``"noise"`` (e): as (d), with white noise on the measured velocities (Fig. 8–9).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from ..bounds import BoundsEstimator, JointLimits, Lookahead
from ..closedloop import ClosedLoop, Controller, Plant, Sensor
from ..dynamics import load_robot, perturb_robot
from ..scaler import Scaler
from ..timelaw import TimeLaw, piecewise_polynomial
from ._limits import rp_limits
from ._paths import rp_ellipse

Array = jax.Array

SCENARIOS = ("direct", "gf_only", "full", "uncertain", "noise")
"""The paper's §V scenarios (a)–(e): the time law applied directly, a torque-only scaler, the
full scaler, an uncertain model, velocity noise."""
DT = 1e-3
"""The control period of the scenarios, s (the paper does not state one)."""
N_STEPS = 6000
"""The scenarios' horizon in control periods."""
PLANT_SUBSTEPS = 2
NOISE_STD = 2e-3
"""Standard deviation of the velocity noise of scenario (e), rad/s and m/s."""
CUTOFF_HZ = 50.0
"""Cut-off of the low-pass filter of the q̈ estimate under noise (scenario (e)), Hz."""
PAPER_ERRORS = {"direct": 8.557e-3, "gf_only": 4.698e-4, "full": 5.643e-4}
"""The paper's maximum path errors (m) for scenarios (a)–(c), which the demo compares with."""
LOOKAHEAD_POINTS = 16
"""Preview points of the scenarios' look-ahead (not in the paper: without it a joint velocity
limit is exceeded on the ellipse)."""


def paper_time_law() -> TimeLaw:
    """The paper's time law (42), with the third piece corrected to t + 1 (docs/theory/formulation.md §6).

    u_d = 2t² (t < 0.5); 2t − 0.5 (< 1.5); t + 1 (< 3); 1.5t − 0.5 afterwards. u_d is
    continuous; u̇_d and ü_d jump.
    """
    return piecewise_polynomial(
        [0.0, 0.5, 1.5, 3.0],
        [[0.0, 0.0, 2.0], [0.5, 2.0, 0.0], [2.5, 1.0, 0.0], [4.0, 1.5, 0.0]],
    )


def rp_gains() -> tuple[Array, Array]:
    """The paper's IDC gains for the RP manipulator: K_p = (800, 2500), K_v = (20, 30)."""
    return jnp.asarray([800.0, 2500.0]), jnp.asarray([20.0, 30.0])


def paper_scenario(name: str, *, saturate: bool = True, noise_std: float = NOISE_STD,
                   dtype=jnp.float64, lookahead_points: int = LOOKAHEAD_POINTS) -> tuple[ClosedLoop, TimeLaw, int]:
    """(closed loop, time law, number of steps) of one scenario; ``saturate=False`` removes
    the plant's saturation (the paper's dashed error curves); ``lookahead_points`` is the
    velocity look-ahead of the scalers with all five limits (0: off; "gf_only" has none)."""
    if name not in SCENARIOS:
        raise ValueError(f"name: unknown scenario {name!r}; known: {SCENARIOS}")
    # the plant's friction is the model's own V₂·tanh(q̇/ε) (the paper's): no friction band
    true = load_robot("rp", friction_band=0.0)
    lim = rp_limits()
    model = true
    if name in ("uncertain", "noise"):
        plant_robot = perturb_robot(true, mass=1.2, inertia=1.2)
        model = perturb_robot(true, damping=0.0, coulomb=0.5)
    else:
        plant_robot = true
    kp, kv = rp_gains()
    controller = Controller(model, kp, kv)
    path = rp_ellipse()
    if name == "gf_only":
        scaler = Scaler(path, BoundsEstimator(JointLimits(tau=lim.tau), robot=model), dt=DT)
    else:
        scaler = Scaler(path, BoundsEstimator(lim, robot=model, lookahead=Lookahead(lookahead_points)), dt=DT)
    rate = name not in ("direct", "gf_only")
    plant = Plant(plant_robot, lim.tau if saturate else None, lim.taud if (saturate and rate) else None,
                  substeps=PLANT_SUBSTEPS)
    # without noise q̈ is the backward difference of q̇ (no low-pass filter, no extra lag)
    sensor = Sensor(noise_std, CUTOFF_HZ) if name == "noise" else Sensor(0.0, jnp.inf)
    cl = ClosedLoop(scaler, controller, plant, sensor, direct=(name == "direct"))
    return cl, paper_time_law(), N_STEPS


def with_noise(cl: ClosedLoop, noise_std) -> ClosedLoop:
    """``cl`` with velocity noise of standard deviation ``noise_std`` on its sensor."""
    return dataclasses.replace(cl, sensor=dataclasses.replace(cl.sensor, noise_std=noise_std))
