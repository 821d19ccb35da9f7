"""Joint limits read from the robot's model (``js.model_limits``), with the user's overrides."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ._limits import JointLimits, Limit, limit

FIELDS = JointLimits._fields  # qd, qdd, qddd, tau, taud


class ModelLimits(NamedTuple):
    """What :func:`model_limits` found.

    limits: the :class:`JointLimits` to scale with; q_range: the joints' position range in
    the model (±inf where a joint has none; the path should stay inside it); source: for
    each limit set, where it came from; missing: what neither the model nor the caller gave
    (a limit name, or ``"qd: joint 'j3'"`` where only some joints have it).
    """

    limits: JointLimits
    q_range: Limit
    source: dict
    missing: tuple


def _given(name: str, value, n: int) -> Limit:
    if isinstance(value, Limit):
        lo, hi = (np.broadcast_to(np.asarray(x, float), (n,)) for x in value)
        return limit(lo, hi)
    try:
        x = np.broadcast_to(np.asarray(value, float), (n,))
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name}: expected a positive number, {n} of them, or a js.limit(lo, hi); "
                         f"got {value!r}") from err
    if not np.all(x > 0):  # NaN fails too
        raise ValueError(f"{name}: must be > 0 (the limit is ±{name}), got {value!r}")
    return limit(-x, x)


def model_limits(robot, *, qd=None, qdd=None, qddd=None, tau=None, taud=None) -> ModelLimits:
    """Joint limits from the model, completed or overridden by the caller.

    The model gives joint position ranges (``range``), velocity limits where the format has
    them (URDF ``<limit velocity>``; MJCF has none), and generalised-force limits from the
    actuators (a joint's ``actuatorfrcrange`` or URDF ``effort``; an actuator's
    ``forcerange`` × gear; a motor's ``ctrlrange`` × gain × gear). Acceleration, jerk and
    torque-rate limits are not in either format: give them.

    Args:
      robot: a :class:`~jaxscale.Robot` from :func:`~jaxscale.load_robot`.
      qd: joint velocity limit: a positive number or one per joint (the limit is ±x) or a
        :class:`Limit` from :func:`limit` (asymmetric); None: from the model where it has it.
      qdd: joint acceleration limit, as ``qd``.
      qddd: joint jerk limit, as ``qd``.
      tau: torque limit, as ``qd``.
      taud: torque-rate limit, as ``qd``.
    Returns:
      :class:`ModelLimits`: the :class:`JointLimits`, the position range, where each limit
      came from and what is missing.
    """
    info = getattr(robot, "info", None)
    if info is None:
        raise ValueError("robot: has no model information; load it with js.load_robot")
    n = robot.n_dof
    names = robot.joint_names
    given = dict(qd=qd, qdd=qdd, qddd=qddd, tau=tau, taud=taud)
    # what a model file can state, per joint (None: not there) and where it came from; MJCF and
    # URDF give no acceleration, jerk or torque-rate limits
    in_model = {"qd": ([None if v is None else (-v, v) for v in info.qd], "URDF <limit velocity>"),
                "tau": (info.tau, "; ".join(sorted({f for f in info.tau_from if f})))}
    out, source, missing = {}, {}, []
    for key in FIELDS:
        if given[key] is not None:
            out[key] = _given(key, given[key], n)
            source[key] = "given"
            continue
        per_joint, origin = in_model.get(key, ((), ""))
        if all(r is None for r in per_joint):  # an empty tuple too: nothing in the model
            missing.append(key)
            continue
        lo = np.array([-np.inf if r is None else r[0] for r in per_joint])
        hi = np.array([np.inf if r is None else r[1] for r in per_joint])
        out[key] = limit(lo, hi)
        source[key] = f"model: {origin}"
        missing += [f"{key}: joint {names[k]!r}" for k, r in enumerate(per_joint) if r is None]
    lo, hi = (np.asarray(x, float) for x in robot.joint_range())
    return ModelLimits(JointLimits(**out), limit(lo, hi), source, tuple(missing))
