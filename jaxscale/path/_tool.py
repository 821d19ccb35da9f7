"""Operational-space path generator (thesis ch. 3): tool-frame paths and their joint paths.

A :class:`ToolPath` gives the tool pose (p_T(s), R(s)) as a function of the arc length s of
its position (3.2)–(3.4). :func:`ik_path` turns it into a joint path q = f(s) by inverse
kinematics, with u = s: f(s) is the root of G(q, s) = 0 (the selected pose-error components
and, for a redundant arm, fixed joints), found by Newton's method from a continuation table,
and differentiated by the implicit-function theorem, f' = −G_q⁻¹ G_s — the
q̇ = J⁻¹ṗ of the thesis, whose nested derivatives give f'', f''' (J̇ and J̈ by autodiff of
the forward kinematics). The joint path carries the forward kinematics as its ``tool``, so
the tool rows (3.9)–(3.11) come from the pose of the arm itself.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from ._kinematics import Chain, axis_angle, forward_kinematics, kinematic_chain, vee
from ._path import Path

Array = jax.Array

POSE_COMPONENTS = ("x", "y", "z", "rx", "ry", "rz")


@dataclasses.dataclass(frozen=True)
class ToolPath:
    """A tool-frame path: ``fn(s, params)`` → (position (3,), rotation (3, 3)), s ∈ [0, length].

    s is the arc length of the position (|p'(s)| = 1). A pytree like :class:`Path`.
    """

    fn: Callable[[Array, Any], tuple[Array, Array]]
    params: Any
    length: Array | float

    def __call__(self, s) -> tuple[Array, Array]:
        return self.fn(s, self.params)


jax.tree_util.register_dataclass(ToolPath, data_fields=["params", "length"], meta_fields=["fn"])


def _rotation(s, params):
    """R(s) = R₀·Rot(axis, angle·s/L): the tool turns about its own axis at a constant rate."""
    frac = s / params["length"]
    return params["rot0"] @ axis_angle(params["axis"], params["angle"] * frac)


def _line_fn(s, params):
    p = params["start"] + s * params["direction"]
    return p, _rotation(s, params)


def _circle_fn(s, params):
    phi = params["phase"] + s / params["radius"]
    p = params["center"] + params["radius"] * (jnp.cos(phi) * params["e1"] + jnp.sin(phi) * params["e2"])
    return p, _rotation(s, params)


def _vec(name: str, x, n: int = 3) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def _orientation_params(rotation, turn, length: float) -> dict:
    r0 = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    if r0.shape != (3, 3) or not np.all(np.isfinite(r0)):
        raise ValueError(f"rotation: expected a finite (3, 3) rotation matrix, got shape {r0.shape}")
    if np.abs(r0.T @ r0 - np.eye(3)).max() > 1e-6 or np.linalg.det(r0) < 0:
        raise ValueError("rotation: not a rotation matrix (RᵀR ≠ I or det R < 0)")
    axis, angle = np.array([0.0, 0.0, 1.0]), 0.0
    if turn is not None:
        axis, angle = _vec("turn[0] (axis)", turn[0]), float(turn[1])
        if not np.linalg.norm(axis) > 0 or not math.isfinite(angle):
            raise ValueError("turn: expected (nonzero axis (3,), finite angle)")
        axis = axis / np.linalg.norm(axis)
    return {"rot0": jnp.asarray(r0), "axis": jnp.asarray(axis), "angle": jnp.asarray(angle),
            "length": jnp.asarray(length)}


def tool_line(start, end, rotation=None, *, turn=None) -> ToolPath:
    """Straight tool path from ``start`` to ``end`` (m), s ∈ [0, |end − start|].

    ``rotation``: the tool's orientation at s = 0 (default identity); ``turn`` = (axis, angle):
    it turns by ``angle`` (rad) about ``axis`` (tool frame) at a constant rate along the path.
    """
    a, b = _vec("start", start), _vec("end", end)
    length = float(np.linalg.norm(b - a))
    if not length > 0:
        raise ValueError("end: must differ from start (a line of zero length)")
    params = {"start": jnp.asarray(a), "direction": jnp.asarray((b - a) / length)}
    params.update(_orientation_params(rotation, turn, length))
    return ToolPath(_line_fn, params, jnp.asarray(length))


def tool_circle(center, radius: float, *, normal=(0.0, 0.0, 1.0), start=(1.0, 0.0, 0.0),
                arc: float = 2 * math.pi, rotation=None, turn=None) -> ToolPath:
    """Circular tool path about ``center`` in the plane ⊥ ``normal``, counter-clockwise about
    it, from the direction ``start`` (projected onto the plane), over ``arc`` rad."""
    c, n = _vec("center", center), _vec("normal", normal)
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"radius: must be finite and > 0, got {radius}")
    if not (math.isfinite(arc) and arc > 0):
        raise ValueError(f"arc: must be finite and > 0, got {arc}")
    n = n / np.linalg.norm(n)
    e1 = _vec("start", start)
    e1 = e1 - n * (e1 @ n)
    if not np.linalg.norm(e1) > 1e-9:
        raise ValueError("start: must not be parallel to normal")
    e1 = e1 / np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    length = radius * arc
    params = {"center": jnp.asarray(c), "radius": jnp.asarray(float(radius)), "e1": jnp.asarray(e1),
              "e2": jnp.asarray(e2), "phase": jnp.asarray(0.0)}
    params.update(_orientation_params(rotation, turn, length))
    return ToolPath(_circle_fn, params, jnp.asarray(length))


def _tool_fk(q, chain: Chain):
    return forward_kinematics(chain, q)


def with_tool(path: Path, robot) -> Path:
    """``path`` with the forward kinematics of ``robot``'s "tool" site as its tool pose, so
    that ``Scaler.tool_limits`` applies to a joint-space path too."""
    return dataclasses.replace(path, tool=_tool_fk, tool_params=kinematic_chain(robot))


# --------------------------------------------------------------------------------------
# Inverse kinematics path


@dataclasses.dataclass(frozen=True)
class _Spec:
    """Static part of an IK path: the tool path's function, which residuals, fixed joints."""

    tool_fn: Callable
    components: tuple[int, ...]
    fixed: tuple[int, ...]
    iterations: int


def _residual(spec: _Spec, q, s, p):
    """G(q, s): selected components of the pose error, and q_j − value for the fixed joints.

    The orientation error e_R = vee(R_dᵀR − RᵀR_d)/2 vanishes at R = R_d, where its derivative
    is the rotation vector of R relative to R_d (it is smooth, no logarithm)."""
    pos, rot = forward_kinematics(p["chain"], q)
    pos_d, rot_d = spec.tool_fn(s, p["tool"])
    e_rot = vee(rot_d.T @ rot - rot.T @ rot_d)
    err = jnp.concatenate([pos - pos_d, e_rot])[jnp.asarray(spec.components, dtype=jnp.int32)]
    if spec.fixed:
        err = jnp.concatenate([err, q[jnp.asarray(spec.fixed)] - p["fixed_value"]])
    return err


def _jacobian(spec: _Spec, q, s, p):
    """G_q at (q, s), by forward mode (one jvp per joint)."""
    return jax.jacfwd(lambda x: _residual(spec, x, s, p))(q)


def _guess(s, p):
    """Linear interpolation of the continuation table (knots equally spaced in s)."""
    table = p["table"]
    n = table.shape[0] - 1
    x = jnp.clip(s / p["length"], 0.0, 1.0) * n
    i = jnp.clip(jnp.floor(x), 0, n - 1).astype(jnp.int32)
    t = x - i
    return (1.0 - t) * table[i] + t * table[i + 1]


def _newton(spec: _Spec, s, p, q, iterations: int):
    def body(_, q):
        g = _residual(spec, q, s, p)
        jac = _jacobian(spec, q, s, p)
        return q - jnp.linalg.solve(jac, g)

    return jax.lax.fori_loop(0, iterations, body, q)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def _ik(spec: _Spec, s, p):
    sg = jax.lax.stop_gradient
    s0, p0 = sg(s), jax.tree.map(sg, p)
    return _newton(spec, s0, p0, _guess(s0, p0), spec.iterations)


@_ik.defjvp
def _ik_jvp(spec: _Spec, primals, tangents):
    s, p = primals
    ds, dp = tangents
    q = _ik(spec, s, p)
    jac = _jacobian(spec, q, s, p)
    _, dg = jax.jvp(lambda s_, p_: _residual(spec, q, s_, p_), (s, p), (ds, dp))
    return q, -jnp.linalg.solve(jac, dg)


def _ik_fn(s, params):
    return _ik(params["spec"].value, s, params["solve"])


def _ik_taylor(s, params):
    """f, f', f'', f''' of the IK path by Taylor-mode implicit differentiation.

    Along q(s + ε) = Σ_k q_k εᵏ/k!, G(q(s + ε), s + ε) ≡ 0. Its k-th ε-derivative with q
    truncated below order k is everything but G_q·q_k, so q_k = −G_q⁻¹·r_k, r_k the k-th
    derivative of G along the truncated polynomial: one Jacobian (LU) and three nested jvps
    of the forward kinematics, instead of differentiating through the solve (f' is the
    thesis' q̇ = J⁻¹ṗ; f'' and f''' carry J̇, J̈). q₀ keeps the implicit gradient of ``_ik``.
    """
    spec, p = params["spec"].value, params["solve"]
    q0 = _ik(spec, s, p)
    lu = jax.scipy.linalg.lu_factor(_jacobian(spec, q0, s, p))
    e0 = jnp.zeros_like(s)

    def along(*qs):
        def g(e):
            q, fact = q0, e
            for k, qk in enumerate(qs, start=1):
                q = q + qk * fact
                fact = fact * e / (k + 1)
            return _residual(spec, q, s + e, p)
        return g

    def solve(r):
        return -jax.scipy.linalg.lu_solve(lu, r)

    q1 = solve(_nested_k(along(), e0, 1))
    q2 = solve(_nested_k(along(q1), e0, 2))
    q3 = solve(_nested_k(along(q1, q2), e0, 3))
    return q0, q1, q2, q3


def _nested_k(g, x, k: int):
    """k-th derivative of g at x by k nested jvps."""
    one = jnp.ones_like(x)
    fn = g
    for _ in range(k):
        fn = (lambda h: lambda y: jax.jvp(h, (y,), (one,))[1])(fn)
    return fn(x)


@dataclasses.dataclass(frozen=True)
class _Static:
    """Wraps the static spec so it can sit in a params dict (a pytree node without leaves)."""

    value: _Spec


jax.tree_util.register_dataclass(_Static, data_fields=[], meta_fields=["value"])


def ik_path(robot, tool_path: ToolPath, q_start, *, components: Sequence[str] | None = None,
            fixed: dict[int, float] | None = None, knots: int = 128, iterations: int = 4,
            tol: float = 1e-9) -> Path:
    """Joint path q = f(s) that puts ``robot``'s "tool" site on ``tool_path`` (u = s).

    components: which pose errors to zero, from ("x", "y", "z", "rx", "ry", "rz") (default:
      all six); with ``fixed`` ({joint: value}) they must number ``robot.n_dof``. A planar
      2-joint arm takes ("x", "y"); a 7-joint arm all six and one fixed joint.
    q_start: a joint position near the solution at s = 0 (it picks the IK branch); the
      branch is followed by continuation over ``knots`` points, each solved to ``tol``.
    iterations: Newton steps from the table's interpolation at each evaluation (quadratic
      convergence: 4 reach rounding on the built-in arms, checked at the knots' midpoints).

    Raises ValueError naming the argument if the IK does not converge (a pose out of reach)
    or meets a singular G_q on the path (s where the arm cannot follow the tool path at any
    speed: move the path, or split it there).
    """
    chain = kinematic_chain(robot)
    n = robot.n_dof
    comps = list(POSE_COMPONENTS) if components is None else list(components)
    unknown = [c for c in comps if c not in POSE_COMPONENTS]
    if unknown or len(set(comps)) != len(comps):
        raise ValueError(f"components: expected distinct names from {POSE_COMPONENTS}, got {comps}")
    fixed = {} if fixed is None else dict(fixed)
    if any(not (0 <= int(j) < n) for j in fixed):
        raise ValueError(f"fixed: joint indices must be in [0, {n}), got {sorted(fixed)}")
    if len(comps) + len(fixed) != n:
        raise ValueError(f"components: {len(comps)} pose components + {len(fixed)} fixed joints must "
                         f"equal the robot's {n} joints")
    if not (isinstance(knots, int) and knots >= 2):
        raise ValueError(f"knots: must be an int >= 2, got {knots!r}")
    if not (isinstance(iterations, int) and iterations >= 1):
        raise ValueError(f"iterations: must be an int >= 1, got {iterations!r}")
    q0 = _vec("q_start", q_start, n)
    fixed_j = tuple(sorted(int(j) for j in fixed))
    spec = _Spec(tool_path.fn, tuple(POSE_COMPONENTS.index(c) for c in comps), fixed_j, iterations)
    length = float(tool_path.length)
    solve = {"chain": chain, "tool": tool_path.params, "length": jnp.asarray(length),
             "fixed_value": jnp.asarray([float(fixed[j]) for j in fixed_j]),
             "table": jnp.zeros((knots, n))}

    # Continuation: each knot's Newton starts from the previous knot's solution.
    s_knots = np.linspace(0.0, length, knots)
    table, resid, sv = _continuation(spec, jnp.asarray(s_knots), jnp.asarray(q0), solve)
    table, resid, sv = np.asarray(table), np.asarray(resid), np.asarray(sv)
    bad = np.flatnonzero(~(resid <= tol))
    if bad.size and np.isnan(resid[bad[0]]):
        raise ValueError(f"tool_path: the arm is singular at s = {s_knots[bad[0]]:.6g} (Newton's step is "
                         "undefined there): it cannot follow the path there")
    if bad.size:
        k = bad[0]
        raise ValueError(f"tool_path: inverse kinematics does not converge at s = {s_knots[k]:.6g} "
                         f"(residual {resid[k]:.3g}): the pose is out of reach or q_start is too far")
    sing = _singular(sv)
    if sing.size:
        k = sing[0]
        raise ValueError(f"tool_path: the arm is singular at s = {s_knots[k]:.6g} (σ_min/σ_max = "
                         f"{sv[k, -1] / sv[k, 0]:.3g}): it cannot follow the path there")
    lo, hi = (np.asarray(x) for x in robot.joint_range())
    out = (table < lo - 1e-9) | (table > hi + 1e-9)
    if np.any(out):
        k, j = np.argwhere(out)[0]
        raise ValueError(f"tool_path: the joint path leaves the range of joint {j} at s = {s_knots[k]:.6g} "
                         f"(q = {table[k, j]:.6g}, range [{lo[j]:.6g}, {hi[j]:.6g}])")
    solve["table"] = jnp.asarray(table)
    params = {"spec": _Static(spec), "solve": solve}
    path = Path(_ik_fn, params, jnp.asarray(length), tool=_tool_fk, tool_params=chain, taylor=_ik_taylor)
    # The evaluation (table guess + `iterations` Newton steps) must land on the same branch
    # between the knots, away from singular points: checked at the midpoints.
    mid = jnp.asarray(0.5 * (s_knots[1:] + s_knots[:-1]))
    r_mid, sv_mid = (np.asarray(x) for x in _midpoint_checks(spec, mid, params))
    sing = _singular(sv_mid)
    if sing.size:
        k = sing[0]
        raise ValueError(f"tool_path: the arm is singular near s = {float(mid[k]):.6g} (between two knots): "
                         "it cannot follow the path there")
    worst = float(np.max(r_mid))
    if not worst <= 10.0 * tol:
        k = int(np.argmax(r_mid))
        raise ValueError(f"knots: {knots} knots are too few (residual {worst:.3g} at s = "
                         f"{float(mid[k]):.6g} after {iterations} Newton steps); raise knots or iterations")
    return path


def _singular(sv: np.ndarray) -> np.ndarray:
    """Indices where G_q is singular: σ_min ≤ 1e-9·max(σ_max, 1) (or NaN)."""
    return np.flatnonzero(~(sv[:, -1] > 1e-9 * np.maximum(sv[:, 0], 1.0)))


@functools.partial(jax.jit, static_argnums=0)
def _continuation(spec: _Spec, s_knots, q0, p):
    """Knot solutions by continuation (30 Newton steps from the previous knot's solution),
    with each one's residual and the singular values of G_q there."""
    def step(q, s):
        q = _newton(spec, s, p, q, 30)
        r = jnp.max(jnp.abs(_residual(spec, q, s, p)))
        sv = jnp.linalg.svd(_jacobian(spec, q, s, p), compute_uv=False)
        return q, (q, r, sv)

    _, out = jax.lax.scan(step, q0, s_knots)
    return out


@functools.partial(jax.jit, static_argnums=0)
def _midpoint_checks(spec: _Spec, s, params):
    """Residual of the evaluated f(s) and the singular values of G_q there."""
    p = params["solve"]

    def one(s_):
        q = _ik_fn(s_, params)
        sv = jnp.linalg.svd(_jacobian(spec, q, s_, p), compute_uv=False)
        return jnp.max(jnp.abs(_residual(spec, q, s_, p))), sv

    return jax.vmap(one)(s)


# --------------------------------------------------------------------------------------
# Re-check outside the scaler


def _log_rotation(r: np.ndarray) -> np.ndarray:
    """Rotation vectors of rotation matrices (..., 3, 3) (the inverse of axis_angle)."""
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = 0.5 * np.stack([r[..., 2, 1] - r[..., 1, 2], r[..., 0, 2] - r[..., 2, 0], r[..., 1, 0] - r[..., 0, 1]], -1)
    sin = np.sin(angle)
    small = sin < 1e-8
    factor = np.where(small, 1.0 + angle**2 / 6.0, angle / np.where(small, 1.0, sin))
    return w * factor[..., None]


def sampled_tool_motion(mj_model, q, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tool position, twist, acceleration and jerk of sampled joint positions, by MuJoCo's C
    API (``mj_kinematics``) and finite differences — independent of jaxscale's kinematics.

    q: (N, n_dof) samples at period dt. Returns positions (N, 3) and the world-frame
    [v; ω] (N−1, 6), its first difference (N−2, 6) and second (N−3, 6), each divided by dt:
    ω_k is the rotation vector of R_{k+1}R_kᵀ over dt.
    """
    import mujoco

    q = np.asarray(q, dtype=float)
    data = mujoco.MjData(mj_model)
    site = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, "tool")
    if site < 0:
        raise ValueError("mj_model: has no site named 'tool'")
    pos = np.empty((len(q), 3))
    rot = np.empty((len(q), 3, 3))
    for k, qk in enumerate(q):
        data.qpos[:] = qk
        mujoco.mj_kinematics(mj_model, data)
        pos[k] = data.site_xpos[site]
        rot[k] = data.site_xmat[site].reshape(3, 3)
    v = np.diff(pos, axis=0) / dt
    w = _log_rotation(rot[1:] @ np.swapaxes(rot[:-1], -1, -2)) / dt
    twist = np.concatenate([v, w], -1)
    acc = np.diff(twist, axis=0) / dt
    return pos, twist, acc, np.diff(acc, axis=0) / dt
