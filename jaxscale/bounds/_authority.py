"""Jerk authority (thesis ch. 2 thresholds): acceleration bounds that keep both signs of
jerk available, and the jerk a ramp of ü to 0 can count on."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._at_speed import acc_interval, jerk_rows_at, margin_rows
from ._config import Config
from ._limits import Limit
from ._point import Point, rows_now
from ._rows import BoundsReport, Kind, intersect, tag

ANTICIPATION_MAX = 0.5  # s: the longest ramp-down the anticipated margin rows look at


def jerk_authority(scaler: Config, pt: Point, report: BoundsReport) -> BoundsReport:
    """Acceleration bounds that keep jerk authority of both signs (thesis ch. 2 thresholds).

    Each jerk-level row reads lo ≤ c·u⃛ + β·ü + γ ≤ hi: its offset is affine in ü (kinematic
    rows: β = 3f''u̇; torque-rate rows: the ü-terms of Ṁq̈ and d(Cq̇)/dt). When a row's
    offset nears one of its limits, every admissible jerk has one sign — with torque-rate
    limits at speed, U⁻ > 0: ü can only grow and the motion runs away (measured on random
    RP splines). ü is therefore also bounded so that each row keeps a fraction κ
    (``jerk_margin``) of its limit free on both sides at u⃛ = 0:
    lo + κ|lo| ≤ β·ü + γ ≤ hi − κ|hi|, intersected into [S̃⁻, S̃⁺] and applied to S± (binding
    kind JERK_MARGIN). β comes from one jvp of the rows in ü (exact: the offsets are affine).
    The same rows at speed v, in closed form (:func:`authority_rows`), enter the
    feasibility bound R̃⁺, so that the speed is lowered before they close.
    """
    du, ddu, d_p, st_p = pt.du, pt.ddu, pt.d_p, pt.st_p

    def jerk_d(a):
        _, _, rows, _ = rows_now(scaler, pt, a)
        return [r.d for r in rows]

    # The rows at t_k (``pt.now``) hold no discrete torque-rate row, (a1·ü + a2 − τ_{k−1})/T
    # in controller mode: its β = a1/T would turn the margin into a rate limiter on ü tied to
    # the measured torque (measured: it made the closed loop's gain sensitivities 20× off
    # their differences).
    _, betas = jax.jvp(jerk_d, (ddu,), (jnp.ones_like(ddu),))
    k = jnp.maximum(scaler.estimator.jerk_margin, 0.0)
    rows = pt.now.jerk
    gammas = [r.d - beta * ddu[..., None] for r, beta in zip(rows, betas, strict=True)]
    margin = margin_rows(rows, betas, gammas, k)
    b = report.bounds
    iv = intersect(margin)  # margin always holds the path row
    lo, hi = iv.lo, iv.hi
    jm = int(Kind.JERK_MARGIN)
    report = plan_ramp_jerk(scaler, report, ddu, rows, gammas, d_p, du + scaler.dt * ddu, st_p)
    b = report.bounds
    # The rows move with u̇: while ü is ramped to 0 with the jerk now available, h = |ü|/J,
    # the speed reaches u̇ + ü·h/2. The acceleration interval there (joint acceleration,
    # torque, path and jerk-margin rows, closed form at the predicted point d_p with its speed
    # terms st_p) bounds ü as well, so that ü is lowered before the rows close. Measured on
    # random RP splines: the torque-rate offset β(u̇)·ü grew faster than the margin's jerk
    # could follow, until U⁻ > 0 (a runaway); and S⁺ of a torque row fell with u̇ faster than
    # the jerk-limited ü, τ 2.4 % over. Only towards ü = 0: S⁺ is lowered while ü > 0 (S⁻
    # raised while ü < 0), never below 0 (above 0): no acceleration is forced.
    h = ramp_duration(ddu, report.ramp_jerk.lo, report.ramp_jerk.hi)
    # the ramp starts at the predicted state (speed u̇ + T·ü, where the rows of S± are taken)
    v0 = du + scaler.dt * ddu if scaler.estimator.predictive else du
    v_h = jnp.maximum(v0 + 0.5 * ddu * h, 0.0)
    ant = acc_interval(scaler, d_p, v_h, st_p)
    feas = int(Kind.FEASIBILITY)
    # An empty interval there (the speed v_h is above the maximum-velocity curve) bounds
    # nothing: the velocity bound must be met first (measured on a Panda spline with a soft
    # jerk limit: S⁻ raised to 0 above R⁺ kept the filter from braking, q̈ 118 % over).
    use_hi = (ddu > 0) & (jnp.maximum(ant.hi, 0.0) < hi) & ~ant.empty
    use_lo = (ddu < 0) & (jnp.minimum(ant.lo, 0.0) > lo) & ~ant.empty
    hi = jnp.where(use_hi, jnp.maximum(ant.hi, 0.0), hi)
    lo = jnp.where(use_lo, jnp.minimum(ant.lo, 0.0), lo)
    k_hi, j_hi = jnp.where(use_hi, feas, jm), jnp.where(use_hi, ant.joint_hi, iv.joint_hi)
    k_lo, j_lo = jnp.where(use_lo, feas, jm), jnp.where(use_lo, ant.joint_lo, iv.joint_lo)
    on = scaler.estimator.jerk_margin >= 0
    lo_new = jnp.where(on & (lo > b.ddu_min), lo, b.ddu_min)
    hi_new = jnp.where(on & (hi < b.ddu_max), hi, b.ddu_max)
    binding = tag(report.binding, "ddu_min", lo_new != b.ddu_min, k_lo, j_lo)
    binding = tag(binding, "ddu_max", hi_new != b.ddu_max, k_hi, j_hi)
    empty = report.empty | ((jnp.arange(3) == 1) & (lo_new > hi_new)[..., None])  # the acceleration level
    return report._replace(bounds=b._replace(ddu_min=lo_new, ddu_max=hi_new), binding=binding, empty=empty)


def ramp_duration(ddu, jerk_lo, jerk_hi):
    """Duration of the ramp ü → 0 with the jerk (jerk_lo, jerk_hi), at most ANTICIPATION_MAX."""
    J = jnp.where(ddu > 0, -jerk_lo, jerk_hi)
    return jnp.minimum(jnp.abs(ddu) / jnp.maximum(J, 1e-9), ANTICIPATION_MAX)


def plan_ramp_jerk(scaler: Config, report: BoundsReport, ddu, rows, gammas, d_p, v_p, st_p) -> BoundsReport:
    """The jerk a ramp of ü to 0 can count on: ``BoundsReport.ramp_jerk``.

    The jerk-level rows are affine in ü, so the jerk interval is a concave function of ü
    (a max of affine lower ends, a min of upper ones) and its smallest authority over the
    ramp ü → 0 lies at one of its ends: now, or at ü = 0 — taken at the current state
    (offsets γ at ü = 0), at the predicted one (speed v_p, closed form) and at the speed the
    ramp ends with (v_p + ü·h/2, h = |ü|/J with the jerk J now). The ramp jerk keeps at
    least a tenth of the jerk bound, so that a closing row slows the ramp but does not
    stall it. The speed changes during the ramp, so the least authority can lie inside it;
    the look-ahead's ramp plan reads the rows there (:func:`~jaxscale.bounds._lookahead.ramp_plan`).
    """
    b = report.bounds
    now = intersect([r._replace(d=g) for r, g in zip(rows, gammas, strict=True)])
    ahead, _ = jerk_rows_at(scaler, d_p, jnp.maximum(v_p, 0.0), st_p)
    pred = intersect(ahead)
    # ... and at the speed the ramp ends with, ü·|ü|/(2J) on from v_p with the jerk J now
    # (a torque-rate row's authority can shrink as u̇ rises over the ramp)
    v_end = jnp.maximum(v_p + 0.5 * ddu * ramp_duration(ddu, b.dddu_min, b.dddu_max), 0.0)
    at_end, _ = jerk_rows_at(scaler, d_p, v_end, st_p)
    end = intersect(at_end)
    lo, hi = b.dddu_min, b.dddu_max
    for iv in (now, pred, end):
        lo = jnp.where(iv.empty, lo, jnp.maximum(lo, iv.lo))
        hi = jnp.where(iv.empty, hi, jnp.minimum(hi, iv.hi))
    lo = jnp.where(ddu > 0, jnp.minimum(lo, 0.1 * b.dddu_min), b.dddu_min)
    hi = jnp.where(ddu < 0, jnp.maximum(hi, 0.1 * b.dddu_max), b.dddu_max)
    return report._replace(ramp_jerk=Limit(lo, hi))
