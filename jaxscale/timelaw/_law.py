"""Time-law generator: reference u_d(t) with u̇_d, ü_d, u⃛_d.

Every time law is a :class:`TimeLaw`, a piecewise polynomial in local time: on
[breaks[i], breaks[i+1]) u_d = Σ_k coeffs[i, k] (t − breaks[i])^k, the last piece extending
to +∞. It is a pytree of arrays, so laws with the same number of pieces and degree stack
into a batch. The scaler saturates u_d at the path end (u_d ≤ u_end, derivatives 0 there).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


class Reference(NamedTuple):
    """One sample of the reference time law: u_d, u̇_d, ü_d (and u⃛_d, default 0)."""

    u: Array | float
    du: Array | float
    ddu: Array | float
    dddu: Array | float = 0.0


class TimeLaw(NamedTuple):
    """Piecewise polynomial u_d(t): ``breaks`` (P,), ``coeffs`` (P, degree + 1)."""

    breaks: Array
    coeffs: Array

    def __call__(self, t) -> Reference:
        return evaluate_time_law(self, t)


def evaluate_time_law(law: TimeLaw, t) -> Reference:
    """u_d, u̇_d, ü_d, u⃛_d at time t (before saturation at the path end)."""
    t = jnp.asarray(t)
    i = jnp.clip(jnp.searchsorted(law.breaks, t, side="right") - 1, 0, law.breaks.shape[0] - 1)
    c = law.coeffs[i]
    x = t - law.breaks[i]
    deg = c.shape[-1] - 1
    out = []
    for order in range(4):
        acc = jnp.zeros_like(x)
        for k in range(deg, order - 1, -1):
            fac = math.factorial(k) / math.factorial(k - order)
            acc = acc * x + fac * c[..., k]
        out.append(acc)
    return Reference(*out)


def _check_finite(name: str, value) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return v


def piecewise_polynomial(breaks, coeffs) -> TimeLaw:
    """A time law from breakpoints (P,) and local coefficients (P, degree + 1)."""
    b = np.asarray(breaks, dtype=float)
    c = np.asarray(coeffs, dtype=float)
    if b.ndim != 1 or c.ndim != 2 or c.shape[0] != b.shape[0]:
        raise ValueError(f"coeffs: expected shape ({b.shape[0]}, degree+1), got {c.shape}")
    if not (np.all(np.isfinite(b)) and np.all(np.isfinite(c))):
        raise ValueError("breaks/coeffs: contain NaN or inf")
    if np.any(np.diff(b) < 0):
        raise ValueError("breaks: must be non-decreasing")
    return TimeLaw(jnp.asarray(b), jnp.asarray(c))


def constant_speed(speed: float, t0: float = 0.0, u0: float = 0.0) -> TimeLaw:
    """u_d = u0 + speed·(t − t0) (u_d = u0 before t0)."""
    speed = _check_finite("speed", speed)
    if speed < 0:
        raise ValueError(f"speed: a time law must not go backwards, got {speed}")
    return piecewise_polynomial([-1e30, t0], [[u0, 0.0, 0.0, 0.0], [u0, speed, 0.0, 0.0]])


def double_s(distance: float, v_max: float, a_max: float, j_max: float, u0: float = 0.0) -> TimeLaw:
    """Jerk-limited rest-to-rest law ("double S") over ``distance`` with symmetric limits.

    Seven pieces of constant jerk (some possibly of zero length), time-optimal for the
    given limits in continuous time.
    """
    L = _check_finite("distance", distance)
    V, A, J = (_check_finite(n, x) for n, x in (("v_max", v_max), ("a_max", a_max), ("j_max", j_max)))
    if L < 0:
        raise ValueError(f"distance: a time law must not go backwards, got {L}")
    for name, x in (("v_max", V), ("a_max", A), ("j_max", J)):
        if x <= 0:
            raise ValueError(f"{name}: must be > 0, got {x}")
    if V * J >= A * A:
        tj, ta = A / J, A / J + V / A
    else:
        tj = math.sqrt(V / J)
        ta = 2 * tj
    tv = L / V - ta
    if tv < 0:
        tv = 0.0
        if L >= 2 * A**3 / J**2:
            tj = A / J
            ta = tj / 2 + math.sqrt((tj / 2) ** 2 + L / A)
        else:
            tj = (L / (2 * J)) ** (1 / 3)
            ta = 2 * tj
    ja = [(tj, J), (ta - 2 * tj, 0.0), (tj, -J), (tv, 0.0), (tj, -J), (ta - 2 * tj, 0.0), (tj, J)]
    breaks, coeffs = [], []
    t, p, v, a = 0.0, u0, 0.0, 0.0
    for dur, j in ja:
        dur = max(dur, 0.0)
        breaks.append(t)
        coeffs.append([p, v, a / 2, j / 6])
        p += v * dur + a * dur**2 / 2 + j * dur**3 / 6
        v += a * dur + j * dur**2 / 2
        a += j * dur
        t += dur
    breaks.append(t)
    coeffs.append([u0 + L, 0.0, 0.0, 0.0])
    return piecewise_polynomial(breaks, coeffs)


def stack_time_laws(laws) -> TimeLaw:
    """Stack time laws with the same number of pieces and degree into a batch."""
    return jax.tree.map(lambda *xs: jnp.stack(xs), *laws)


def reference_at(time_law: TimeLaw, t, u_end) -> Reference:
    """Reference sample of ``time_law`` at time t, saturated at the path end u_end.

    Args:
      time_law: the :class:`TimeLaw`.
      t: time (scalar or array).
      u_end: the path's end; past it u_d = u_end and its derivatives are 0.

    Returns:
      The :class:`Reference` (u_d, u̇_d, ü_d, u⃛_d).
    """
    r = evaluate_time_law(time_law, t)
    past = r.u >= u_end
    zero = jnp.zeros_like(r.u)
    return Reference(
        jnp.where(past, u_end, r.u),
        jnp.where(past, zero, r.du),
        jnp.where(past, zero, r.ddu),
        jnp.where(past, zero, r.dddu),
    )
