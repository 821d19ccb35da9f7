"""Path generator: geometric paths q_d = f(u) and their u-derivatives (docs/theory/formulation.md §1).

A :class:`Path` is a pytree: its parameters (and end ``u_end``) are leaves, the function
``fn(u, params)`` is static. A batch of paths of one kind is one ``Path`` whose leaves carry
a leading batch axis, so ``jax.vmap`` maps over it. f', f'', f''' come from nested
forward-mode autodiff of ``fn``; no finite differences.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from ._kinematics import vee

Array = jax.Array


@dataclasses.dataclass(frozen=True)
class Path:
    """A path q = fn(u, params) for u in [0, u_end].

    ``tool`` (optional): the tool pose along the path, ``tool(q, tool_params)`` → (position
    (3,), rotation (3, 3)) at the joint position q (forward kinematics,
    :func:`jaxscale.with_tool`); it makes the tool-frame rows of ``Scaler.tool_limits``
    available (thesis ch. 3). ``taylor`` (optional): ``taylor(u, params)`` → (f, f', f'', f''')
    computed by the path itself (an implicit path, :func:`jaxscale.ik_path`) instead of by
    nested autodiff of ``fn``.
    """

    fn: Callable[[Array, Any], Array]
    params: Any
    u_end: Array | float
    tool: Callable[[Array, Any], tuple[Array, Array]] | None = None
    tool_params: Any = None
    taylor: Callable[[Array, Any], tuple[Array, Array, Array, Array]] | None = None

    def __call__(self, u) -> Array:
        return self.fn(u, self.params)

    def derivatives(self, u) -> PathDerivatives:
        """f, f', f'', f''' at u (each of shape (n_joints,))."""
        return path_derivatives(self, u)


jax.tree_util.register_dataclass(
    Path, data_fields=["params", "u_end", "tool_params"], meta_fields=["fn", "tool", "taylor"]
)


class ToolDerivatives(NamedTuple):
    """Tool pose along the path and the u-derivatives of its generalised position.

    g1 = [p'; ω'] with ω' = vee(R'Rᵀ) the angular velocity per unit u; g2 = g1', g3 = g1''.
    The tool twist is g1·u̇, its acceleration g2·u̇² + g1·ü, its jerk
    g3·u̇³ + 3g2·u̇ü + g1·u⃛: the form of the joint rows with f' → g1 (thesis (3.9)–(3.11)).
    """

    p: Array  # (3,)
    rot: Array  # (3, 3)
    g1: Array  # (6,)
    g2: Array
    g3: Array


class PathDerivatives(NamedTuple):
    """f(u) and its u-derivatives f', f'', f''' (each shape (..., n_joints)), with the tool
    pose's derivatives when the path carries forward kinematics."""

    f: Array
    f1: Array
    f2: Array
    f3: Array
    tool: ToolDerivatives | None = None


def _tool_derivatives(p, r) -> ToolDerivatives:
    """g1…g3 from the pose's u-derivatives p⁽ᵏ⁾, R⁽ᵏ⁾, k ≤ 3 (ω̂' = R'Rᵀ and its derivatives)."""
    tr = lambda m: jnp.swapaxes(m, -1, -2)  # noqa: E731
    w0 = vee(r[1] @ tr(r[0]))
    w1 = vee(r[2] @ tr(r[0]) + r[1] @ tr(r[1]))
    w2 = vee(r[3] @ tr(r[0]) + 2.0 * r[2] @ tr(r[1]) + r[1] @ tr(r[2]))
    cat = lambda a, b: jnp.concatenate([a, b], -1)  # noqa: E731
    return ToolDerivatives(p[0], r[0], cat(p[1], w0), cat(p[2], w1), cat(p[3], w2))


def _nested3(g, u):
    """(g, g', g'', g''') of a function of a scalar by three nested ``jax.jvp``."""
    one = jnp.ones_like(u)

    def d1(x):
        return jax.jvp(g, (x,), (one,))

    def d2(x):
        return jax.jvp(d1, (x,), (one,))

    ((f, f1), (_, f2)), (_, (_, f3)) = jax.jvp(d2, (u,), (one,))
    return f, f1, f2, f3


def path_derivatives(path: Path, u) -> PathDerivatives:
    """f(u), f'(u), f''(u), f'''(u) by three nested ``jax.jvp`` (docs/theory/formulation.md §1) or the path's
    own ``taylor`` rule, with the tool pose's derivatives (:class:`ToolDerivatives`) if the
    path has a tool."""
    u = jnp.asarray(u)
    if path.taylor is not None:
        f, f1, f2, f3 = path.taylor(u, path.params)
        if path.tool is None:
            return PathDerivatives(f, f1, f2, f3)

        # the tool pose along the Taylor polynomial of q: exact derivatives up to the third
        def pose(e):
            return path.tool(f + e * (f1 + e * (f2 / 2.0 + e * f3 / 6.0)), path.tool_params)

        (p0, r0), (p1, r1), (p2, r2), (p3, r3) = _nested3(pose, jnp.zeros_like(u))
        return PathDerivatives(f, f1, f2, f3, _tool_derivatives((p0, p1, p2, p3), (r0, r1, r2, r3)))
    if path.tool is None:
        return PathDerivatives(*_nested3(lambda x: path.fn(x, path.params), u))

    def g(x):
        q = path.fn(x, path.params)
        return q, path.tool(q, path.tool_params)

    (q, (p0, r0)), (q1, (p1, r1)), (q2, (p2, r2)), (q3, (p3, r3)) = _nested3(g, u)
    return PathDerivatives(q, q1, q2, q3, _tool_derivatives((p0, p1, p2, p3), (r0, r1, r2, r3)))


# --------------------------------------------------------------------------------------
# Cubic spline through waypoints (C², piecewise-constant f''')


def _spline_fn(u, params):
    w, m = params["waypoints"], params["second"]
    n_seg = w.shape[0] - 1
    h = 1.0 / n_seg
    x = u * n_seg
    i = jnp.clip(jnp.floor(x), 0, n_seg - 1).astype(jnp.int32)
    t = x - i
    s = 1.0 - t
    wi, wj, mi, mj = w[i], w[i + 1], m[i], m[i + 1]
    return wi * s + wj * t + h * h / 6.0 * (mi * (s**3 - s) + mj * (t**3 - t))


def spline_path(waypoints) -> Path:
    """Natural cubic spline through waypoints equally spaced in u ∈ [0, 1].

    ``waypoints`` has shape (N + 1, n_joints), N ≥ 1, or (B, N + 1, n_joints) for a batch of
    B splines (one batched Path, as :func:`stack_paths` would give, in one solve). The
    spline is C² with f'' = 0 at the ends; f''' is piecewise constant (it jumps at the
    knots). The knots' second derivatives solve the spline's tridiagonal system
    (4·mᵢ + mᵢ₋₁ + mᵢ₊₁ = 6·(wᵢ₋₁ − 2·wᵢ + wᵢ₊₁)/h², m₀ = m_N = 0) with
    ``jax.lax.linalg.tridiagonal_solve``: time and memory linear in N, and differentiable
    in the waypoints.
    """
    w = jnp.asarray(waypoints)
    if w.ndim not in (2, 3) or w.shape[-2] < 2:
        raise ValueError(f"waypoints: expected shape ([B,] N+1 >= 2, n_joints), got {w.shape}")
    if not bool(jnp.all(jnp.isfinite(w))):
        raise ValueError("waypoints: contains NaN or inf")
    n_seg = w.shape[-2] - 1
    h = 1.0 / n_seg
    if n_seg == 1:
        m = jnp.zeros_like(w)
    else:
        rhs = 6.0 / h**2 * (w[..., 2:, :] - 2.0 * w[..., 1:-1, :] + w[..., :-2, :])
        # the bands have the batch dimensions of rhs; the first lower and the last upper
        # entry lie outside the matrix and are 0, as the solver requires
        band = jnp.ones(rhs.shape[:-1], w.dtype)
        lower, upper = band.at[..., 0].set(0.0), band.at[..., -1].set(0.0)
        inner = jax.lax.linalg.tridiagonal_solve(lower, 4.0 * band, upper, rhs)
        zero = jnp.zeros((*w.shape[:-2], 1, w.shape[-1]), w.dtype)
        m = jnp.concatenate([zero, inner, zero], axis=-2)
    return Path(_spline_fn, {"waypoints": w, "second": m}, jnp.ones(w.shape[:-2], w.dtype))


def stack_paths(paths) -> Path:
    """Stack paths of the same kind (same ``fn`` and leaf shapes) into one batched Path."""
    paths = list(paths)
    fns = {p.fn for p in paths}
    if len(fns) != 1:
        raise ValueError("paths: all paths must share the same fn to be stacked")
    return jax.tree.map(lambda *xs: jnp.stack(xs), *paths)
