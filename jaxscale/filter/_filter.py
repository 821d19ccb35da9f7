"""The third-order nonlinear scaling filter (docs/theory/filter.md).

A variable-structure law picks the jerk u⃛ of a chain of three discrete integrators
(exact zero-order hold on the jerk, docs/theory/filter.md §1) so that u tracks the reference u_d as
closely as the bounds

    R⁻ ≤ u̇ ≤ R⁺,   S⁻ ≤ ü ≤ S⁺,   U⁻ ≤ u⃛ ≤ U⁺

allow. Structure (docs/theory/filter.md §5):

    a_pos   position law: exact discrete braking surface + one-step look-ahead (§5.3)
    a_vmax  upper velocity guard, a_vmin lower velocity guard (§5.2)
    a_des = clip(min(max(a_pos, a_vmin), a_vmax), S⁻, S⁺)
    u⃛    = clip((a_des − ü)/T, U⁻, U⁺)

Every operation is element-wise and branch-free, so the filter broadcasts over any batch
shape and composes with ``jit``, ``vmap``, ``scan`` and ``grad``. Gradients through the
root of the position law are taken by the implicit-function theorem (one Newton step on
the exact root); elsewhere the law is piecewise smooth and its gradient is the true one
almost everywhere (``floor``/``clip`` contribute zero).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from .._util import loops as _loops
from ..bounds import Bounds
from ..timelaw import Reference

Array = jax.Array

# Acceleration bounds are capped at this many jerk steps (in the normalised z units of
# docs/theory/filter.md §1.1): an acceleration bound that the jerk needs more than 2**20 steps to
# reach is indistinguishable from none. It also sizes the integer search below.
_RAMP_BITS = 21
_Z_ACC_CAP = float(2**20)
# Bisection rounds per loop trip on accelerators (jaxscale/_util/loops.py); the ramp-length
# search inside each is unrolled whole.
_UNROLL = 4
# Bounds are clipped to ±_BIG so that "no bound" (±inf) stays finite arithmetic.
_BIG = 1e10


class FilterState(NamedTuple):
    """Filter state u, u̇, ü and the jerk u⃛ applied during the last step."""

    u: Array
    du: Array
    ddu: Array
    dddu: Array


def _dtype(*xs) -> jnp.dtype:
    dt = jnp.result_type(*xs)
    if not jnp.issubdtype(dt, jnp.floating):
        dt = jnp.result_type(float)
    return dt


def filter_init(u, du=0.0, ddu=0.0) -> FilterState:
    """Initial filter state at (u, u̇, ü), with zero applied jerk."""
    dt = _dtype(u, du, ddu)
    u, du, ddu = (jnp.asarray(x, dt) for x in (u, du, ddu))
    u, du, ddu = jnp.broadcast_arrays(u, du, ddu)
    return FilterState(u, du, ddu, jnp.zeros_like(u))


# --------------------------------------------------------------------------------------
# Second-order building blocks (docs/theory/filter.md §2)


def _n_steps(x: Array) -> Array:
    """m(ζ) = ⌊(1 + √(1 + 8|ζ|))/2⌋, the number of remaining braking steps."""
    return jnp.floor((1.0 + jnp.sqrt(1.0 + 8.0 * jnp.abs(x))) / 2.0)


def _s2(z: Array) -> Array:
    """Unit-input discrete switching curve S2(ζ) (Zanasi–Guarino Lo Bianco–Tonielli)."""
    m = _n_steps(z)
    return -z / m - (m - 1.0) / 2.0 * jnp.sign(z)


def _s2a(z: Array, rp: Array, rm: Array) -> Array:
    """Switching curve with asymmetric input w ∈ [−ρ⁻, ρ⁺] (terminal-phase scaling)."""
    rho = jnp.where(z < 0, rm, rp)
    return rho * _s2(z / rho)


def _plateau_threshold(a: Array) -> Array:
    """G(A): |ζ| ≥ G(A) ⇔ S2(ζ) reaches the plateau value A (docs/theory/filter.md §2)."""
    m = jnp.floor(a) + 1.0
    return m * (a - (m - 1.0) / 2.0)


def _curve_sum(x: Array) -> Array:
    """Σ of ζ_j along the unit switching curve from ζ₀ = x until ζ = 0."""
    ax = jnp.abs(x)
    m = _n_steps(ax)
    return jnp.sign(x) * (ax * (m - 1.0) / 2.0 - m * (m * m - 1.0) / 12.0)


def _ramp_length(lands, k_max: Array) -> Array:
    """Smallest integer k in [0, k_max] with ``lands(k)`` (monotone; lands(k_max) holds).

    Integer bisection: _RAMP_BITS rounds (k_max ≤ 2**_RAMP_BITS), on the CPU in a
    ``while_loop`` that stops once every element has converged, so it costs
    ⌈log2 max k_max⌉ rounds (:func:`jaxscale._util.loops.rounds`). k is a step count: it
    carries no gradient.
    """
    k_max = lax.stop_gradient(k_max)

    def converged(c):
        lo, hi = c
        return ~jnp.any(hi - lo > 1.0)

    def body(c):
        lo, hi = c
        mid = jnp.floor((lo + hi) / 2.0)
        ok = lands(mid)
        active = hi - lo > 1.0
        return jnp.where(active & ~ok, mid, lo), jnp.where(active & ok, mid, hi)

    _, hi = _loops.rounds(_RAMP_BITS, body, (jnp.zeros_like(k_max), k_max), until_converged=converged)
    return lax.stop_gradient(hi)


def _braking_displacement(g0, a0, rp, rm, ap, am):
    """D(g, α): z1 displacement of the clamped braking law from (g, α) (docs/theory/filter.md §4).

    Closed form: one ramp at maximal jerk (its length found by integer bisection), a
    landing step, an optional plateau at ±A, then the on-curve tail.
    """

    def target(g):
        return jnp.clip(_s2a(g, rp, rm), -am, ap)

    t0 = target(g0)
    up = t0 > a0 + rp
    down = t0 < a0 - rm
    s = jnp.where(up, 1.0, jnp.where(down, -1.0, 0.0))
    rho = jnp.where(up, rp, rm)
    k_max = jnp.where(up, jnp.ceil((ap - a0) / rp), jnp.ceil((a0 + am) / rm))
    k_max = jnp.where(s == 0, 0.0, jnp.clip(k_max, 1.0, 2.0**_RAMP_BITS))

    sg = lax.stop_gradient
    c_g0, c_a0, c_s, c_rho, c_rp, c_rm, c_ap, c_am = (
        sg(x) for x in (g0, a0, s, rho, rp, rm, ap, am)
    )

    def lands(k):
        ak = c_a0 + c_s * c_rho * k
        gk = c_g0 + k * c_a0 + c_s * c_rho * k * (k + 1.0) / 2.0
        tk = jnp.clip(_s2a(gk, c_rp, c_rm), -c_am, c_ap)
        return jnp.where(c_s > 0, tk <= ak + c_rp, tk >= ak - c_rm)

    n = _ramp_length(lands, k_max)
    ramp = n * g0 + a0 * n * (n + 1.0) / 2.0 + s * rho * n * (n + 1.0) * (n + 2.0) / 6.0
    g_land = g0 + n * a0 + s * rho * n * (n + 1.0) / 2.0
    curve = _s2a(g_land, rp, rm)

    pos = curve > ap
    neg = curve < -am
    thr_p = rm * _plateau_threshold(ap / rm)
    thr_n = rp * _plateau_threshold(am / rp)
    q_p = jnp.maximum(1.0, jnp.floor((jnp.abs(g_land) - thr_p) / ap) + 1.0)
    q_n = jnp.maximum(1.0, jnp.floor((g_land - thr_n) / am) + 1.0)
    q = jnp.where(pos, q_p, jnp.where(neg, q_n, 0.0))
    a_plat = jnp.where(pos, ap, -am)
    plateau = q * g_land + a_plat * q * (q + 1.0) / 2.0
    g_end = g_land + q * a_plat
    rho_e = jnp.where(g_end < 0, rm, rp)
    tail = rho_e * _curve_sum(g_end / rho_e)
    return ramp + plateau + tail


def _bracketed_root(fn, lo, hi, iters: int) -> Array:
    """Root of a continuous increasing ``fn`` on [lo, hi] by ``iters`` bisections.

    Returns the end of the final bracket where fn ≤ 0, so the chosen point never lies
    past the root (no overshoot). Bisection is used because S is only piecewise smooth:
    its many kinks defeat Newton/secant refinements (measured: they stall on one side
    and leave a limit cycle at the target).
    """

    def bisect(c):
        l, h = c
        mid = 0.5 * (l + h)
        below = fn(mid) <= 0
        return jnp.where(below, mid, l), jnp.where(below, h, mid)

    l, _ = _loops.rounds(iters, bisect, (lo, hi), unroll=_UNROLL)
    return l


def _position_law(z1, z2, z3, rp, rm, ap, am, iters: int):
    """Next normalised error acceleration a′ (docs/theory/filter.md §4, (K5)): root of S(a′) = 0."""

    def surface(a, z1, z2, rp, rm, ap, am):
        g = z2 + a
        return z1 + g + _braking_displacement(g, a, rp, rm, ap, am)

    lo = jnp.maximum(z3 - rm, -am)
    hi = jnp.minimum(z3 + rp, ap)
    sg = lax.stop_gradient
    params = (z1, z2, rp, rm, ap, am)
    params_sg = tuple(sg(x) for x in params)

    def surface_sg(a):
        return surface(a, *params_sg)

    lo_c, hi_c = sg(lo), sg(hi)
    s_lo, s_hi = surface_sg(lo_c), surface_sg(hi_c)

    root = _bracketed_root(surface_sg, lo_c, hi_c, iters)
    # Implicit-function gradient: value = root, d(root) = −∂S/∂θ / ∂S/∂a′.
    s_val, slope = jax.jvp(lambda a: surface(a, *params), (root,), (jnp.ones_like(root),))
    slope = sg(slope)
    slope = jnp.where(slope > 0, slope, 1.0)
    root = root - (s_val - sg(s_val)) / slope

    a = jnp.where(s_hi <= 0, hi, jnp.where(s_lo >= 0, lo, root))
    return jnp.where(lo > hi, jnp.clip(z3, -am, ap), a)


def _velocity_guard(v, a, v_t, jm, jp, T):
    """Next acceleration that brings (u̇, ü) to (v_t, 0) in minimum time (docs/theory/filter.md §3, (K4))."""
    U = jnp.maximum(jp, -jm)
    rp, rm = jp / U, -jm / U
    z = ((v - v_t) / T + a / 2.0) / (T * U)
    return T * U * _s2a(z, rp, rm)


def _sanitize(b: Bounds, eps) -> Bounds:
    """Clip to ±_BIG, resolve crossed pairs at their midpoint, keep jerk authority."""
    vals = [jnp.clip(x, -_BIG, _BIG) for x in b]
    v_lo, v_hi, a_lo, a_hi, j_lo, j_hi = vals
    v_mid, a_mid = 0.5 * (v_lo + v_hi), 0.5 * (a_lo + a_hi)
    v_bad, a_bad = v_lo > v_hi, a_lo > a_hi
    v_lo, v_hi = jnp.where(v_bad, v_mid, v_lo), jnp.where(v_bad, v_mid, v_hi)
    a_lo, a_hi = jnp.where(a_bad, a_mid, a_lo), jnp.where(a_bad, a_mid, a_hi)
    j_lo, j_hi = jnp.minimum(j_lo, -eps), jnp.maximum(j_hi, eps)
    return Bounds(v_lo, v_hi, a_lo, a_hi, j_lo, j_hi)


def _iterations(dtype) -> int:
    """Bisection rounds of the position-law root search: the bracket (width ≤ 2) shrinks
    to about one ulp of the result (40 in float64, 24 in float32)."""
    return 40 if jnp.finfo(dtype).bits >= 64 else 24


def filter_step(state: FilterState, reference: Reference, bounds: Bounds, dt, du_max_rate=0.0,
                ramp_jerk=None) -> FilterState:
    """One step of the scaling filter (docs/theory/filter.md §5, (K6)).

    Args:
      state: current (u, u̇, ü) (and last jerk, unused).
      reference: reference sample u_d, u̇_d, ü_d (optionally u⃛_d, held over the step).
      bounds: R⁻, R⁺, S⁻, S⁺, U⁻, U⁺ for this step. Crossed pairs are resolved at their
        midpoint, jerk bounds keep a tiny authority of each sign; ±inf means unbounded.
      dt: the sampling time T > 0.
      du_max_rate: Ṙ⁺ ≤ 0, the rate at which R⁺ is falling (0: constant, the paper's
        guard). The upper velocity guard then works in error coordinates on the bound
        extrapolated linearly, R⁺(t) = R⁺ + Ṙ⁺·(t − t_{k+1}): it rides a falling bound at
        ü = Ṙ⁺ instead of lagging it (a constant-target guard settles only where the bound
        stops moving). Positive values are treated as 0.
      ramp_jerk: optional (lo, hi) jerk the velocity guards plan their ramps with, in place
        of (U⁻, U⁺) where it is smaller in size (a jerk bound that shrinks as ü goes to 0,
        :func:`jaxscale.bounds._authority.plan_ramp_jerk`). The applied jerk is still clipped to [U⁻, U⁺].

    Returns:
      The state after one step, with ``dddu`` the jerk applied during it.
    All arguments broadcast against each other; the dtype follows the inputs.
    """
    dtype = _dtype(state.u, state.du, state.ddu, *reference, *bounds, dt)
    cast = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    p, v, a = cast(state.u), cast(state.du), cast(state.ddu)
    r, rd, rdd, rj = (cast(x) for x in reference)
    T = cast(dt)
    eps = jnp.asarray(1e3 * jnp.finfo(dtype).tiny ** 0.5, dtype)
    v_lo, v_hi, a_lo, a_hi, j_lo, j_hi = _sanitize(Bounds(*(cast(x) for x in bounds)), eps)

    # falling bound (docs/theory/filter.md §3, in error coordinates): e = u̇ − R⁺(t), ė = ü − Ṙ⁺, with
    # R⁺(t_{k+1}) = R⁺ (the bound is for u̇_{k+1}), so the target now is R⁺ − Ṙ⁺·T
    rate = jnp.clip(cast(du_max_rate), -_BIG, 0.0)
    rate = jnp.where(v_hi >= _BIG, 0.0, rate)
    g_lo, g_hi = j_lo, j_hi
    if ramp_jerk is not None:
        g_lo = jnp.clip(cast(ramp_jerk[0]), j_lo, -eps)
        g_hi = jnp.clip(cast(ramp_jerk[1]), eps, j_hi)
    a_vmax = _velocity_guard(v, a, v_hi, g_lo, g_hi, T)
    a_vmin = _velocity_guard(v, a, v_lo, g_lo, g_hi, T)
    a_fall = rate + _velocity_guard(v, a - rate, v_hi - rate * T, g_lo, g_hi, T)
    # the extrapolated bound only tightens the guard, and never below the lower guard (unless
    # the constant-bound guard is below it already): where R⁺ falls to R⁻ = 0 at the path end
    # it had planned u̇ < 0 (measured −4.8e-7 on the RP ellipse)
    a_vmax = jnp.minimum(a_vmax, jnp.maximum(a_fall, jnp.minimum(a_vmin, a_vmax)))

    # Position law in error coordinates (docs/theory/filter.md §1.1, §4).
    jp_e, jm_e = j_hi - rj, j_lo - rj
    U = jnp.maximum(jnp.maximum(jp_e, -jm_e), eps)
    rp = jnp.maximum(jp_e, eps) / U
    rm = jnp.maximum(-jm_e, eps) / U
    TU = T * U
    ap = jnp.clip((a_hi - rdd) / TU, eps, _Z_ACC_CAP)
    am = jnp.clip((rdd - a_lo) / TU, eps, _Z_ACC_CAP)
    e, ed, edd = p - r, v - rd, a - rdd
    z3 = edd / TU
    z2 = (ed / T + edd / 2.0) / TU
    z1 = (e / T**2 + ed / T + edd / 3.0) / TU
    a_next = _position_law(z1, z2, z3, rp, rm, ap, am, _iterations(dtype))
    a_pos = TU * a_next + rdd + T * rj

    a_des = jnp.clip(jnp.minimum(jnp.maximum(a_pos, a_vmin), a_vmax), a_lo, a_hi)
    j = jnp.clip((a_des - a) / T, j_lo, j_hi)
    return FilterState(
        p + T * v + T**2 / 2.0 * a + T**3 / 6.0 * j,
        v + T * a + T**2 / 2.0 * j,
        a + T * j,
        j,
    )
