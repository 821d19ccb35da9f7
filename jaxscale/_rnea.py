"""Recursive Newton–Euler inverse dynamics of a fixed-base tree of hinge and slide joints.

The dynamics path of :class:`jaxscale.Robot` (``dynamics="rnea"``, the default): the same
ID(q, q̇, q̈) as ``mjx.inverse`` with contacts and constraints off, written as a short chain
of element-wise operations that XLA fuses into a few kernels (``mjx.inverse`` is generic: it
supports every joint type and runs as many small kernels, which is what an online step and a
GPU batch of small problems pay for; see docs/benchmarks.md).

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

from typing import NamedTuple

import jax.numpy as jnp
import mujoco
import numpy as np

from ._kinematics import _add, _axis_angle, _cross, _dot, _mm, _mv, _quat_mat, _scale, _vec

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


def inverse(model, tree: Tree, q, dq, ddq):
    """ID(q, q̇, q̈) = M(q)q̈ + c(q, q̇) + g(q) + passive terms: ``qfrc_inverse`` of MuJoCo
    with contacts and constraints off (q, q̇, q̈ of shape (..., nv); nq = nv for these joints)."""
    dtype = jnp.result_type(q, dq, ddq, float)
    q, dq, ddq = (jnp.asarray(x, dtype) for x in (q, dq, ddq))
    f = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    zero = jnp.zeros((), dtype)
    one = jnp.ones((), dtype)
    zero3 = (zero, zero, zero)
    frames = [(((one, zero, zero), (zero, one, zero), (zero, zero, one)), zero3)]
    g = f(model.opt.gravity)
    motion = [(zero3, zero3, zero3, (-g[0], -g[1], -g[2]))]  # (ω, v, α, a) of the world
    forces, axes = [], []
    for i, (par, joints) in enumerate(zip(tree.parent, tree.joints, strict=True)):
        b = i + 1
        R_p, p_p = frames[par]
        w, v, al, a = motion[par]
        R = _mm(R_p, _quat_mat(f(model.body_quat[b])))
        p = _add(p_p, _mv(R_p, _vec(f(model.body_pos[b]))))
        s_list = []
        for jtype, j, qa, da in joints:
            ax = _vec(f(model.jnt_axis[j]))
            th = q[..., qa] - f(model.qpos0[qa])
            x_ax = _mv(R, ax)
            if jtype == HINGE:
                r_loc = _vec(f(model.jnt_pos[j]))
                anchor = _add(p, _mv(R, r_loc))
                R = _mm(R, _axis_angle(ax, th))
                p = _add(anchor, _scale(_mv(R, r_loc), -1.0))
                s = (x_ax, _cross(anchor, x_ax))
            else:
                p = _add(p, _scale(x_ax, th))
                s = (zero3, x_ax)
            w, v = _add(w, _scale(s[0], dq[..., da])), _add(v, _scale(s[1], dq[..., da]))
            # V ×ₘ S q̇ (velocity product), then S q̈
            al = _add(al, _add(_scale(_cross(w, s[0]), dq[..., da]), _scale(s[0], ddq[..., da])))
            a = _add(a, _add(_scale(_add(_cross(w, s[1]), _cross(v, s[0])), dq[..., da]), _scale(s[1], ddq[..., da])))
            s_list.append((s, da))
        frames.append((R, p))
        motion.append((w, v, al, a))
        # body force about the origin: F = I·A + V ×* (I·V), from mass m, COM c, inertia I_c
        m = f(model.body_mass[b])
        c = _add(p, _mv(R, _vec(f(model.body_ipos[b]))))
        Rc = _mm(R, _quat_mat(f(model.body_iquat[b])))
        d = f(model.body_inertia[b])
        I_c = _mm(tuple(tuple(r[k] * d[k] for k in range(3)) for r in Rc), tuple(zip(*Rc, strict=True)))
        h = _scale(_add(v, _cross(w, c)), m)  # linear momentum
        L = _add(_mv(I_c, w), _cross(c, h))  # angular momentum about the origin
        ac = _scale(_add(a, _cross(al, c)), m)
        n = _add(_add(_mv(I_c, al), _cross(c, ac)), _add(_cross(w, L), _cross(v, h)))
        forces.append((n, _add(ac, _cross(w, h))))
        axes.append(s_list)
    tau = [jnp.zeros(dq.shape[:-1], dtype)] * dq.shape[-1]
    for i in reversed(range(len(tree.parent))):
        n, fl = forces[i]
        for (s_w, s_v), da in axes[i]:
            tau[da] = _dot(s_w, n) + _dot(s_v, fl)
        par = tree.parent[i]
        if par > 0:
            pn, pf = forces[par - 1]
            forces[par - 1] = (_add(pn, n), _add(pf, fl))
    passive = f(model.dof_armature) * ddq + f(model.dof_damping) * dq
    return jnp.stack(jnp.broadcast_arrays(*tau), axis=-1) + passive + _stiffness(model, tree, q, dtype)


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
