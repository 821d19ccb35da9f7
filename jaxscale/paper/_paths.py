"""The paths of the source documents: the paper's ellipse (41) for the RP robot and the
thesis' Paths 2 and 3 (bound-scaling, two joints)."""

from __future__ import annotations

import math

import jax.numpy as jnp

from ..path import Path


def _ellipse_fn(u, params):
    a, b = params["a"], params["b"]
    c, s = jnp.cos(u), jnp.sin(u)
    # Continuous angle of (a cos u, b sin u): u + arg((a cos u + i b sin u) e^{-iu}).
    theta = u + jnp.arctan2((b - a) * s * c, a * c * c + b * s * s)
    radius = jnp.sqrt((a * c) ** 2 + (b * s) ** 2)
    return jnp.stack([theta, radius], axis=-1)


def rp_ellipse(a: float = 0.4, b: float = 0.8) -> Path:
    """The paper's path (41) for the RP robot: the tool traces (a cos u, b sin u), u ∈ [0, 2π].

    q = [θ₁, d₂] = [atan2(b sin u, a cos u) (unwrapped), √(a² cos² u + b² sin² u)].
    """
    return Path(_ellipse_fn, {"a": jnp.asarray(a), "b": jnp.asarray(b)}, jnp.asarray(2 * math.pi))


def _thesis2_fn(u, params):
    t0, a, b = params["theta0"], params["a"], params["b"]
    w = 2.0 * jnp.pi * u
    return t0 + jnp.stack([a * jnp.cos(w) + b * jnp.cos(3 * w), a * jnp.sin(w) + b * jnp.sin(3 * w)], -1)


def _thesis3_fn(u, params):
    t0, a = params["theta0"], params["a"]
    w = 2.0 * jnp.pi * u
    return t0 + jnp.stack([a * jnp.cos(w), a * jnp.sin(2 * w)], -1)


def thesis_path2(a_deg: float = 25.0, b_deg: float = 1.0) -> Path:
    """Thesis Path 2 (docs/theory/formulation.md §6), radians, u ∈ [0, 1]."""
    d = math.pi / 180.0
    params = {"theta0": jnp.asarray([8.0 * d, 3.0 * d]), "a": jnp.asarray(a_deg * d), "b": jnp.asarray(b_deg * d)}
    return Path(_thesis2_fn, params, jnp.asarray(1.0))


def thesis_path3(a_deg: float = 20.0) -> Path:
    """Thesis Path 3 (docs/theory/formulation.md §6), radians, u ∈ [0, 1]."""
    d = math.pi / 180.0
    params = {"theta0": jnp.asarray([8.0 * d, 3.0 * d]), "a": jnp.asarray(a_deg * d)}
    return Path(_thesis3_fn, params, jnp.asarray(1.0))
