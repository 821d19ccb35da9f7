"""Where a constraint source's rows are taken (:class:`At`) and what it gives (:class:`Levels`)."""

from __future__ import annotations

from typing import Any, NamedTuple

import jax

from ._rows import Rows

Array = jax.Array


class At(NamedTuple):
    """Where a source's rows are taken: path derivatives ``d`` at u, the state (u̇, ü), the
    model's torque terms there (None: none given) and whether they hold the rate b2."""

    d: object  # PathDerivatives
    du: Array
    ddu: Array
    terms: Any = None  # TorqueTerms
    rate: bool = False


class Levels(NamedTuple):
    """Rows of the three levels: x = u̇ (velocity), ü (acceleration), u⃛ (jerk)."""

    vel: list[Rows]
    acc: list[Rows]
    jerk: list[Rows]
