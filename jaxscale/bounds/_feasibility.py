"""The feasibility bound R̃⁺: the largest u̇ at which the acceleration interval still holds
[−κm, κm] (the maximum-velocity curve of the acceleration rows, with a margin)."""

from __future__ import annotations

import jax.numpy as jnp

from .._util.loops import rounds
from ._at_speed import acc_holds, acc_margin
from ._config import Config
from ._levels import At
from ._limits import BIG
from ._point import Point
from ._rows import BoundsReport, Kind, intersect, lower_du_max
from ._sources import gather, sources, speed_terms_of

EXP_ROUNDS = 6  # of the feasibility search's rounds, those on the exponent (:func:`feasible_speed`)


CREEP = 1e-3  # u/s: the feasibility bound R̃⁺ is not lowered below this where the rows admit ü = 0


def feasible_speed(scaler: Config, d, v_max, iters: int = 40, st=None):
    """Largest u̇ ≤ v_max keeping [−κm, κm] ⊂ [S⁻, S⁺] (see ``Scaler.feasibility_margin``).

    ``iters`` rounds in all: EXP_ROUNDS on the exponent (u̇ = v_max·2^e, e ∈ [−2^EXP_ROUNDS, 0])
    bracket the answer within a factor 2, the rest halve that bracket, so its relative
    error is at most 2^(EXP_ROUNDS − iters) ≈ 5.8e-11 whatever v_max is (for answers above
    v_max·2^−64). A plain bisection of [0, v_max] errs by v_max·2^−iters: with torque limits
    and no velocity rows v_max is ``BIG`` = 1e10, and R̃⁺ of the paper's torque-only scaler
    came out up to 0.009 (0.39 %) low. Either way the result is on the feasible side.
    """
    v_max = jnp.clip(v_max, 0.0, BIG)
    st = speed_terms_of(scaler, d) if st is None else st
    zero = jnp.zeros_like(v_max)
    m = scaler.estimator.feasibility_margin * jnp.maximum(acc_margin(scaler, d, zero, st), 0.0)

    def ok(v):  # the interval at v holds [−m, m] (m ≥ 0 where the result is used)
        return acc_holds(scaler, d, v, st, m)

    def halve_exponent(c):
        e_lo, e_hi = c
        e = (e_lo + e_hi) // 2
        good = ok(jnp.ldexp(v_max, e))
        return jnp.where(good, e, e_lo), jnp.where(good, e_hi, e)

    def body(c):
        lo, hi = c
        mid = 0.5 * (lo + hi)
        good = ok(mid)
        return jnp.where(good, mid, lo), jnp.where(good, hi, mid)

    n_exp = min(EXP_ROUNDS, iters)
    floor = -(2**EXP_ROUNDS)  # not tested: below v_max·2^floor nothing is known to be feasible
    e0 = jnp.zeros(jnp.shape(v_max), jnp.int32)
    e_lo, e_hi = rounds(n_exp, halve_exponent, (e0 + floor, e0))
    lo = jnp.where(e_lo > floor, jnp.ldexp(v_max, e_lo), zero)
    lo, _ = rounds(iters - n_exp, body, (lo, jnp.ldexp(v_max, e_hi)), unroll=4)
    v = jnp.where(ok(v_max), v_max, lo)
    # A near-stop point of the path (f' → 0 for every joint at one u): m grows like 1/|f'|
    # (the torque rows allow any ü when M f' → 0) while the torque-rate margin rows at speed
    # v allow ü only up to ~lim/((a1' + 2b)v), so the margin drives R̃⁺ to 0 at the point
    # and u would stall short of it. Invariant: R̃⁺ ≥ min(v_max, CREEP) wherever the rows
    # themselves admit ü = 0 at that speed (a nonempty interval holding 0): the margin is
    # waived down to the creep speed, never the rows.
    v_c = jnp.minimum(v_max, CREEP)
    creep = acc_holds(scaler, d, v_c, st, zero)
    v = jnp.where(creep, jnp.maximum(v, v_c), v)
    return jnp.where(scaler.estimator.feasibility_margin < 0, v_max, v)


def velocity_bound(scaler: Config, d, du, st):
    """R⁺ at path derivatives d: the velocity rows (kinematic, so the speed du only sets
    the shapes), lowered to the feasibility bound R̃⁺ (speed terms ``st``)."""
    vel = gather(sources(scaler), At(d, du, jnp.zeros_like(du))).vel
    return feasible_speed(scaler, d, intersect(vel).hi, st=st)


def feasibility(scaler: Config, pt: Point, report: BoundsReport) -> BoundsReport:
    """R⁺ lowered to the feasibility bound R̃⁺ at the predicted point (binding kind
    FEASIBILITY): the stage of :func:`feasible_speed` in the estimator."""
    v = feasible_speed(scaler, pt.d_p, report.bounds.du_max, st=pt.st_p)
    return lower_du_max(report, v, Kind.FEASIBILITY)
