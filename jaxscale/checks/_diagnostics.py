"""Infeasibility diagnosis: when, which joint, which limit, and what the scaler did."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np
from jax.experimental import checkify

from ..bounds import Kind
from ..closedloop import Metrics
from ..closedloop._faults import FROZEN, LOST
from ..closedloop._simulate import clipped_torque

LEVELS = ("velocity", "acceleration", "jerk")
_SYMBOL = (("R⁻", "R⁺"), ("S⁻", "S⁺"), ("U⁻", "U⁺"))
ACTION = (
    "the filter used the midpoint of [R⁺, R⁻] as both velocity bounds",
    "the scaler applied min(S⁺, 0) to both sides: it brakes (never a forced acceleration)",
    "the filter used the midpoint of [U⁺, U⁻] as both jerk bounds",
)
ABOVE = "joint velocity above its limit"  # an Event's level (the limits fell below the state)
ABOVE_ACTION = ("the state was above the velocity limits (lowered online, e.g. ψ): the filter braked within "
                "S⁻, U⁻, keeping the other limits, until every joint was within its limit")
# a joint velocity beyond its limit by more than this fraction of the range counts as above it
# (in steady operation the predictive rows keep q̇ within ~1e-5 of the range at the samples)
ABOVE_TOL = 1e-4


class Event(NamedTuple):
    """One run of consecutive samples with an empty interval at one level, or (level
    ``"joint velocity above its limit"``) in which a joint velocity was beyond its limit; for
    the latter ``upper`` is the joint furthest beyond at the first sample and ``gap`` the
    largest excess over the run, a fraction of the limit's range."""

    level: str  # "velocity", "acceleration", "jerk" (empty interval) or "joint velocity above its limit"
    t_first: float
    t_last: float
    n_samples: int
    lower: tuple[str, int]  # (limit kind, joint) that set the lower bound at t_first (−1: none / path)
    upper: tuple[str, int]
    gap: float  # max over the run of lower − upper
    action: str
    joint_names: tuple[str, ...] | None = None  # the model's names for the joint numbers (None: "joint k")

    def joint(self, k: int) -> str:
        """The name of joint ``k`` as the model gives it (``joint k`` without names)."""
        if self.joint_names is not None and 0 <= k < len(self.joint_names):
            return repr(self.joint_names[k])
        return f"joint {k}"

    def bound_source(self, bound: tuple[str, int]) -> str:
        """``lower`` or ``upper`` as text: the limit kind and the joint it came from."""
        kind, k = bound
        return kind if k < 0 else f"{kind} ({self.joint(k)})"

    def __str__(self) -> str:
        if self.level == ABOVE:
            return (f"joint velocity above its limit by up to {self.gap:.3g} of the range for {self.n_samples} "
                    f"samples, t = {self.t_first:.4f} … {self.t_last:.4f} s, first {self.bound_source(self.upper)}; "
                    f"{self.action}")
        lo, hi = _SYMBOL[LEVELS.index(self.level)]
        return (f"{self.level} interval empty ({lo} > {hi} by up to {self.gap:.3g}) for {self.n_samples} samples, "
                f"t = {self.t_first:.4f} … {self.t_last:.4f} s: {lo} from {self.bound_source(self.lower)}, "
                f"{hi} from {self.bound_source(self.upper)}; {self.action}")


def _kind(k: int) -> str:
    try:
        return Kind(int(k)).name.lower()
    except ValueError:
        return f"kind {int(k)}"


def diagnose(trajectory, joint_names=None, *, limits=None, psi=1.0) -> list[Event]:
    """Events of an unbatched :class:`~jaxscale.Trajectory`: empty bound intervals and, given
    the ``limits``, stretches in which a joint velocity was beyond ψ times its limit by more
    than ABOVE_TOL of the range (``level`` ``"joint velocity above its limit"``: the transition
    after ψ or a limit was lowered online, docs/guide/online.md#limits-online).

    Samples after u reached the path end are ignored.

    Args:
      trajectory: the result of :func:`~jaxscale.scale` (or ``scale_to_end``), unbatched.
      joint_names: the joints' names for the messages, e.g. ``robot.joint_names``
        (None: ``joint k``, counted from 0).
      limits: the :class:`~jaxscale.JointLimits` whose velocity limits ``qd`` the samples'
        q̇ are checked against (None: not checked).
      psi: ψ at each sample (an array over the samples) or one value for the run.
    Returns:
      the events, by time; an empty list: the bounds were consistent at every sample.
    """
    names = None if joint_names is None else tuple(str(n) for n in joint_names)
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
        for a, z in _runs(e):
            gap = float(np.max(lo[a:z + 1] - hi[a:z + 1]))
            events.append(Event(LEVELS[lev], float(t[a]), float(t[z]), int(z - a + 1),
                                (_kind(kind[a, 2 * lev]), int(joint[a, 2 * lev])),
                                (_kind(kind[a, 2 * lev + 1]), int(joint[a, 2 * lev + 1])), gap, ACTION[lev], names))
    if limits is not None and limits.qd is not None:
        events.extend(_above(t, np.asarray(s.dq), moving, limits.qd, psi, names))
    return sorted(events, key=lambda ev: ev.t_first)


def _runs(mask):
    """(first, last) index of each run of consecutive True entries of ``mask``."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    starts = np.r_[idx[0], idx[1:][np.diff(idx) > 1]]
    ends = np.r_[idx[:-1][np.diff(idx) > 1], idx[-1]]
    return list(zip(starts, ends, strict=True))


def _above(t, dq, moving, qd, psi, names) -> list[Event]:
    """The "joint velocity above its limit" events: samples whose q̇ is beyond ψ·``qd``."""
    p = np.reshape(np.asarray(psi, float), (-1, 1)) if np.ndim(psi) else float(psi)
    lo, hi = p * np.asarray(qd.lo, float), p * np.asarray(qd.hi, float)
    ex = np.maximum(dq - hi, lo - dq) / (hi - lo)  # (samples, joints); < 0 within
    over = (np.max(ex, axis=1) > ABOVE_TOL) & moving
    out = []
    for a, z in _runs(over):
        out.append(Event(ABOVE, float(t[a]), float(t[z]), int(z - a + 1), ("none", -1),
                         ("velocity", int(np.argmax(ex[a]))), float(np.max(ex[a:z + 1])), ABOVE_ACTION, names))
    return out


class LoopEvent(NamedTuple):
    """One run of consecutive periods of a closed-loop run (:class:`~jaxscale.Signals`) in
    which something went wrong: a measurement lost or frozen (the loop's guard rejected it),
    the actuator clipping the commanded torque, or an empty bound interval."""

    kind: str  # "measurement lost", "measurement frozen", "torque clipped", "<level> interval empty"
    t_first: float
    t_last: float
    n_periods: int
    joints: tuple[str, ...]  # the joints concerned (clipped torques); () where the whole state is
    action: str

    def __str__(self) -> str:
        where = f" ({', '.join(self.joints)})" if self.joints else ""
        return (f"{self.kind}{where} for {self.n_periods} periods, t = {self.t_first:.4f} … {self.t_last:.4f} s; "
                f"{self.action}")


LOOP_ACTION = {
    "measurement lost": "the periods ran on the last set-point less the last accepted tracking error (the "
                        "feedback held) and the scaler braked toward a stop until measurements returned",
    "measurement frozen": "as for a lost measurement: the repeated value was rejected, the feedback held and "
                          "the scaler braked toward a stop",
    "torque clipped": "the plant applied its own limit instead of the commanded torque: the actuator is weaker "
                      "than the model the scaler plans with, so the path error grows",
}


def diagnose_loop(signals, joint_names=None, *, limits=None) -> list[LoopEvent]:
    """Events of an unbatched closed-loop run: when its measurements were rejected (lost or
    frozen, ``Signals.fault``), when the actuator clipped the commanded torque
    (``Signals.tau`` off ``Signals.tau_cmd`` by more than ``CLIP_TOL`` of the torque range, the
    periods :class:`~jaxscale.Metrics` counts as ``clipped``) and which joints, and when a
    bound interval was empty (``Signals.empty``). A bias on the measurements is not detectable from the signals
    and gives no event (docs/guide/closed_loop.md#faults).

    Args:
      signals: the recorded :class:`~jaxscale.Signals` of :func:`~jaxscale.simulate`
        (``record=True``), unbatched.
      joint_names: the joints' names for the messages (None: ``joint k``).
      limits: the scaler's :class:`~jaxscale.JointLimits` (``ClosedLoop.scaler.estimator.limits``), whose
        torque range sets the clipping tolerance, as in the run's metrics (None: 1e-9).
    Returns:
      the events, by time; an empty list: every measurement accepted, no torque clipped, no
      empty interval.
    """
    t = np.asarray(signals.t)
    fault = np.asarray(signals.fault)
    if t.ndim != 1:
        raise ValueError(f"signals: expected one unbatched run (t of shape (n,)), got {t.shape}")
    tau, cmd = np.asarray(signals.tau), np.asarray(signals.tau_cmd)
    n = tau.shape[-1]
    names = tuple(str(x) for x in joint_names) if joint_names is not None else tuple(f"joint {k}" for k in range(n))
    events = []
    for code, kind in ((LOST, "measurement lost"), (FROZEN, "measurement frozen")):
        events += [LoopEvent(kind, float(t[a]), float(t[z]), int(z - a + 1), (), LOOP_ACTION[kind])
                   for a, z in _runs(fault == code)]
    clipped = clipped_torque(tau, cmd, None if limits is None else limits.tau, np)
    for a, z in _runs(np.any(clipped, axis=1)):
        joints = tuple(names[j] for j in np.flatnonzero(np.any(clipped[a:z + 1], axis=0)))
        events.append(LoopEvent("torque clipped", float(t[a]), float(t[z]), int(z - a + 1), joints,
                                LOOP_ACTION["torque clipped"]))
    empty = np.asarray(signals.empty, bool)
    for lev in range(3):
        events += [LoopEvent(f"{LEVELS[lev]} interval empty", float(t[a]), float(t[z]), int(z - a + 1), (),
                             ACTION[lev]) for a, z in _runs(empty[:, lev])]
    return sorted(events, key=lambda ev: ev.t_first)


# --- checkify: the same flags as run-time errors, where the user asks for them ----------

def _first_check(mask, t, msg: str, **fmt) -> None:
    """``checkify.check`` that ``mask`` (runs × samples) is all False; the message gets the
    run index, the time (unless ``t`` is None) and ``fmt`` (arrays of the same shape) at the
    first True sample."""
    flat = jnp.reshape(mask, (-1,))
    i = jnp.argmax(flat)
    n = mask.shape[-1]
    at = {k: jnp.reshape(v, (-1,))[i] for k, v in fmt.items()}
    if t is not None:
        at["t"] = jnp.reshape(t, (-1,))[i]
    checkify.check(~jnp.any(flat), msg, run=i // n, **at)


def check_trajectory(trajectory, *, allow_empty: bool = False, require_finished: bool = False) -> None:
    """Turn a :class:`~jaxscale.Trajectory`'s flags into ``jax.experimental.checkify`` errors.

    Call it inside a function you transform with ``checkify.checkify`` (jit and vmap
    compose); ``err.throw()`` then raises on the first offending sample, naming the run (the
    flat index over any batch axes in front of time), the time and what went wrong:

    - a non-finite reference u_d (``Sample.bad[0]``; the scaler stopped at u),
    - a non-finite bound (``Sample.bad[1]``),
    - a non-finite u, its derivatives or q and its derivatives (never expected: a bug),
    - unless ``allow_empty``, an empty velocity, acceleration or jerk interval while moving,
      with the binding :class:`~jaxscale.Kind` and joint of both bounds
      (:func:`diagnose` lists every event of an unbatched run),
    - with ``require_finished``, a run that did not reach the path end.

    Without checkify the flags stay in the trajectory: ``any_bad``, ``any_empty``,
    ``traversal_time`` (inf if unfinished).
    """
    s = trajectory.samples
    t = jnp.asarray(s.t)
    n = t.shape[-1]
    runs = lambda x, *tail: jnp.reshape(jnp.asarray(x), (-1, n, *tail))  # noqa: E731
    t2 = runs(t)
    bad = runs(s.bad, 2)
    _first_check(bad[..., 0], t2, "non-finite reference u_d in run {run} at t = {t} s (the scaler stopped at u)")
    _first_check(bad[..., 1], t2, "non-finite bound in run {run} at t = {t} s")
    finite = jnp.ones(t2.shape, bool)
    for x in (s.u, s.du, s.ddu, s.dddu):
        finite &= jnp.isfinite(runs(x))
    for x in (s.q, s.dq, s.ddq, s.dddq):
        finite &= jnp.all(jnp.isfinite(runs(x, jnp.shape(x)[-1])), axis=-1)
    _first_check(~finite, t2, "non-finite u or q (or a derivative) in run {run} at t = {t} s")
    if not allow_empty:
        moving = ~runs(s.done)
        empty = runs(s.empty, 3)
        b = s.bounds
        pairs = ((b.du_min, b.du_max), (b.ddu_min, b.ddu_max), (b.dddu_min, b.dddu_max))
        kind, joint = runs(s.binding.kind, 6), runs(s.binding.joint, 6)
        for lev, (lo, hi) in enumerate(pairs):
            sym_lo, sym_hi = _SYMBOL[lev]
            _first_check(
                empty[..., lev] & moving, t2,
                f"{LEVELS[lev]} interval empty in run {{run}} at t = {{t}} s: {sym_lo} > {sym_hi} by {{gap}}; "
                f"{sym_lo} from limit kind {{kind_lo}} joint {{joint_lo}}, {sym_hi} from kind {{kind_hi}} "
                f"joint {{joint_hi}} (jaxscale.Kind; joint -1: none); {ACTION[lev]}",
                gap=runs(lo) - runs(hi), kind_lo=kind[..., 2 * lev], joint_lo=joint[..., 2 * lev],
                kind_hi=kind[..., 2 * lev + 1], joint_hi=joint[..., 2 * lev + 1])
    if require_finished:
        tt = jnp.reshape(jnp.asarray(trajectory.traversal_time), (-1, 1))
        last = runs(s.u)[:, -1:]
        _first_check(~jnp.isfinite(tt), t2[:, -1:],
                     "run {run} did not reach the path end: u = {u} at the last sample, t = {t} s", u=last)


_VIOLATIONS = tuple(f for f in Metrics._fields if f.startswith("viol_"))  # qd, qdd, qddd, tau, taud


def check_metrics(metrics, *, allow_empty: bool = False, require_finished: bool = False,
                  max_violation: float | None = None) -> None:
    """:func:`check_trajectory` for closed-loop :class:`~jaxscale.Metrics` (``simulate``,
    ``run_study``): ``checkify`` errors naming the run (the flat index over the batch axes,
    the Monte-Carlo sample of a study) for

    - a NaN in u, q, q̇ or the commanded torque (``any_nan``),
    - unless ``allow_empty``, an empty bound interval during the run (``any_empty``; record
      the run's :class:`~jaxscale.Signals` to see when),
    - with ``require_finished``, a run whose u never reached the path end,
    - with ``max_violation``, a set-point velocity, acceleration or jerk, or a commanded
      torque or torque-rate violation above it (``viol_*``, fractions of the limit's range).
    """
    if max_violation is not None and not (isinstance(max_violation, (int, float)) and max_violation >= 0):
        raise ValueError(f"max_violation: a float >= 0 (fraction of each limit's range), got {max_violation!r}")
    runs = lambda x: jnp.reshape(jnp.asarray(x), (-1, 1))  # noqa: E731  (one "sample" per run)
    _first_check(runs(metrics.any_nan), None, "NaN in u, q, q̇ or the commanded torque in run {run}")
    if not allow_empty:
        _first_check(runs(metrics.any_empty), None,
                     "an empty bound interval in run {run} (record its Signals to see when)")
    if require_finished:
        _first_check(~jnp.isfinite(runs(metrics.traversal_time)), None, "run {run} did not reach the path end")
    if max_violation is not None:
        for name in _VIOLATIONS:
            v = runs(getattr(metrics, name))
            msg = f"{name} = {{value}} > max_violation = {max_violation} in run {{run}}"
            _first_check(v > max_violation, None, msg, value=v)
