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
from ._config import Config
from ._kinematic import kinematic_levels
from ._limits import JointLimits
from ._rows import Kind, Rows

Array = jax.Array


class TorqueTerms(NamedTuple):
    """τ = a1·ü + a2 and τ̇ = b1·u⃛ + b2 with b1 = a1 ((22)–(31))."""

    a1: Array
    a2: Array
    b2: Array


class SpeedTerms(NamedTuple):
    """τ along the path at speed v = u̇ (model-based): a1·ü + g0 + b·v² + V₁f'·v + V₂tanh(f'v/ε)."""

    a1: Array
    g0: Array
    b: Array
    da1: Array | None = None  # u-derivatives (speed_terms(d, rate=True)), for τ̇ in closed form
    dg0: Array | None = None
    db: Array | None = None


def torque_terms(robot, d, du, ddu, measurement: Measurement | None = None, rate: bool = True) -> TorqueTerms:
    """a1, a2, b2 at path derivatives d and (u̇, ü) (model-based or controller mode).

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
        return TorqueTerms(a1, a2 + fb_a, jnp.zeros_like(a2))
    _, b2 = jax.jvp(robot.inverse_dynamics, (q, dq, qdd_d), (dq, ddq, qddd0))
    return TorqueTerms(a1, a2 + fb_a, b2 + fb_b)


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


def robot_rows(robot, d, du, ddu, limits: JointLimits, measurement=None, rate: bool = True):
    """Torque rows (ü level) and torque-rate rows (u⃛ level, if ``rate``), with their terms."""
    acc, jerk = [], []
    if limits.tau is None and limits.taud is None:
        return acc, jerk, None
    rate = rate and limits.taud is not None
    t = torque_terms(robot, d, du, ddu, measurement, rate=rate)
    if limits.tau is not None:
        acc.append(Rows(Kind.TORQUE, t.a1, t.a2, limits.tau.lo, limits.tau.hi))
    if rate:
        jerk.append(Rows(Kind.TORQUE_RATE, t.a1, t.b2, limits.taud.lo, limits.taud.hi))
    return acc, jerk, t


def model_levels(scaler: Config, d, du, ddu, st):
    """:func:`levels` in model-based mode, from the speed terms at d: τ = a1·ü + a2(u̇) and
    τ̇ = a1·u⃛ + β(u̇)·ü + γ(u̇) in closed form (:func:`torque_at_speed`,
    :func:`rate_at_speed`), the a1, a2, b2 of (22)–(31) without an MJX evaluation."""
    _, vel, acc, jerk = kinematic_levels(scaler, d, du, ddu)
    if st is None:
        return vel, acc, jerk, None
    robot, taud = scaler.robot, scaler.limits.taud
    a2 = torque_at_speed(robot, st, d, du)
    acc = acc + torque_rows(scaler, d, du, st)
    b2 = jnp.zeros_like(a2)
    if st.da1 is not None:
        beta, gamma = rate_at_speed(robot, st, d, du)
        b2 = beta * ddu[..., None] + gamma
        jerk = jerk + [Rows(Kind.TORQUE_RATE, st.a1, b2, taud.lo, taud.hi)]
    return vel, acc, jerk, TorqueTerms(st.a1, a2, b2)


def levels(scaler: Config, d, du, ddu, measurement, rate: bool = True):
    """Rows of the three levels at path derivatives d and state (u̇, ü).

    ``rate=False``: the caller discards the jerk level; the torque-rate jvp is skipped.
    """
    limits, vel, acc, jerk = kinematic_levels(scaler, d, du, ddu)
    extra = None
    if scaler.robot is not None:
        rows_acc, rows_jerk, extra = robot_rows(scaler.robot, d, du, ddu, limits, measurement, rate=rate)
        acc, jerk = acc + rows_acc, jerk + rows_jerk
    return vel, acc, jerk, extra


def torque_rows(scaler: Config, d, v, st) -> list:
    """Model-based torque rows at speed v, τ = a1·ü + a2(v), in closed form from the speed
    terms (the a1, a2 of (22) that :func:`torque_terms` gives by two MJX evaluations)."""
    tau = scaler.limits.tau
    if st is None or tau is None:
        return []
    return [Rows(Kind.TORQUE, st.a1, torque_at_speed(scaler.robot, st, d, v), tau.lo, tau.hi)]


def speed_terms_pair(scaler: Config, d0, d1):
    """The speed terms at d0 and at d1, in one batched evaluation (one copy in the program)."""
    if not has_speed_terms(scaler):
        return None, None
    both = jax.tree.map(lambda a, b: jnp.stack([a, b]), d0, d1)
    st = jax.vmap(lambda x: speed_terms_of(scaler, x))(both)
    return jax.tree.map(lambda x: x[0], st), jax.tree.map(lambda x: x[1], st)


def has_speed_terms(scaler: Config) -> bool:
    lim = scaler.limits
    return scaler.robot is not None and (lim.tau is not None or lim.taud is not None)


def speed_terms_of(scaler: Config, d):
    if has_speed_terms(scaler):
        return speed_terms(scaler.robot, d, rate=scaler.limits.taud is not None)
    return None
