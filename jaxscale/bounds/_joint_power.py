"""Constraint source: joint mechanical power P = τ·q̇, joint by joint, within [lo, hi] (W).

With the model's torque τ = a1·ü + a2 along the path (paper (22)) and q̇ = f'·u̇, the power
of joint j is P_j = (a1_j·f'_j·u̇)·ü + a2_j·f'_j·u̇: affine in ü at a given u̇, a row of the
acceleration level (negative P: the joint brakes the load, bounded by lo). Opt-in:
``Scaler(..., robot=robot, constraints=(JointPowerSource(limit(-P, P)),))``.
"""

from __future__ import annotations

import dataclasses
from typing import ClassVar

import jax

from ._levels import At, Levels
from ._limits import Limit
from ._rows import Kind, Rows


@dataclasses.dataclass(frozen=True)
class JointPowerSource:
    """Rows lo ≤ (a1·f'·u̇)·ü + a2·f'·u̇ ≤ hi per joint (binding kind POWER); no jerk rows.

    ``limit``: a :class:`Limit` of shape () or (n_joints,), in the model's power unit
    (W for N·m and rad/s). The rows read the model's torque terms: the scaler needs a robot.
    """

    limit: Limit
    needs_terms: ClassVar[bool] = True
    needs_rate: ClassVar[bool] = False

    def rows(self, at: At) -> Levels:
        if at.terms is None:
            return Levels([], [], [])
        fv = at.d.f1 * at.du[..., None]
        return Levels([], [Rows(Kind.POWER, at.terms.a1 * fv, at.terms.a2 * fv, self.limit.lo, self.limit.hi)], [])

    def jerk_rows_at_speed(self, d, v, st):
        return []


jax.tree_util.register_dataclass(JointPowerSource, data_fields=["limit"], meta_fields=[])
