"""Global bound-scaling: ψ adapted over repeated executions of a cyclic path (thesis §2.4.2).

The thesis scales the user velocity limits by a global factor ψ ∈ (0, 1] and adapts it
from one execution of a cyclic path to the next; it converged to 0.47 on its Path 1 and
0.18 on Path 3, "in order to guarantee U⁻ < 0 < U⁺" with thresholds Ũ on the jerk bounds
and S̃ on the acceleration bounds. The thesis gives no update law; this module's is:

- one execution (a *cycle*) is a :func:`~jaxscale.scale` run of the path with the current
  ψ; :func:`check_cycle` calls it *clean* when it finished the path, no bound interval was
  empty, no sampled joint (or torque) limit was exceeded, and the filter kept authority
  min(−U⁻, U⁺) ≥ Ũ and min(−S⁻, S⁺) ≥ S̃ at every sample before the end;
- ψ grows by ``grow`` after a clean cycle and shrinks by ``shrink`` after a failed one until
  both a clean and a failed value are known; from then on the next ψ is the midpoint of the
  largest clean and the smallest failed value (a bisection over executions), and ψ stops
  when that bracket is narrower than ``tol``. The edge found is the largest clean ψ; the
  result is that value times (1 − ``backoff``) if some ψ failed: at the edge, whether a run stays
  clean depends on rounding (measured on thesis Path 3: the same ψ clean in one
  compilation, four empty samples in another), so the adaptation steps back from it.

Each cycle is one compiled call (ψ is traced): the Python loop runs on the host between
executions, as the adaptation would between revolutions of a real robot.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..closedloop._simulate import _violation
from ..scaler import Scaler, Trajectory, scale, with_estimator
from ..timelaw import TimeLaw

Array = jax.Array


class CycleCheck(NamedTuple):
    """Summary of one execution (arrays; scalars when unbatched)."""

    finished: Array
    empty: Array  # some bound interval empty before the end
    excess: Array  # worst sampled excess over a joint/torque limit, as a fraction of its range
    jerk_authority: Array  # min over the run of min(−U⁻, U⁺)
    acc_authority: Array  # min over the run of min(−S⁻, S⁺)
    traversal_time: Array


def _excess(x, lim, mask):
    """Worst excess over ``lim`` (fraction of its range) of the samples where ``mask``."""
    return jnp.max(jnp.where(mask, _violation(x, lim), 0.0))


def check_cycle(scaler: Scaler, trajectory: Trajectory) -> CycleCheck:
    """What an execution did: finished, empty intervals, sampled limit excess, authorities.

    Samples from the first one at the path end on are left out (the motion has stopped).
    """
    s = trajectory.samples
    moving = ~s.done
    lim = scaler.estimator.limits
    ex = jnp.stack([
        _excess(s.dq, lim.qd, moving), _excess(s.ddq, lim.qdd, moving), _excess(s.dddq, lim.qddd, moving),
        *([] if s.extra is None else [_excess(s.extra.tau, lim.tau, moving), _excess(s.extra.dtau, lim.taud, moving)]),
    ])
    b = s.bounds
    big = jnp.asarray(jnp.inf, s.u.dtype)
    jerk = jnp.min(jnp.where(moving, jnp.minimum(-b.dddu_min, b.dddu_max), big))
    acc = jnp.min(jnp.where(moving, jnp.minimum(-b.ddu_min, b.ddu_max), big))
    return CycleCheck(jnp.any(s.done), jnp.any(s.empty & moving[:, None]), jnp.max(ex), jerk, acc,
                      trajectory.traversal_time)


def is_clean(check: CycleCheck, jerk_threshold: float, acc_threshold: float, tol: float = 1e-6) -> bool:
    """The thesis' condition for raising ψ: finished, consistent, within limits, authority kept."""
    return bool(check.finished and not check.empty and check.excess <= tol
                and check.jerk_authority > jerk_threshold and check.acc_authority > acc_threshold)


@dataclasses.dataclass
class PsiAdaptation:
    """History of an adaptation: one entry per execution."""

    psi: list[float]
    clean: list[bool]
    checks: list[CycleCheck]
    edge: float  # the largest clean ψ (0.0 if none was clean)
    converged: float  # edge·(1 − backoff) (the edge itself if no ψ failed): the ψ to use


def adapt_psi(scaler: Scaler, time_law: TimeLaw, n_steps: int, *, psi0: float = 1.0, cycles: int = 12,
              jerk_threshold: float = 0.0, acc_threshold: float = 0.0, grow: float = 1.25,
              shrink: float = 0.5, tol: float = 0.02, backoff: float = 0.05, log=None) -> PsiAdaptation:
    """Adapt ψ over up to ``cycles`` executions of ``time_law`` along ``scaler.path``.

    ``jerk_threshold`` Ũ and ``acc_threshold`` S̃ are in the units of u⃛ and ü (the thesis
    used Ũ = 20, S̃ = 15 for its paths; they scale with the path's parametrisation). The
    default 0 asks for U⁻ < 0 < U⁺ and S⁻ < 0 < S⁺ throughout. Returns the history and the
    converged ψ.
    """
    if not 0.0 <= backoff < 1.0:
        raise ValueError(f"backoff: must lie in [0, 1), got {backoff}")
    for name, v, lo, hi in (("psi0", psi0, 0.0, 1.0), ("shrink", shrink, 0.0, 1.0), ("tol", tol, 0.0, 1.0)):
        if not (lo < v <= hi) or (name == "shrink" and v == 1.0):
            raise ValueError(f"{name}: must lie in ({lo}, {hi}{')' if name == 'shrink' else ']'}, got {v}")
    if not grow > 1.0:
        raise ValueError(f"grow: must be > 1, got {grow}")
    if not (isinstance(cycles, int) and cycles >= 1):
        raise ValueError(f"cycles: must be a positive int, got {cycles!r}")

    @jax.jit
    def run(psi):
        sc = with_estimator(scaler, psi=psi)
        return check_cycle(sc, scale(sc, time_law, n_steps))

    psi, good, bad = float(psi0), None, None
    hist = PsiAdaptation([], [], [], 0.0, 0.0)
    for k in range(cycles):
        chk = jax.tree.map(np.asarray, run(jnp.asarray(psi)))
        ok = is_clean(chk, jerk_threshold, acc_threshold)
        hist.psi.append(psi)
        hist.clean.append(ok)
        hist.checks.append(chk)
        if log is not None:
            log(f"  cycle {k}: ψ = {psi:.4f} {'clean' if ok else 'failed'} (T = {float(chk.traversal_time):.3f} s, "
                f"excess {float(chk.excess):.2e}, empty {bool(chk.empty)}, min(−U⁻, U⁺) = "
                f"{float(chk.jerk_authority):.3g}, min(−S⁻, S⁺) = {float(chk.acc_authority):.3g})")
        if ok:
            good = psi if good is None else max(good, psi)
        else:
            bad = psi if bad is None else min(bad, psi)
        if good is not None and good >= 1.0:
            break
        if good is not None and bad is not None:
            if bad - good < tol:
                break
            psi = 0.5 * (good + bad)
        elif good is not None:
            psi = min(1.0, psi * grow)
        else:
            psi = psi * shrink
    hist.edge = 0.0 if good is None else good
    hist.converged = hist.edge * (1.0 if bad is None else 1.0 - backoff)
    return hist
