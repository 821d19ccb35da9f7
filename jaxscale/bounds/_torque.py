"""Torque and torque-rate constraint sources (paper (22)–(31)): τ = a1·ü + a2 and
τ̇ = a1·u⃛ + b2 along the path, from the robot's inverse dynamics.

Model-based mode reads the *speed terms* of a point of the path (two inverse-dynamics
evaluations, then τ and τ̇ at any speed in closed form); controller mode (a
:class:`~jaxscale.dynamics.Measurement` given) evaluates the controller's law at the
measured state.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..dynamics import Measurement
from ._levels import At, Levels
from ._limits import Limit
from ._rows import Kind, Rows

Array = jax.Array


class TorqueTerms(NamedTuple):
    """τ = a1·ü + a2 and τ̇ = b1·u⃛ + b2 with b1 = a1 ((22)–(31)).

    ``band_lo`` ≤ 0 ≤ ``band_hi``: the range of the Coulomb friction about the model's term
    (:func:`friction_band`): the torque rows hold for every τ in [a1·ü + a2 + band_lo,
    a1·ü + a2 + band_hi]. None: the model's term exactly (``Robot.friction_band`` 0, or
    controller mode, where τ is the controller's own law).
    """

    a1: Array
    a2: Array
    b2: Array
    band_lo: Array | None = None
    band_hi: Array | None = None


class SpeedTerms(NamedTuple):
    """τ along the path at speed v = u̇ (model-based): a1·ü + g0 + b·v² + V₁f'·v + V₂tanh(f'v/ε)."""

    a1: Array
    g0: Array
    b: Array
    da1: Array | None = None  # u-derivatives (speed_terms(d, rate=True)), for τ̇ in closed form
    dg0: Array | None = None
    db: Array | None = None


def friction_band(robot, dq) -> tuple[Array, Array] | None:
    """The Coulomb friction's range about the model's term V₂·tanh(q̇/ε) at joint velocity q̇
    (docs/theory/dynamics.md#friction): with δ = ``robot.friction_band``, the friction is taken
    as any value in [V₂·tanh((q̇ − δ)/ε), V₂·tanh((q̇ + δ)/ε)] — [−V₂, V₂] where |q̇| ≲ δ − 2ε,
    the model's value where |q̇| ≳ δ + 2ε, and always holding the model's value.

    Args:
      robot: the :class:`~jaxscale.dynamics.Robot` (V₂, ε, δ).
      dq: joint velocities q̇, shape (..., n_dof).
    Returns:
      (band_lo, band_hi), each (..., n_dof), band_lo ≤ 0 ≤ band_hi: the range minus the model's
      term; None where δ = 0 (the model's term exactly).
    """
    delta = robot.friction_band
    if not delta:
        return None
    v2, eps = robot.coulomb, robot.eps
    t = jnp.tanh(dq / eps)
    return v2 * (jnp.tanh((dq - delta) / eps) - t), v2 * (jnp.tanh((dq + delta) / eps) - t)


def with_friction_band(robot, terms: TorqueTerms, dq) -> TorqueTerms:
    """``terms`` with the friction's range at joint velocity ``dq`` (:func:`friction_band`)."""
    band = friction_band(robot, dq)
    return terms if band is None else terms._replace(band_lo=band[0], band_hi=band[1])


def torque_terms(robot, d, du, ddu, measurement: Measurement | None = None, rate: bool = True) -> TorqueTerms:
    """a1, a2, b2 at path derivatives d and (u̇, ü) (model-based or controller mode), with the
    friction's range (:func:`friction_band`) model-based.

    ``rate=False`` skips the jvp of b2 (returned as zeros) where only τ rows are needed.
    """
    du_ = du[..., None]
    ddu_ = ddu[..., None]
    qdd0 = d.f2 * du_**2
    qddd0 = d.f3 * du_**3 + 3.0 * d.f2 * du_ * ddu_
    qdd_d = qdd0 + d.f1 * ddu_
    q, dq, ddq = d.f, d.f1 * du_, qdd_d  # model terms on the path (model-based, FCPV)
    fb_a = fb_b = 0.0
    if measurement is not None:
        m = measurement
        e, de, dde = d.f - m.q, d.f1 * du_ - m.dq, qdd_d - m.ddq
        fb_a = m.kp * e + m.kv * de
        fb_b = m.kp * de + m.kv * dde
        if not m.feedforward:  # IDC: the model terms at the measured state
            q, dq, ddq = m.q, m.dq, m.ddq
    a2, a1 = jax.jvp(lambda a: robot.inverse_dynamics(q, dq, a), (qdd0,), (d.f1,))
    if not rate:
        terms = TorqueTerms(a1, a2 + fb_a, jnp.zeros_like(a2))
    else:
        _, b2 = jax.jvp(robot.inverse_dynamics, (q, dq, qdd_d), (dq, ddq, qddd0))
        terms = TorqueTerms(a1, a2 + fb_a, b2 + fb_b)
    return terms if measurement is not None else with_friction_band(robot, terms, dq)


def _speed_terms_at(robot, q, f1, f2) -> SpeedTerms:
    zero = jnp.zeros_like(f1)
    g0 = robot.inverse_dynamics(q, zero, zero)
    tau1, a1 = jax.jvp(lambda a: robot.inverse_dynamics(q, f1, a), (f2,), (f1,))
    b = tau1 - g0 - robot.model.dof_damping * f1 - robot.coulomb * jnp.tanh(f1 / robot.eps)
    return SpeedTerms(a1, g0, b)


def speed_terms(robot, d, rate: bool = False) -> SpeedTerms:
    """Coefficients of τ(u̇, ü) on the path at d: two MJX evaluations, then any u̇ is cheap.

    ``rate``: also their u-derivatives (one jvp along the path, tangent f', f'', f''').
    """
    if not rate:
        return _speed_terms_at(robot, d.f, d.f1, d.f2)
    st, dst = jax.jvp(lambda q, f1, f2: _speed_terms_at(robot, q, f1, f2), (d.f, d.f1, d.f2), (d.f1, d.f2, d.f3))
    return st._replace(da1=dst.a1, dg0=dst.g0, db=dst.b)


def rate_at_speed(robot, st: SpeedTerms, d, v) -> tuple[Array, Array]:
    """(β, γ) of τ̇ = a1·u⃛ + β·ü + γ on the path at speed v (``st`` with ``rate=True``).

    Differentiating τ = a1(u)·ü + g0(u) + b(u)·v² + V₁q̇ + V₂tanh(q̇/ε) along the path
    (q̇ = f'v, q̈ = f''v² + f'ü), with w = V₁ + V₂sech²(q̇/ε)/ε:
    β = (a1' + 2b)·v + w·f' and γ = b'·v³ + g0'·v + w·f''·v². It is the τ̇ of (31)
    (the jvp in :func:`torque_terms`) in closed form, so any v costs no MJX evaluation.
    """
    v_ = v[..., None]
    fv = d.f1 * v_
    w = robot.model.dof_damping + robot.coulomb * (1.0 - jnp.tanh(fv / robot.eps) ** 2) / robot.eps
    beta = (st.da1 + 2.0 * st.b) * v_ + w * d.f1
    gamma = st.db * v_**3 + st.dg0 * v_ + w * d.f2 * v_**2
    return beta, gamma


def torque_at_speed(robot, st: SpeedTerms, d, v) -> Array:
    """The ü-independent part of τ on the path at speed v (the a2 of (22) with e = 0)."""
    fv = d.f1 * v[..., None]
    return st.g0 + st.b * v[..., None] ** 2 + robot.model.dof_damping * fv + robot.coulomb * jnp.tanh(fv / robot.eps)


class TorqueSource:
    """Torque rows τ⁻ ≤ a1·ü + a2 ≤ τ⁺ (paper (24)), from the torque terms an :class:`At`
    carries (model-based: the speed terms in closed form; controller mode: the controller's law).

    With a friction range (``TorqueTerms.band_lo``/``band_hi``) the rows are one-sided pairs,
    a1·ü + a2 + band_hi ≤ τ⁺ and a1·ü + a2 + band_lo ≥ τ⁻, so that the limits hold for every
    friction in the range, and the predictive rows' linearisation in u̇ sees the range too.
    """

    needs_terms = True
    needs_rate = False

    def __init__(self, robot, limit: Limit):
        self.robot, self.limit = robot, limit

    def rows(self, at: At) -> Levels:
        if at.terms is None:
            return Levels([], [], [])
        t, lim = at.terms, self.limit
        if t.band_lo is None:
            return Levels([], [Rows(Kind.TORQUE, t.a1, t.a2, lim.lo, lim.hi)], [])
        free = jnp.full_like(t.a2, jnp.inf)
        return Levels([], [Rows(Kind.TORQUE, t.a1, t.a2 + t.band_hi, -free, lim.hi),
                           Rows(Kind.TORQUE, t.a1, t.a2 + t.band_lo, lim.lo, free)], [])

    def jerk_rows_at_speed(self, d, v, st):
        return []

