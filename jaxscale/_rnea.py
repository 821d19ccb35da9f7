"""Recursive Newton–Euler inverse dynamics of a fixed-base tree of hinge and slide joints.

The dynamics path of :class:`jaxscale.Robot` (``dynamics="rnea"``, the default): the same
ID(q, q̇, q̈) as ``mjx.inverse`` with contacts and constraints off, written as a few array
operations over all bodies at once (``mjx.inverse`` is generic: it supports every joint type
and runs as many small kernels, which is what an online step and a GPU batch of small
problems pay for; see docs/benchmarks.md). Only the frames are placed body by body, so the
compiled program grows slowly with the number of bodies: a scaler step of the 7-DOF arm
compiled 4.6x faster than with the first version of this module, which unrolled every body's
arithmetic component by component.

Spatial vectors are taken at the world origin (Featherstone's notation in world
coordinates): a body's motion is (ω, v_O), v_O the velocity of the body-fixed point passing
through the origin; a joint's axis is S = (a, r × a) (hinge, anchor r) or (0, a) (slide).
Forward pass: V_i = V_λ + Σ S_j q̇_j, A_i = A_λ + Σ (S_j q̈_j + V_i ×ₘ S_j q̇_j), with gravity as
the base acceleration A_0 = (0, −g); body force F_i = I_i A_i + V_i ×* I_i V_i. Backward pass:
subtree forces F̄_i, τ_j = S_jᵀ F̄_i. Passive terms as in MuJoCo's ``mj_inverse``:
+ armature·q̈ + damping·q̇ + stiffness·(q − q_spring). The frames follow ``mj_kinematics``
(body pos/quat, then each joint about its anchor by q − q0).

The model's parameters are read from the ``mjx.Model`` at every call (they are pytree leaves:
perturbed models batch with ``vmap``); only the tree's structure is static.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
import mujoco
import numpy as np

HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)  # the other joint type here is a slide


class Tree(NamedTuple):
    """Static structure: per body (world excluded), its parent and its joints
    (type, joint id, qpos address, dof address). Hashable (a Robot meta field)."""

    parent: tuple[int, ...]  # parent body id (0: world)
    joints: tuple[tuple[tuple[int, int, int, int], ...], ...]
    springs: bool = False  # some joint has a stiffness


def unsupported(m: mujoco.MjModel) -> str | None:
    """What of the model's passive forces this pass leaves out (None: nothing)."""
    if np.any(m.body_gravcomp != 0):
        return "the MJCF has gravity compensation (gravcomp)"
    if m.ntendon and (np.any(m.tendon_stiffness != 0) or np.any(m.tendon_damping != 0)):
        return "the MJCF has tendon springs or dampers"
    if m.opt.density != 0 or m.opt.viscosity != 0:
        return "the MJCF has fluid forces (density or viscosity)"
    if m.nq != m.nv:
        return "the MJCF has joints with nq != nv"
    return None


def tree_of(m: mujoco.MjModel) -> Tree:
    """The :class:`Tree` of an MjModel (bodies are ordered parents first)."""
    parent, joints = [], []
    for b in range(1, m.nbody):
        parent.append(int(m.body_parentid[b]))
        adr, num = int(m.body_jntadr[b]), int(m.body_jntnum[b])
        joints.append(tuple((int(m.jnt_type[j]), j, int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]))
                            for j in range(adr, adr + num)))
    return Tree(tuple(parent), tuple(joints), bool(np.any(m.jnt_stiffness != 0)))


@functools.lru_cache(maxsize=64)
def _ancestry(tree: Tree) -> tuple[np.ndarray, np.ndarray]:
    """Constant 0/1 matrices of the tree: ``body[b, j]`` = 1 where dof j moves body b (its
    joint is in b or in an ancestor of b); ``dof[j, k]`` = 1 where dof k moves the frame of
    dof j (an ancestor's joint, an earlier joint of j's body, or j itself)."""
    nb, nv = len(tree.parent), sum(len(j) for j in tree.joints)
    lineage: list[set[int]] = []
    for i, par in enumerate(tree.parent):
        lineage.append({i} | (lineage[par - 1] if par > 0 else set()))
    owner = {da: i for i, joints in enumerate(tree.joints) for *_, da in joints}
    body = np.zeros((nb, nv))
    for b in range(nb):
        for da, i in owner.items():
            body[b, da] = float(i in lineage[b])
    dof = np.zeros((nv, nv))
    for i, joints in enumerate(tree.joints):
        for k, (*_, da) in enumerate(joints):
            dof[da] = [float(owner[j] in lineage[i] and owner[j] != i) for j in range(nv)]
            dof[da, [jt[3] for jt in joints[: k + 1]]] = 1.0
    return body, dof


def _mm(A, B):
    return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)


def _mv(R, v):
    return jnp.sum(R * v[..., None, :], axis=-1)


def _cross(a, b):
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return jnp.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _quat_mat(q):
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    rows = [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]
    return jnp.stack([jnp.stack(r, -1) for r in rows], -2)


def _rodrigues(a, th):
    """Rotation by th about the unit axis a: cI + s[a]× + (1 − c)aaᵀ (a: (n, 3), th: (..., n))."""
    c, s = jnp.cos(th)[..., None, None], jnp.sin(th)[..., None, None]
    x, y, z = a[:, 0], a[:, 1], a[:, 2]
    o = jnp.zeros_like(x)
    K = jnp.stack([jnp.stack([o, -z, y], -1), jnp.stack([z, o, -x], -1), jnp.stack([-y, x, o], -1)], -2)
    return c * jnp.eye(3, dtype=a.dtype) + s * K + (1.0 - c) * (a[:, :, None] * a[:, None, :])


def _sum_over(mat: np.ndarray, x):
    """mat @ x over the body/dof axis: mat a constant (r, c), x of shape (..., c, 3)."""
    return jnp.sum(jnp.asarray(mat, x.dtype)[:, :, None] * x[..., None, :, :], axis=-2)


def inverse(model, tree: Tree, q, dq, ddq):
    """ID(q, q̇, q̈) = M(q)q̈ + c(q, q̇) + g(q) + passive terms: ``qfrc_inverse`` of MuJoCo
    with contacts and constraints off (q, q̇, q̈ of shape (..., nv); nq = nv for these joints).

    Only the frames are placed body by body (parents first); the motion and the forces are
    array operations over all bodies at once. In world coordinates a body's velocity is the
    sum of its ancestors' S q̇, its acceleration the sum of their S q̈ + V ×ₘ S q̇, and the
    force a joint transmits the sum of its subtree's body forces: products with the tree's
    constant ancestry matrices (:func:`_ancestry`). The program's size grows with the number
    of bodies only through the frames.
    """
    dtype = jnp.result_type(q, dq, ddq, float)
    q, dq, ddq = (jnp.asarray(x, dtype) for x in (q, dq, ddq))
    f = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    body, dof = _ancestry(tree)
    batch, nv = q.shape[:-1], dq.shape[-1]
    joints = [jt for js in tree.joints for jt in js]
    jid, qadr = np.array([j for _, j, _, _ in joints]), np.array([a for _, _, a, _ in joints])
    th = q[..., qadr] - f(model.qpos0)[qadr]  # per joint, in body order
    axis = f(model.jnt_axis)[jid]
    turn = _rodrigues(axis, th)
    body_rot, body_pos, jnt_pos = _quat_mat(f(model.body_quat)), f(model.body_pos), f(model.jnt_pos)
    frames = [(jnp.broadcast_to(jnp.eye(3, dtype=dtype), batch + (3, 3)), jnp.zeros(batch + (3,), dtype))]
    s_w, s_v = [None] * nv, [None] * nv  # the motion axes S = (s_w, s_v) per dof, in the world
    k = 0
    for i, (par, js) in enumerate(zip(tree.parent, tree.joints, strict=True)):
        R_p, p_p = frames[par]
        R, p = _mm(R_p, body_rot[i + 1]), p_p + _mv(R_p, body_pos[i + 1])
        for jtype, j, _, da in js:
            x = _mv(R, axis[k])
            if jtype == HINGE:
                anchor = p + _mv(R, jnt_pos[j])
                R = _mm(R, turn[..., k, :, :])
                p = anchor - _mv(R, jnt_pos[j])
                s_w[da], s_v[da] = x, _cross(anchor, x)
            else:
                p = p + x * th[..., k, None]
                s_w[da], s_v[da] = jnp.zeros_like(x), x
            k += 1
        frames.append((R, p))
    R, p = jnp.stack([fr[0] for fr in frames[1:]], -3), jnp.stack([fr[1] for fr in frames[1:]], -2)
    s_w, s_v = jnp.stack(s_w, -2), jnp.stack(s_v, -2)
    qd, qdd = dq[..., None], ddq[..., None]
    # V at each dof's frame, then the per-dof acceleration terms S q̈ + V ×ₘ S q̇
    w_j, v_j = _sum_over(dof, s_w * qd), _sum_over(dof, s_v * qd)
    alpha = _cross(w_j, s_w) * qd + s_w * qdd
    acc = (_cross(w_j, s_v) + _cross(v_j, s_w)) * qd + s_v * qdd
    w, v = _sum_over(body, s_w * qd), _sum_over(body, s_v * qd)
    al, a = _sum_over(body, alpha), _sum_over(body, acc) - f(model.opt.gravity)  # base: A₀ = (0, −g)
    # body force about the origin: F = I·A + V ×* (I·V), from mass m, COM c, inertia I_c
    m = f(model.body_mass)[1:, None]
    c = p + _mv(R, f(model.body_ipos)[1:])
    Rc = _mm(R, _quat_mat(f(model.body_iquat)[1:]))
    I_c = _mm(Rc * f(model.body_inertia)[1:, None, :], jnp.swapaxes(Rc, -1, -2))
    h = m * (v + _cross(w, c))  # linear momentum
    L = _mv(I_c, w) + _cross(c, h)  # angular momentum about the origin
    ac = m * (a + _cross(al, c))
    n = _mv(I_c, al) + _cross(c, ac) + _cross(w, L) + _cross(v, h)
    fl = ac + _cross(w, h)
    # the force through each dof's joint: its body's subtree, τ = Sᵀ F̄
    tau = jnp.sum(s_w * _sum_over(body.T, n) + s_v * _sum_over(body.T, fl), axis=-1)
    passive = f(model.dof_armature) * ddq + f(model.dof_damping) * dq
    return tau + passive + _stiffness(model, tree, q, dtype)


def _stiffness(model, tree: Tree, q, dtype):
    """stiffness·(q − q_spring) per dof (MuJoCo's joint springs)."""
    if not tree.springs:
        return jnp.zeros(q.shape[-1], dtype)
    out = [None] * q.shape[-1]
    for joints in tree.joints:
        for _, j, qa, da in joints:
            k, q_ref = jnp.asarray(model.jnt_stiffness[j], dtype), jnp.asarray(model.qpos_spring[qa], dtype)
            out[da] = k * (q[..., qa] - q_ref)
    return jnp.stack(out, axis=-1)
