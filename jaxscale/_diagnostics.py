"""Infeasibility diagnosis (issue 8): when, which joint, which limit, and what the scaler did."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._bounds import Kind

LEVELS = ("velocity", "acceleration", "jerk")
_SYMBOL = (("R⁻", "R⁺"), ("S⁻", "S⁺"), ("U⁻", "U⁺"))
ACTION = (
    "the filter used the midpoint of [R⁺, R⁻] as both velocity bounds",
    "the scaler applied min(S⁺, 0) to both sides: it brakes (never a forced acceleration)",
    "the filter used the midpoint of [U⁺, U⁻] as both jerk bounds",
)


class Event(NamedTuple):
    """One run of consecutive samples with an empty interval at one level."""

    level: str  # "velocity", "acceleration" or "jerk"
    t_first: float
    t_last: float
    n_samples: int
    lower: tuple[str, int]  # (limit kind, joint) that set the lower bound at t_first (−1: none / path)
    upper: tuple[str, int]
    gap: float  # max over the run of lower − upper
    action: str

    def __str__(self) -> str:
        lo, hi = _SYMBOL[LEVELS.index(self.level)]
        return (f"{self.level} interval empty ({lo} > {hi} by up to {self.gap:.3g}) for {self.n_samples} samples, "
                f"t = {self.t_first:.4f} … {self.t_last:.4f} s: {lo} from {self.lower[0]} (joint {self.lower[1]}), "
                f"{hi} from {self.upper[0]} (joint {self.upper[1]}); {self.action}")


def _kind(k: int) -> str:
    try:
        return Kind(int(k)).name.lower()
    except ValueError:
        return f"kind {int(k)}"


def diagnose(trajectory) -> list[Event]:
    """Events of empty bound intervals in an unbatched :class:`~jaxscale.Trajectory`.

    Samples after u reached the path end are ignored. An empty list: the bounds were
    consistent at every sample.
    """
    s = trajectory.samples
    empty = np.asarray(s.empty, bool)
    if empty.ndim != 2:
        raise ValueError(f"trajectory: expected one unbatched run (empty of shape (n, 3)), got {empty.shape}")
    t = np.asarray(s.t)
    moving = ~np.asarray(s.done, bool)
    b = s.bounds
    pairs = ((b.du_min, b.du_max), (b.ddu_min, b.ddu_max), (b.dddu_min, b.dddu_max))
    kind, joint = np.asarray(s.binding.kind), np.asarray(s.binding.joint)
    events = []
    for lev in range(3):
        e = empty[:, lev] & moving
        if not e.any():
            continue
        lo, hi = (np.asarray(x) for x in pairs[lev])
        idx = np.flatnonzero(e)
        starts = np.r_[idx[0], idx[1:][np.diff(idx) > 1]]
        ends = np.r_[idx[:-1][np.diff(idx) > 1], idx[-1]]
        for a, z in zip(starts, ends, strict=True):
            gap = float(np.max(lo[a:z + 1] - hi[a:z + 1]))
            events.append(Event(LEVELS[lev], float(t[a]), float(t[z]), int(z - a + 1),
                                (_kind(kind[a, 2 * lev]), int(joint[a, 2 * lev])),
                                (_kind(kind[a, 2 * lev + 1]), int(joint[a, 2 * lev + 1])), gap, ACTION[lev]))
    return sorted(events, key=lambda ev: ev.t_first)
