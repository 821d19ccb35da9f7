"""Recursive Newton–Euler inverse dynamics of a fixed-base tree of hinge and slide joints.

The dynamics path of :class:`jaxscale.Robot` for ``dynamics="rnea"`` (the default): the same
ID(q, q̇, q̈) as ``mjx.inverse`` with contacts and constraints off, written as a short chain
of element-wise operations that XLA fuses into a few kernels (``mjx.inverse`` is generic: it
supports every joint type and runs as many small kernels, which is what an online step and a
GPU batch of small problems pay for; docs/theory/dynamics.md).

Spatial vectors are taken at the world origin (Featherstone's notation in world
coordinates): a body's motion is (ω, v_O), v_O the velocity of the body-fixed point passing
through the origin; a joint's axis is S = (a, r × a) (hinge, anchor r) or (0, a) (slide).
Forward pass: V_i = V_λ + Σ S_j q̇_j, A_i = A_λ + Σ (S_j q̈_j + V_i ×ₘ S_j q̇_j), with gravity as
the base acceleration A_0 = (0, −g); body force F_i = I_i A_i + V_i ×* I_i V_i. Backward pass:
subtree forces F̄_i, τ_j = S_jᵀ F̄_i. Passive terms as in MuJoCo's ``mj_inverse``:
+ armature·q̈ + damping·q̇ + stiffness·(q − q_spring). The frames follow ``mj_kinematics``
(body pos/quat, then each joint about its anchor by q − q0).

Two forms of the same pass (equal to rounding, 1e-14 on the test models):
- :func:`inverse` (``dynamics="rnea_unrolled"``; the default's form up to 4 dof): 3-vectors
  and 3×3 matrices are tuples of scalars, every body's arithmetic is unrolled component by
  component, and XLA fuses the whole pass into a few kernels. Fastest to run under XLA:CPU's
  legacy emitter, unbatched and batched; but the program grows with the bodies and XLA's
  compile time faster still (a 7-DOF scaler step with look-ahead: 4.5 minutes on a 2-core
  CPU), and XLA's fusion emitters run it exponentially slower as the chain grows
  (:func:`jaxscale.dynamics.rnea_form`).
- :func:`inverse_compact` (``dynamics="rnea_compact"``; the default's form above 4 dof): only
  the frames are placed body by body; the motion and the forces are array operations over all
  bodies at once (sums over the tree's constant ancestry matrices and 3×3 products; on the
  CPU as sums of slices and outer products, element-wise operations only, which vmap well
  there; elsewhere as reductions, faster on a GPU: :func:`products`). A program ~2.6× smaller
  for that step, compiled 4.5× faster, and an unbatched step with look-ahead ~2.3× faster
  (docs/performance.md).

The model's parameters are read from the ``mjx.Model`` at every call (they are pytree leaves:
perturbed models batch with ``vmap``); only the tree's structure is static.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax.numpy as jnp
import mujoco
import numpy as np

from .._util.loops import PlatformChoice
from ..path._kinematics import (
    _add,
    _axis_angle,
    _cross,
    _dot,
    _mm,
    _mv,
    _quat_mat,
    _scale,
    _vec,
    axis_angle,
    quat_to_rot,
)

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


PRODUCTS = PlatformChoice("form", cpu="elementwise", other="reduce")
# products("elementwise" | "reduce" | None): trace inverse_compact's products in that form
# inside the block: sums of slices and outer products, or broadcast products summed over
# their size-3 axis (None: by platform). The same pass, equal to rounding; benchmarks and
# tests force one.
products = PRODUCTS.force


def _amm(A, B, form: str):
    """A·B for (..., 3, 3) matrices. ``"elementwise"``: the sum of the three outer products
    A[:, j]·B[j, :] (with size-3 reductions, vmapped, XLA:CPU ran the 7-DOF torque and torque
    rate 2–5× slower at batches of 64 to 1024);
    ``"reduce"``: the broadcast product summed over j (faster on a GPU)."""
    if form == "reduce":
        return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)
    return sum(A[..., :, j:j + 1] * B[..., j:j + 1, :] for j in range(3))


def _amv(R, v, form: str):
    """R·v for (..., 3, 3) matrices and (..., 3) vectors, in ``form`` as :func:`_amm`."""
    if form == "reduce":
        return jnp.sum(R * v[..., None, :], axis=-1)
    return sum(R[..., :, j] * v[..., j:j + 1] for j in range(3))


def _sum_over(mat: np.ndarray, x, form: str):
    """mat @ x over the body/dof axis: mat a constant 0/1 matrix (r, c) (:func:`_ancestry`),
    x of shape (..., c, 3). ``"elementwise"``: row i is the sum of the x[..., c, :] with
    mat[i, c] = 1, that sum of slices (no product with the matrix, no reduction);
    ``"reduce"``: the product with the matrix summed over c."""
    if form == "reduce":
        return jnp.sum(jnp.asarray(mat, x.dtype)[:, :, None] * x[..., None, :, :], axis=-2)
    rows = []
    for i in range(mat.shape[0]):
        cols = np.flatnonzero(mat[i])
        rows.append(sum(x[..., c, :] for c in cols) if cols.size else jnp.zeros_like(x[..., 0, :]))
    return jnp.stack(rows, axis=-2)


def inverse_compact(model, tree: Tree, q, dq, ddq):
    """:func:`inverse` as array operations over all bodies (``dynamics="rnea_compact"``).

    Only the frames are placed body by body (parents first); the motion and the forces are
    array operations over all bodies at once. In world coordinates a body's velocity is the
    sum of its ancestors' S q̇, its acceleration the sum of their S q̈ + V ×ₘ S q̇, and the
    force a joint transmits the sum of its subtree's body forces: products with the tree's
    constant ancestry matrices (:func:`_ancestry`). The program's size grows with the number
    of bodies only through the frames. The products' form (:func:`products`) is picked by
    platform when the program is lowered, as :mod:`jaxscale._util.loops` picks its loops.
    """
    forms = {f: functools.partial(_inverse_compact, model, tree, form=f) for f in ("elementwise", "reduce")}
    return PRODUCTS(forms, q, dq, ddq)


def _inverse_compact(model, tree: Tree, q, dq, ddq, form: str):
    dtype = jnp.result_type(q, dq, ddq, float)
    q, dq, ddq = (jnp.asarray(x, dtype) for x in (q, dq, ddq))
    f = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    body, dof = _ancestry(tree)
    batch, nv = q.shape[:-1], dq.shape[-1]
    joints = [jt for js in tree.joints for jt in js]
    jid, qadr = np.array([j for _, j, _, _ in joints]), np.array([a for _, _, a, _ in joints])
    th = q[..., qadr] - f(model.qpos0)[qadr]  # per joint, in body order
    axis = f(model.jnt_axis)[jid]
    turn = axis_angle(axis, th)
    body_rot, body_pos, jnt_pos = quat_to_rot(f(model.body_quat)), f(model.body_pos), f(model.jnt_pos)
    frames = [(jnp.broadcast_to(jnp.eye(3, dtype=dtype), batch + (3, 3)), jnp.zeros(batch + (3,), dtype))]
    s_w, s_v = [None] * nv, [None] * nv  # the motion axes S = (s_w, s_v) per dof, in the world
    k = 0
    for i, (par, js) in enumerate(zip(tree.parent, tree.joints, strict=True)):
        R_p, p_p = frames[par]
        R, p = _amm(R_p, body_rot[i + 1], form), p_p + _amv(R_p, body_pos[i + 1], form)
        for jtype, j, _, da in js:
            x = _amv(R, axis[k], form)
            if jtype == HINGE:
                anchor = p + _amv(R, jnt_pos[j], form)
                R = _amm(R, turn[..., k, :, :], form)
                p = anchor - _amv(R, jnt_pos[j], form)
                s_w[da], s_v[da] = x, jnp.cross(anchor, x)
            else:
                p = p + x * th[..., k, None]
                s_w[da], s_v[da] = jnp.zeros_like(x), x
            k += 1
        frames.append((R, p))
    R, p = jnp.stack([fr[0] for fr in frames[1:]], -3), jnp.stack([fr[1] for fr in frames[1:]], -2)
    s_w, s_v = jnp.stack(s_w, -2), jnp.stack(s_v, -2)
    qd, qdd = dq[..., None], ddq[..., None]
    # V at each dof's frame, then the per-dof acceleration terms S q̈ + V ×ₘ S q̇
    w_j, v_j = _sum_over(dof, s_w * qd, form), _sum_over(dof, s_v * qd, form)
    alpha = jnp.cross(w_j, s_w) * qd + s_w * qdd
    acc = (jnp.cross(w_j, s_v) + jnp.cross(v_j, s_w)) * qd + s_v * qdd
    w, v = _sum_over(body, s_w * qd, form), _sum_over(body, s_v * qd, form)
    al, a = _sum_over(body, alpha, form), _sum_over(body, acc, form) - f(model.opt.gravity)  # base: A₀ = (0, −g)
    # body force about the origin: F = I·A + V ×* (I·V), from mass m, COM c, inertia I_c
    m = f(model.body_mass)[1:, None]
    c = p + _amv(R, f(model.body_ipos)[1:], form)
    Rc = _amm(R, quat_to_rot(f(model.body_iquat)[1:]), form)
    I_c = _amm(Rc * f(model.body_inertia)[1:, None, :], jnp.swapaxes(Rc, -1, -2), form)
    h = m * (v + jnp.cross(w, c))  # linear momentum
    L = _amv(I_c, w, form) + jnp.cross(c, h)  # angular momentum about the origin
    ac = m * (a + jnp.cross(al, c))
    n = _amv(I_c, al, form) + jnp.cross(c, ac) + jnp.cross(w, L) + jnp.cross(v, h)
    fl = ac + jnp.cross(w, h)
    # the force through each dof's joint: its body's subtree, τ = Sᵀ F̄
    tau = jnp.sum(s_w * _sum_over(body.T, n, form) + s_v * _sum_over(body.T, fl, form), axis=-1)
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
