"""Forward kinematics of the tool frame (thesis ch. 3), our own, from the MJCF's body tree.

A :class:`Chain` holds what ``mj_kinematics`` uses to place the site named "tool": body
offsets and orientations, joint axes and anchors, ``qpos0``. Its arrays are pytree leaves
(a perturbed model batches with ``vmap``); the tree structure is static. The pose is a
product of rigid transforms, so ``jax.jvp`` gives the tool Jacobian and its derivatives —
the operational-space rows need up to the third u-derivative of the pose. MuJoCo's C API
is the oracle in the tests.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class Chain:
    """Kinematic tree of a fixed-base robot up to its tool site (a pytree)."""

    body_pos: Array  # (nbody, 3) offset in the parent frame
    body_rot: Array  # (nbody, 3, 3) orientation in the parent frame
    jnt_axis: Array  # (njnt, 3) in the body frame
    jnt_pos: Array  # (njnt, 3) anchor in the body frame
    qpos0: Array  # (njnt,)
    site_pos: Array  # (3,)
    site_rot: Array  # (3, 3)
    parent: tuple[int, ...]
    body_joints: tuple[tuple[int, ...], ...]
    slide: tuple[bool, ...]  # per joint: slide (True) or hinge
    site_body: int


jax.tree_util.register_dataclass(
    Chain,
    data_fields=["body_pos", "body_rot", "jnt_axis", "jnt_pos", "qpos0", "site_pos", "site_rot"],
    meta_fields=["parent", "body_joints", "slide", "site_body"],
)


def quat_to_rot(quat) -> Array:
    """Rotation matrix of a unit quaternion (w, x, y, z), MuJoCo's convention."""
    q = quat / jnp.linalg.norm(quat, axis=-1, keepdims=True)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def hat(w) -> Array:
    """Skew matrix ŵ with ŵ·x = w × x."""
    z = jnp.zeros_like(w[..., 0])
    return jnp.stack([
        jnp.stack([z, -w[..., 2], w[..., 1]], -1),
        jnp.stack([w[..., 2], z, -w[..., 0]], -1),
        jnp.stack([-w[..., 1], w[..., 0], z], -1),
    ], -2)


def vee(m) -> Array:
    """w from a skew matrix ŵ (its skew part, for a matrix that is skew up to rounding)."""
    return 0.5 * jnp.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1)


def axis_angle(axis, angle) -> Array:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    k = hat(axis)
    a = jnp.asarray(angle)[..., None, None]
    return jnp.eye(3, dtype=k.dtype) + jnp.sin(a) * k + (1.0 - jnp.cos(a)) * (k @ k)


def kinematic_chain(robot) -> Chain:
    """The :class:`Chain` of ``robot``'s site named "tool" (from its MJX model's arrays)."""
    if robot.tool_site < 0:
        raise ValueError("robot: the MJCF has no site named 'tool'")
    m = robot.model
    nbody = int(np.shape(m.body_pos)[0])
    jadr, jnum = np.asarray(m.body_jntadr), np.asarray(m.body_jntnum)
    body_joints = tuple(tuple(range(int(jadr[b]), int(jadr[b] + jnum[b]))) for b in range(nbody))
    slide = tuple(bool(int(t) == 2) for t in np.asarray(m.jnt_type))  # mjJNT_SLIDE = 2, HINGE = 3
    i = robot.tool_site
    return Chain(
        body_pos=jnp.asarray(m.body_pos), body_rot=quat_to_rot(jnp.asarray(m.body_quat)),
        jnt_axis=jnp.asarray(m.jnt_axis), jnt_pos=jnp.asarray(m.jnt_pos),
        qpos0=jnp.asarray(m.qpos0)[np.asarray(m.jnt_qposadr)],
        site_pos=jnp.asarray(m.site_pos)[i], site_rot=quat_to_rot(jnp.asarray(m.site_quat)[i]),
        parent=tuple(int(p) for p in np.asarray(m.body_parentid)), body_joints=body_joints,
        slide=slide, site_body=int(np.asarray(m.site_bodyid)[i]),
    )


# Small-vector algebra on tuples: 3-vectors are tuples of scalars (or of arrays with the same
# leading axes), 3×3 matrices tuples of rows. A recursion written with them is element-wise
# arithmetic, which XLA fuses into a few kernels; array stacks and small reductions each end
# a fusion (the first RNEA written with (3,) arrays ran as 36 kernels for the RP arm, slower
# than ``mjx.inverse``; with tuples, one).
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(a, b):
    return tuple(x + y for x, y in zip(a, b, strict=True))


def _scale(a, s):
    return tuple(x * s for x in a)


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mv(R, v):
    return tuple(_dot(r, v) for r in R)


def _mm(A, B):
    cols = tuple(zip(*B, strict=True))
    return tuple(tuple(_dot(r, c) for c in cols) for r in A)


def _vec(x):
    return (x[0], x[1], x[2])


def _quat_mat(q):
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def _axis_angle(a, th):
    """Rodrigues: rotation by th about the unit axis a, R = cI + s[a]× + (1 − c)aaᵀ."""
    c, s = jnp.cos(th), jnp.sin(th)
    k = 1.0 - c
    x, y, z = a
    return ((c + k * x * x, k * x * y - s * z, k * x * z + s * y),
            (k * x * y + s * z, c + k * y * y, k * y * z - s * x),
            (k * x * z - s * y, k * y * z + s * x, c + k * z * z))


def forward_kinematics(chain: Chain, q) -> tuple[Array, Array]:
    """World position (3,) and orientation (3, 3) of the tool site at joint position q.

    The same recursion as MuJoCo's ``mj_kinematics``: each body is placed by its offset in
    the parent frame, then each of its joints rotates it about the joint's anchor (hinge)
    or translates it along the axis (slide), by q − qpos0.

    Written with (3,) and (3, 3) arrays, not in the tuple algebra above (the RNEA's): an IK path
    takes this function through Newton steps, a Jacobian and three nested jvps (Taylor
    mode) at every point it is read, and the tuple form unrolls each of those into scalar
    operations. Measured on the Panda tool line of ``examples/02_tool_space_scaling.py``
    (look-ahead 16, CPU): the step's StableHLO 18.0 M characters with tuples against 6.1 M,
    compile 498 s against 150 s, 10.4 against 9.3 ms per step.
    """
    dtype = jnp.result_type(q, float)
    q = jnp.asarray(q, dtype)
    f = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    frames = {0: (jnp.eye(3, dtype=dtype), jnp.zeros(3, dtype))}
    chain_bodies = []
    b = chain.site_body
    while b > 0:
        chain_bodies.append(b)
        b = chain.parent[b]
    for b in reversed(chain_bodies):  # parents first
        r_par, p_par = frames[chain.parent[b]]
        x = p_par + r_par @ f(chain.body_pos[b])
        r = r_par @ f(chain.body_rot[b])
        for j in chain.body_joints[b]:
            angle = q[..., j] - f(chain.qpos0[j])
            if chain.slide[j]:
                x = x + (r @ f(chain.jnt_axis[j])) * angle[..., None]
            else:
                anchor = x + r @ f(chain.jnt_pos[j])
                r = r @ axis_angle(f(chain.jnt_axis[j]), angle)
                x = anchor - r @ f(chain.jnt_pos[j])
        frames[b] = (r, x)
    r_b, p_b = frames[chain.site_body]
    return p_b + r_b @ f(chain.site_pos), r_b @ f(chain.site_rot)

