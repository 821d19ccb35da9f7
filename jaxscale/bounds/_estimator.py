"""The bounds estimator (paper Fig. 2): limits → bounds R±, S±, U± on u̇, ü, u⃛ at one state,
a chain of stages each ``report = stage(config, point, report)``."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..path import PathDerivatives
from ._authority import jerk_authority
from ._config import Config, LookaheadState
from ._feasibility import feasibility
from ._levels import At
from ._lookahead import lookahead
from ._point import Point, point
from ._predictive import crossed_rows, end_rows
from ._rows import BoundsReport, Kind, Rows, report_of
from ._sources import gather, levels, model_terms, sources
from ._torque import TorqueTerms


class Estimate(NamedTuple):
    """What :func:`estimate_bounds` returns."""

    report: BoundsReport  # the bounds, their binding rows, empty flags, the ramp jerk, the watch point
    derivatives: PathDerivatives  # f, f', f'', f''' at the current u
    torques: TorqueTerms | None  # τ = a1·ü + a2, τ̇ = a1·u⃛ + b2 at the current state (None: no torque rows)


def estimate_bounds(scaler: Config, u, du, ddu, measurement=None, lookahead_state=None) -> Estimate:
    """Bounds estimator at the state (u, u̇, ü), paper (32)–(39) with the safety stages.

    Args:
      scaler: the configuration (:class:`~jaxscale.Scaler`): path, control period and the
        estimator (:class:`~jaxscale.bounds.BoundsEstimator`: limits, ψ, robot and the
        options of each stage).
      u: the filter's state at t_k: u,
      du: u̇,
      ddu: ü.
      measurement: controller mode (:class:`~jaxscale.dynamics.Measurement`); the torque
        rows then describe the torque the controller commands at t_k for the set-point
        u_{k+1} (:mod:`jaxscale.closedloop`). None: model-based.
      lookahead_state: the look-ahead's state (:class:`~jaxscale.bounds.LookaheadState`: the
        watch point from the last step's report and the path's plan; None: neither).

    Returns:
      :class:`Estimate`: the report, the path derivatives at u and the torque terms at t_k.
    """
    la = LookaheadState(None, None) if lookahead_state is None else lookahead_state
    pt = point(scaler, u, du, ddu, measurement, la.watch, la.plan)
    report = rows(scaler, pt)
    report = jerk_authority(scaler, pt, report)
    report = feasibility(scaler, pt, report)
    if scaler.estimator.lookahead.points > 0:
        report = lookahead(scaler, pt, report)
    return Estimate(report, pt.d, pt.terms)


def rows(scaler: Config, pt: Point, report: BoundsReport | None = None) -> BoundsReport:
    """The bounds (37)–(39) of every source's rows, with their binding rows and empty flags.

    Velocity and acceleration rows are taken at the predicted next state when
    ``scaler.estimator.predictive`` (the state these bounds constrain), linearised in ü_{k+1}; jerk
    rows at the current state, where the jerk is applied, and (predictive) also at the end
    of the period (:func:`end_rows`) and at each end with the other's f''' (:func:`crossed_rows`).
    Not predictive: all rows at the current state (the paper's choice). ``report`` is not
    read (the first stage).
    """
    vel, acc, jerk = pt.now
    if scaler.estimator.predictive:
        T, d_vel, du_p, ddu, st, measurement = scaler.dt, pt.d_p, pt.du_p, pt.ddu, pt.st_p, pt.measurement

        def pred_levels(v):
            if measurement is None:  # model-based: τ at speed v in closed form from the speed terms
                terms = model_terms(scaler, d_vel, v, ddu, st, rate=False)
                lv = gather(sources(scaler), At(d_vel, v, ddu, terms))
                return lv.vel, lv.acc, None
            vel_v, acc_v, _, pred_v = levels(scaler, d_vel, v, ddu, measurement, rate=False)
            return vel_v, acc_v, pred_v

        vel, acc, pred = pred_levels(du_p)

        # u̇_{k+1} = u̇ + T·ü + T/2·(ü_{k+1} − ü) depends on ü_{k+1}, the variable these rows
        # bound: linearise each row's d in it (∂d/∂u̇ by one jvp), so the rows are exact to
        # first order even when the jerk is large (as with torque-only limits).
        def acc_d(v):
            _, acc_v, pred_v = pred_levels(v)
            return [r.d for r in acc_v], (pred_v.a2 if pt.discrete else None)

        _, (dd, da2) = jax.jvp(acc_d, (du_p,), (jnp.ones_like(du_p),))
        h = 0.5 * T
        acc = [r._replace(c=r.c + h * g, d=r.d - h * g * ddu[..., None]) for r, g in zip(acc, dd, strict=True)]
        if pt.discrete:
            # (τ_k − τ_{k−1})/T with τ_k = a1·(ü_k + T·u⃛) + a2(u̇_p + T²/2·u⃛), linear in u⃛
            taud = scaler.estimator.limits.taud
            c = pred.a1 + h * da2
            d_rate = (pred.a1 * ddu[..., None] + pred.a2 - measurement.tau_prev) / T
            jerk = jerk + [Rows(Kind.TORQUE_RATE, c, d_rate, taud.lo, taud.hi)]
        # model-based torque-rate row at t_{k+1}; in controller mode only the kinematic one
        st_end = st if measurement is None else None
        jerk = jerk + end_rows(scaler, d_vel, du_p, ddu, st_end, T)
        terms = (pt.terms, st) if measurement is None else None
        jerk = jerk + crossed_rows(scaler, pt.d, d_vel, pt.du, du_p, ddu, terms, T)
    return report_of(vel, acc, jerk)
