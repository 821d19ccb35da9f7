"""The velocity curve: R⁺ sampled once along the whole path, and the braking targets the
look-ahead reads from it."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
from jax import lax

from ..path import path_derivatives
from ._config import Config
from ._feasibility import velocity_bound
from ._sources import speed_terms_of


def with_velocity_curve(scaler: Config, n: int = 512, refine: int = 8) -> Config:
    """``scaler`` with its ``velocity_curve``: R⁺ on a grid of n − 1 braking cells over
    [0, u_end], ``refine`` evenly spaced samples each ((n − 1)·refine + 1 values).

    The look-ahead's preview points lie at u + u̇·τ·(i/N)²: a dip of R⁺ narrower than their
    spacing is seen only when it is near, too late to brake for, and is found and lost
    again as the points slide. With the
    curve, every cell within the horizon is a braking target too, its value the least R⁺
    sampled on the part of it ahead. Dips narrower than a cell exist: where a joint
    reverses (f'ⱼ = 0), its acceleration row no longer depends on ü and bounds f''ⱼu̇² alone,
    and with a torque-rate margin row before a spline knot R⁺ can dip over 0.001 of u
    (a recorded case of ``tests/data/property_cases_rp.json``). ``refine`` samples per
    cell find such dips without adding braking targets. Jittable and differentiable;
    compute it again (inside the traced function) when the limits, ψ or the model change.
    Cost: (n − 1)·refine + 1 feasibility searches once; per step, a minimum over each
    cell's samples and 3 × (128 + ⌈(n − 1)/8⌉) closed-form braking speeds (3(n − 1) for
    n ≤ 148): the 128 cells from u_{k+1} on one by one, those beyond in conservative
    blocks of 8 (``curve_targets``).
    """
    if n < 2:
        raise ValueError(f"n: the velocity curve needs at least 2 points, got {n}")
    if not isinstance(refine, int) or refine < 1:
        raise ValueError(f"refine: expected an integer >= 1 (samples per cell), got {refine!r}")
    if jnp.ndim(scaler.path.u_end) != 0:
        raise ValueError("scaler: its path is a batch (u_end has shape "
                         f"{jnp.shape(scaler.path.u_end)}); call with_velocity_curve inside jax.vmap")
    u = curve_grid(scaler, (n - 1) * refine + 1, jnp.result_type(scaler.path.u_end, float))

    def at(u_):
        d = path_derivatives(scaler.path, u_)
        return velocity_bound(scaler, d, jnp.zeros_like(u_), speed_terms_of(scaler, d))

    return dataclasses.replace(scaler, velocity_curve=jax.vmap(at)(u), curve_refine=refine)


def curve_grid(scaler: Config, n: int, dtype):
    """The u of ``velocity_curve``'s samples: n evenly spaced in [0, u_end]."""
    return jnp.linspace(0.0, 1.0, n, dtype=dtype) * scaler.path.u_end


CURVE_WINDOW = 128  # braking cells taken one by one from the cell holding u_{k+1} on


CURVE_BLOCK = 8  # cells beyond the window: one conservative target per block of this many


def curve_targets(scaler: Config, u_next, u_last):
    """Braking targets of ``scaler.velocity_curve``: each cell [u_j, u_{j+1}] (``curve_refine``
    samples apart) ahead of u_{k+1} and starting before u_last gives (position
    max(u_j, u_{k+1}), the position whose preview-point authority applies, the least R⁺
    sampled in it ahead of u_{k+1} — and, in the cell holding u_{k+1}, R⁺ interpolated
    there —, active). With one sample per cell: the smaller end.

    On a grid of more than ``CURVE_WINDOW`` + ⌈cells/``CURVE_BLOCK``⌉ cells, only the
    ``CURVE_WINDOW`` cells from the one holding u_{k+1} on are targets one by one; the
    active cells beyond form one target per block of ``CURVE_BLOCK``: the least of their
    values, at the nearest of their positions, with the authority of the farthest. Braking
    to it is then no faster than braking to each of them (the braking speed grows with the
    target, the distance and the authority, and the authority is a prefix minimum along the
    preview points). So the targets are exact while the horizon ends inside the window
    (~60 of the 511 cells of a 512-point curve on the RP ellipse), conservative beyond; and
    a step evaluates 128 + 64 braking speeds per plan instead of 511.
    """
    c, k = scaler.velocity_curve, scaler.curve_refine
    uf = curve_grid(scaler, c.shape[-1], c.dtype)
    ug = uf[::k]
    m = ug.shape[0] - 1
    # A cell wholly ahead of u_{k+1} targets its least sample (independent of the state);
    # only the cell holding u_{k+1} is masked, on its k + 1 samples, and takes R⁺
    # interpolated at u_{k+1} (the same pair of samples as on the whole grid). Cells wholly
    # behind u_{k+1} have no sample ahead: +inf (and not active).
    cells = jnp.minimum(jnp.min(c[:-1].reshape(-1, k), axis=1), c[k::k])
    j = jnp.sum(ug[1:-1] <= u_next)  # the cell holding u_{k+1} (or the last cell)
    uc, cc = lax.dynamic_slice_in_dim(uf, j * k, k + 1), lax.dynamic_slice_in_dim(c, j * k, k + 1)
    mine = jnp.minimum(jnp.min(jnp.where(uc > u_next, cc, jnp.inf)), jnp.interp(u_next, uc, cc))
    n_blocks = -(-m // CURVE_BLOCK)
    windowed = m > CURVE_WINDOW + n_blocks
    s = jnp.minimum(j, m - CURVE_WINDOW) if windowed else 0  # the window's first cell
    width = CURVE_WINDOW if windowed else m
    lo, hi = lax.dynamic_slice_in_dim(ug, s, width), lax.dynamic_slice_in_dim(ug, s + 1, width)
    val = lax.dynamic_slice_in_dim(cells, s, width)
    here = (lo <= u_next) & (hi > u_next)
    val = jnp.where(here, mine, jnp.where(hi > u_next, val, jnp.inf))
    active = (hi > u_next) & (lo <= u_last)
    pos = jnp.maximum(lo, u_next)
    if not windowed:
        return pos, pos, val, active
    e = s + CURVE_WINDOW  # the first cell beyond the window (> j: wholly ahead of u_{k+1})
    pad = n_blocks * CURVE_BLOCK - m
    blocks = lambda x, fill: jnp.concatenate([x, jnp.full((pad,), fill, x.dtype)]).reshape(n_blocks, -1)  # noqa: E731
    start = blocks(ug[:-1], jnp.inf)
    ok = (jnp.arange(n_blocks * CURVE_BLOCK).reshape(n_blocks, -1) >= e) & (start <= u_last)
    b_val = jnp.min(jnp.where(ok, blocks(cells, jnp.inf), jnp.inf), axis=1)
    b_active = jnp.any(ok, axis=1)
    b_pos = jnp.min(jnp.where(ok, start, u_last), axis=1)  # the nearest of its cells
    b_auth = jnp.max(jnp.where(ok, start, b_pos[:, None]), axis=1)  # the farthest
    return (jnp.concatenate([pos, b_pos]), jnp.concatenate([pos, b_auth]),
            jnp.concatenate([val, b_val]), jnp.concatenate([active, b_active]))
