"""The constraint-source interface and the sources of a configuration.

A constraint source is one kind of limit (the path's own, the joints', the tool frame's,
torque, torque rate). Each gives

- ``rows(at)``: its rows of the three levels (x = u̇, ü, u⃛) at a point of the path and a
  state (u̇, ü) (:class:`At`), and
- ``jerk_rows_at_speed(d, v, st)``: its jerk-level rows at a speed v in closed form, as
  affine functions of ü: the rows with their offset at ü = 0, and the offsets' ü-slopes β
  (what the jerk authority, the predictive end rows and the look-ahead read).

Rows of a source that needs the model's torque terms are left out where an :class:`At`
carries none (the velocity level, which they do not bound). The estimator loops over
``sources(config)``; a new kind of limit is one module with one source class, added there.
"""

from __future__ import annotations

from typing import Protocol

import jax
import jax.numpy as jnp

from ._config import Config
from ._joint import JointSource
from ._levels import At, Levels
from ._limits import scaled
from ._path_limits import PathSource
from ._rows import Rows
from ._tool import ToolSource
from ._torque import (
    TorqueSource,
    TorqueTerms,
    rate_at_speed,
    speed_terms,
    torque_at_speed,
    torque_terms,
    with_friction_band,
)
from ._torque_rate import TorqueRateSource

Array = jax.Array


class Source(Protocol):
    """One kind of limit, as rows (see the module docstring).

    ``needs_terms``: its rows read the model's torque terms (``At.terms``); ``needs_rate``:
    also their rate b2. A source stored in a configuration (``Scaler.constraints``) is a
    pytree (e.g. a dataclass registered with ``jax.tree_util.register_dataclass``).
    """

    needs_terms: bool
    needs_rate: bool

    def rows(self, at: At) -> Levels: ...

    def jerk_rows_at_speed(self, d, v, st) -> list[tuple[Rows, Array]]: ...


def sources(cfg: Config) -> list[Source]:
    """The constraint sources of a configuration, in the order their rows are intersected
    (the first binding row wins a tie): path, joint, tool, torque, torque rate, then the
    configuration's own ``constraints``. ψ scales the built-in velocity limits (the path's
    u̇, the joints' q̇, the tool's twist)."""
    est = cfg.estimator
    lim, psi = est.limits, est.psi
    out: list[Source] = [PathSource(est.path_limits._replace(du=scaled(est.path_limits.du, psi))),
                         JointSource(lim._replace(qd=scaled(lim.qd, psi)))]
    if est.tool_limits is not None:
        out.append(ToolSource(est.tool_limits._replace(v=scaled(est.tool_limits.v, psi))))
    if est.robot is not None and lim.tau is not None:
        out.append(TorqueSource(est.robot, lim.tau))
    if est.robot is not None and lim.taud is not None:
        out.append(TorqueRateSource(est.robot, lim.taud))
    return out + list(est.constraints)


def gather(srcs: list[Source], at: At) -> Levels:
    """The rows of every source at ``at``, level by level, in the sources' order."""
    vel, acc, jerk = [], [], []
    for s in srcs:
        lv = s.rows(at)
        vel, acc, jerk = vel + lv.vel, acc + lv.acc, jerk + lv.jerk
    return Levels(vel, acc, jerk)


def jerk_rows_at_speed(srcs: list[Source], d, v, st) -> tuple[list[Rows], list[Array]]:
    """Every source's jerk-level rows at speed v in closed form: (rows with their offset at
    ü = 0, the offsets' ü-slopes β). The path's row comes first, the torque rate's last."""
    pairs = [p for s in srcs for p in s.jerk_rows_at_speed(d, v, st)]
    return [r for r, _ in pairs], [b for _, b in pairs]


def model_terms(cfg: Config, d, du, ddu, st, rate: bool = True) -> TorqueTerms | None:
    """The torque terms at (u̇, ü) in model-based mode, in closed form from the speed terms
    ``st`` at d: τ = a1·ü + a2(u̇) and (``rate`` and ``st`` with u-derivatives)
    τ̇ = a1·u⃛ + β(u̇)·ü + γ(u̇) (:func:`torque_at_speed`, :func:`rate_at_speed`), the a1, a2,
    b2 of (22)–(31) without an inverse-dynamics evaluation, with the friction's range
    (:func:`~jaxscale.bounds.friction_band`). None where ``st`` is None."""
    if st is None:
        return None
    a2 = torque_at_speed(cfg.estimator.robot, st, d, du)
    b2 = jnp.zeros_like(a2)
    if rate and st.da1 is not None:
        beta, gamma = rate_at_speed(cfg.estimator.robot, st, d, du)
        b2 = beta * ddu[..., None] + gamma
    return with_friction_band(cfg.estimator.robot, TorqueTerms(st.a1, a2, b2), d.f1 * du[..., None])


def model_levels(cfg: Config, d, du, ddu, st):
    """Rows of the three levels at d and (u̇, ü) in model-based mode (torque terms from the
    speed terms ``st``), and the torque terms: (vel, acc, jerk, terms)."""
    terms = model_terms(cfg, d, du, ddu, st)
    rate = st is not None and st.da1 is not None
    return (*gather(sources(cfg), At(d, du, ddu, terms, rate)), terms)


def levels(cfg: Config, d, du, ddu, measurement, rate: bool = True):
    """Rows of the three levels at d and (u̇, ü), the torque terms by the robot's inverse
    dynamics (controller mode with a ``measurement``): (vel, acc, jerk, terms).

    ``rate=False``: the caller discards the jerk level; the torque-rate jvp is skipped.
    """
    srcs, terms, rate_ = sources(cfg), None, False
    if cfg.estimator.robot is not None and any(s.needs_terms for s in srcs):
        rate_ = rate and any(s.needs_rate for s in srcs)
        terms = torque_terms(cfg.estimator.robot, d, du, ddu, measurement, rate=rate_)
    return (*gather(srcs, At(d, du, ddu, terms, rate_)), terms)


def speed_terms_pair(scaler: Config, d0, d1):
    """The speed terms at d0 and at d1, in one batched evaluation (one copy in the program)."""
    if not has_speed_terms(scaler):
        return None, None
    both = jax.tree.map(lambda a, b: jnp.stack([a, b]), d0, d1)
    st = jax.vmap(lambda x: speed_terms_of(scaler, x))(both)
    return jax.tree.map(lambda x: x[0], st), jax.tree.map(lambda x: x[1], st)


def has_speed_terms(scaler: Config) -> bool:
    """Whether some source reads the model's torque terms (then the speed terms are computed)."""
    return scaler.estimator.robot is not None and any(s.needs_terms for s in sources(scaler))


def speed_terms_of(scaler: Config, d):
    """The speed terms at d (with their u-derivatives where a source reads the torque rate),
    None where no source reads torque terms."""
    srcs = sources(scaler)
    if scaler.estimator.robot is not None and any(s.needs_terms for s in srcs):
        return speed_terms(scaler.estimator.robot, d, rate=any(s.needs_rate for s in srcs))
    return None
