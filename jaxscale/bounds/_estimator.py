"""The bounds estimator (paper Fig. 2): limits → bounds R±, S±, U± on u̇, ü, u⃛ at one state."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..path import PathDerivatives, path_derivatives
from ._authority import jerk_authority
from ._config import Config
from ._feasibility import feasible_speed
from ._kinematic import kinematic_levels
from ._lookahead import lookahead
from ._predictive import crossed_rows, end_rows
from ._rows import BoundsReport, Kind, Rows, lower_du_max, report_of
from ._torque import TorqueTerms, levels, model_levels, speed_terms_of, speed_terms_pair, torque_rows


class Estimate(NamedTuple):
    """What :func:`estimate_bounds` returns."""

    report: BoundsReport  # the bounds, their binding rows, empty flags, the ramp jerk, the watch point
    derivatives: PathDerivatives  # f, f', f'', f''' at the current u
    torques: TorqueTerms | None  # τ = a1·ü + a2, τ̇ = a1·u⃛ + b2 at the current state (None: no torque rows)


def estimate_bounds(scaler: Config, u, du, ddu, measurement=None, watch=None):
    """Bounds estimator at the state (u, u̇, ü): (BoundsReport, PathDerivatives, extras).

    Velocity and acceleration rows are taken at the predicted next state when
    ``scaler.predictive``; jerk rows at the current state, where the jerk is applied, and
    (predictive) also at the end of the period (:func:`end_rows`).
    In controller mode (``measurement`` given) the predicted rows keep the measurement:
    they describe the torque the controller commands at t_k for the set-point u_{k+1}
    (see :mod:`jaxscale._simulate`). ``watch``: the look-ahead's watch point from the
    last step's report (``BoundsReport.watch``; None: none).
    """
    discrete = (scaler.predictive and measurement is not None and measurement.tau_prev is not None
                and scaler.robot is not None and scaler.limits.taud is not None)
    d = path_derivatives(scaler.path, u)
    d_vel = d  # path derivatives where the velocity and acceleration rows are taken
    if scaler.predictive:
        T = scaler.dt
        d_vel = path_derivatives(scaler.path, u + T * du + T * T / 2.0 * ddu)
        du_p = du + T * ddu
    if measurement is None and scaler.predictive:
        # model-based: the speed terms at t_k and t_{k+1} in one batched evaluation; every row
        # at t_k (τ, τ̇ and their ü-slopes for the jerk margin) follows in closed form
        st_k, st = speed_terms_pair(scaler, d, d_vel)
    else:
        st = st_k = speed_terms_of(scaler, d_vel)

    def levels_k(a):  # the rows at t_k as functions of ü
        if measurement is None:
            return model_levels(scaler, d, du, a, st_k)
        return levels(scaler, d, du, a, measurement, rate=not discrete)

    vel, acc, jerk, extra = levels_k(ddu)
    if scaler.predictive:

        def pred_levels(v):
            if measurement is None:  # model-based: τ at speed v in closed form from the speed terms
                _, vel_v, acc_v, _ = kinematic_levels(scaler, d_vel, v, ddu)
                return vel_v, acc_v + torque_rows(scaler, d_vel, v, st), None
            vel_v, acc_v, _, pred_v = levels(scaler, d_vel, v, ddu, measurement, rate=False)
            return vel_v, acc_v, pred_v

        vel, acc, pred = pred_levels(du_p)

        # u̇_{k+1} = u̇ + T·ü + T/2·(ü_{k+1} − ü) depends on ü_{k+1}, the variable these rows
        # bound: linearise each row's d in it (∂d/∂u̇ by one jvp), so the rows are exact to
        # first order even when the jerk is large (as with torque-only limits).
        def acc_d(v):
            _, acc_v, pred_v = pred_levels(v)
            return [r.d for r in acc_v], (pred_v.a2 if discrete else None)

        _, (dd, da2) = jax.jvp(acc_d, (du_p,), (jnp.ones_like(du_p),))
        h = 0.5 * T
        acc = [r._replace(c=r.c + h * g, d=r.d - h * g * ddu[..., None]) for r, g in zip(acc, dd, strict=True)]
        if discrete:
            # (τ_k − τ_{k−1})/T with τ_k = a1·(ü_k + T·u⃛) + a2(u̇_p + T²/2·u⃛), linear in u⃛
            taud = scaler.limits.taud
            c = pred.a1 + h * da2
            d_rate = (pred.a1 * ddu[..., None] + pred.a2 - measurement.tau_prev) / T
            jerk = jerk + [Rows(Kind.TORQUE_RATE, c, d_rate, taud.lo, taud.hi)]
    jerk_end = []
    if scaler.predictive:
        # model-based torque-rate row at t_{k+1}; in controller mode only the kinematic one
        st_end = st if measurement is None else None
        jerk_end = end_rows(scaler, d_vel, du_p, ddu, st_end, T)
        terms = (extra, st) if measurement is None else None
        jerk_end = jerk_end + crossed_rows(scaler, d, d_vel, du, du_p, ddu, terms, T)
    report = report_of(vel, acc, jerk + jerk_end)
    report = jerk_authority(scaler, levels_k, du, ddu, discrete, jerk, report, d_vel, st)
    v_feas = feasible_speed(scaler, d_vel, report.bounds.du_max, st=st)
    report = lower_du_max(report, v_feas, Kind.FEASIBILITY)
    if scaler.lookahead_points > 0:
        report = lookahead(scaler, u, du, ddu, report, d_vel, st, watch)
    return Estimate(report, d, extra)
