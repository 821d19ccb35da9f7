"""Joint limits of the robots in the source documents: the paper's RP manipulator (§V) and
the 7-DOF Panda-like arm of the thesis' examples."""

from __future__ import annotations

import numpy as np

from ..bounds import JointLimits, limit


def rp_limits() -> JointLimits:
    """The five limits of §V, both joints: τ, τ̇, q̇, q̈, q⃛."""
    two = lambda lo, hi: limit([lo, lo], [hi, hi])  # noqa: E731
    return JointLimits(qd=two(-0.8, 2.5), qdd=two(-8.0, 10.0), qddd=two(-110.0, 180.0),
                               tau=two(-20.0, 20.0), taud=two(-300.0, 300.0))


def panda_limits() -> JointLimits:
    """Franka Emika Panda's published joint limits (see ``models/panda7.xml``).

    Velocity, acceleration, jerk, torque and torque-rate limits are symmetric; the position
    range is in the MJCF.
    """
    sym = lambda x: limit(-np.asarray(x, float), np.asarray(x, float))  # noqa: E731
    return JointLimits(
        qd=sym([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
        qdd=sym([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0]),
        qddd=sym([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0]),
        tau=sym([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]),
        taud=sym([1000.0] * 7),
    )
