"""The point record: the state a step's bounds are estimated at, with what every stage of
the estimator reads, computed once."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax

from ..path import PathDerivatives, path_derivatives
from ._config import Config
from ._levels import Levels
from ._sources import levels, model_levels, speed_terms_of, speed_terms_pair
from ._torque import TorqueTerms

Array = jax.Array


class Point(NamedTuple):
    """The state (u, u̇, ü) at t_k and what the stages read at t_k and at the predicted t_{k+1}.

    ``d``/``st``: path derivatives and speed terms (model-based; None without torque rows)
    at u; ``d_p``/``st_p`` at the predicted u_{k+1} = u + T·u̇ + T²/2·ü, where the velocity
    and acceleration rows are taken (at u when not ``predictive``); ``du_p`` = u̇ + T·ü.
    ``now``: the rows of the three levels at t_k (the jerk rows are those the jerk applied
    over the period must meet); ``terms``: the torque terms there. ``measurement``: controller
    mode; ``discrete``: the torque-rate limit is the discrete row on (τ_k − τ_{k−1})/T.
    ``watch``: the look-ahead's watch point from the last step (None: none); ``plan``: the
    path's plan (:class:`~jaxscale.bounds.Plan`, None: none), both from the scaler's state.
    """

    u: Array
    du: Array
    ddu: Array
    d: PathDerivatives
    st: Any
    d_p: PathDerivatives
    st_p: Any
    du_p: Array
    now: Levels
    terms: TorqueTerms | None
    measurement: Any = None
    discrete: bool = False
    watch: Array | None = None
    plan: Any = None


def rows_now(cfg: Config, pt: Point, ddu) -> tuple[list, list, list, TorqueTerms | None]:
    """The rows of the three levels at t_k as functions of ü (the jerk authority's jvp), and
    the torque terms: model-based from the speed terms, in controller mode from the
    controller's law (without the continuous torque-rate row where the discrete one stands)."""
    if pt.measurement is None:
        return model_levels(cfg, pt.d, pt.du, ddu, pt.st)
    return levels(cfg, pt.d, pt.du, ddu, pt.measurement, rate=not pt.discrete)


def point(cfg: Config, u, du, ddu, measurement=None, watch=None, plan=None) -> Point:
    """The :class:`Point` of the state (u, u̇, ü): path derivatives at u and at the predicted
    u_{k+1} (``cfg.estimator.predictive``), the speed terms there (model-based: both in one batched
    evaluation; every row at t_k, τ, τ̇ and their ü-slopes, follows in closed form) and the
    rows at t_k."""
    discrete = (cfg.estimator.predictive and measurement is not None and measurement.tau_prev is not None
                and cfg.estimator.robot is not None and cfg.estimator.limits.taud is not None)
    T = cfg.dt
    d = path_derivatives(cfg.path, u)
    d_p = d
    if cfg.estimator.predictive:
        d_p = path_derivatives(cfg.path, u + T * du + T * T / 2.0 * ddu)
    if measurement is None and cfg.estimator.predictive:
        st, st_p = speed_terms_pair(cfg, d, d_p)
    else:
        st = st_p = speed_terms_of(cfg, d_p)
    pt = Point(u, du, ddu, d, st, d_p, st_p, du + T * ddu, Levels([], [], []), None, measurement, discrete, watch,
               plan)
    vel, acc, jerk, terms = rows_now(cfg, pt, ddu)
    return pt._replace(now=Levels(vel, acc, jerk), terms=terms)
