"""Argument checks at the Python boundary: errors name the offending argument."""

from __future__ import annotations

import jax
import numpy as np


def concrete(x) -> bool:
    """True when no leaf of ``x`` is a tracer (the check can read its values)."""
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(x))


def check_finite(name: str, x) -> None:
    """Raise a ValueError naming ``name`` if a concrete ``x`` holds NaN or inf.

    Args:
      name: the argument's name, as the caller knows it.
      x: a pytree of numbers (checked only when concrete, i.e. outside ``jit``).
    """
    if concrete(x):
        for leaf in jax.tree.leaves(x):
            if not np.all(np.isfinite(np.asarray(leaf, dtype=float))):
                raise ValueError(f"{name}: contains NaN or inf")
