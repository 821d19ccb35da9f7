"""Jerk-limited braking in closed form: the distance of a velocity change v → w, and the
largest v that can brake to w within a distance (with its implicit derivative)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def brake_distance(v, w, A, J):
    """Distance of the minimum-time jerk-limited velocity change v → w ≤ v, a = 0 at ends."""
    x = jnp.maximum(v - w, 0.0)
    plateau = x >= A * A / J
    ramp = (x > 0) & ~plateau
    t_ramp = jnp.where(ramp, 2.0 * jnp.sqrt(jnp.where(ramp, x, 1.0) / J), 0.0)  # finite derivatives
    t = jnp.where(plateau, x / A + A / J, t_ramp)
    return 0.5 * (v + w) * t


def brake_speed(w, delta, A, J):
    """The v ≥ w with brake_distance(v, w; A, J) = delta ≥ 0, in closed form (x = v − w).

    Plateau (x ≥ A²/J, i.e. delta ≥ (2w + A²/J)·A/J): (2w + x)(x/A + A/J)/2 = delta, a
    quadratic in x (its positive root, in the cancellation-free form). Ramp: with y = √x,
    y³ + 2w·y − delta·√J = 0, a depressed cubic with one real root (Cardano, then two Newton
    steps against the cancellation of its two terms when w ≫ delta).
    """
    d = jnp.maximum(delta, 0.0)
    a2 = 0.5 / A
    b = 0.5 * A / J + w / A
    c = w * A / J - d
    x_plateau = 2.0 * -c / (b + jnp.sqrt(jnp.maximum(b * b - 4.0 * a2 * c, 0.0)))
    p, s = 2.0 * w, 0.5 * d * jnp.sqrt(J)
    r = jnp.cbrt(s + jnp.sqrt(s * s + (p / 3.0) ** 3))
    y = jnp.where(r > 0, r - p / (3.0 * jnp.where(r > 0, r, 1.0)), 0.0)
    for _ in range(2):
        den = 3.0 * y * y + p
        y = jnp.where(den > 0, y - (y * y * y + p * y - 2.0 * s) / jnp.where(den > 0, den, 1.0), y)
    plateau = d >= (2.0 * w + A * A / J) * A / J
    return w + jnp.where(plateau, x_plateau, jnp.maximum(y, 0.0) ** 2)


@jax.custom_jvp
def max_speed_to_brake(w, delta, A, J):
    """Largest v with brake_distance(v, w) ≤ delta (:func:`brake_speed`; the distance is
    monotone in v).

    Its derivative (the rule below) is the implicit one of D(v, w; A, J) = delta at the
    root, and dv = dw where the root is v = w (delta = 0, where D's derivative in v is
    infinite). A custom rule, so that the value alone (no derivative asked) costs only the
    closed form.
    """
    return brake_speed(w, delta, A, J)


@max_speed_to_brake.defjvp
def _max_speed_to_brake_jvp(primals, tangents):
    w, delta, A, J = primals
    dw, d_delta, dA, dJ = tangents
    v = brake_speed(w, delta, A, J)
    active = v - w > 1e-9 * jnp.maximum(1.0, w)
    v_eval = jnp.where(active, v, w + 1.0)  # keeps D's derivatives finite where unused
    _, d_rest = jax.jvp(lambda w_, A_, J_: brake_distance(v_eval, w_, A_, J_), (w, A, J), (dw, dA, dJ))
    _, d_v = jax.jvp(lambda v_: brake_distance(v_, w, A, J), (v_eval,), (jnp.ones_like(v_eval),))
    dv = (d_delta - d_rest) / jnp.where(active, d_v, 1.0)
    return v, jnp.where(active, dv, jnp.broadcast_to(dw, jnp.shape(dv)))
