"""The path's plan: the velocity curve (R⁺ sampled once along the whole path) with the
speed terms at its cells' ends, and what the look-ahead reads from them (braking targets,
the velocity bound and the speed terms at a point)."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from .._util.checks import concrete
from ..path import path_derivatives
from ._config import Config, check_lookahead
from ._feasibility import velocity_bound
from ._sources import has_speed_terms, speed_terms_of

Array = jax.Array


class Plan(NamedTuple):
    """The path's plan (:func:`build_plan`), read by the look-ahead.

    Attributes:
      curve: R⁺ (the velocity rows lowered to the feasibility bound R̃⁺) sampled at
        (n − 1)·refine + 1 evenly spaced u over [0, u_end] (``Lookahead.curve_points`` n,
        ``Lookahead.refine``).
      terms: the speed terms on the cells' ends (:class:`TermTable`; None without torque rows).
      psi: the ψ the plan was built for. Where ψ is lowered below it online, the look-ahead
        reads the curve times ψ/psi (:func:`psi_factor`), a lower bound of the curve at the
        new ψ: it brakes for the new velocity limits without a new plan
        (docs/guide/online.md#limits-online).
    """

    curve: Array
    terms: TermTable | None
    psi: Array


def build_plan(scaler: Config) -> Plan:
    """The path's plan for ``scaler``: R⁺ on a grid of n − 1 braking cells over [0, u_end],
    ``refine`` evenly spaced samples each, and the speed terms at the cells' ends (n and
    ``refine`` from ``scaler.estimator.lookahead``: ``curve_points``, ``refine``).

    The look-ahead's preview points lie at u + u̇·τ·(i/N)²: a dip of R⁺ narrower than their
    spacing is seen only when it is near, too late to brake for, and is found and lost
    again as the points slide. With the plan, every cell within the horizon is a braking
    target too, its value the least R⁺ sampled on the part of it ahead. Dips narrower than a
    cell exist: where a joint reverses (f'ⱼ = 0), its acceleration row no longer depends on
    ü and bounds f''ⱼu̇² alone, and with a torque-rate margin row before a spline knot R⁺
    can dip over 0.001 of u (a recorded case of ``tests/data/property_cases_rp.json``).
    ``refine`` samples per cell find such dips without adding braking targets.

    With torque rows the plan also tabulates the speed terms at the cells' ends
    (:class:`TermTable`): the look-ahead reads the velocity bound (:func:`curve_bound`) and
    the speed terms (:func:`table_terms`) at its preview and ramp points from the plan
    instead of a feasibility search and two inverse-dynamics evaluations at each.

    Jittable and differentiable. :func:`~jaxscale.scaler_init` calls it, so that the plan
    is built again (inside the traced function) whenever the path, the limits, ψ or the
    model it was derived from change.

    Cost: (n − 1)·refine + 1 feasibility searches and n mass matrices once; per step, a
    minimum over each cell's samples and 3 × (128 + ⌈(n − 1)/8⌉) closed-form braking speeds
    (3(n − 1) for n ≤ 148): the 128 cells from u_{k+1} on one by one, those beyond in
    conservative blocks of 8 (``curve_targets``). Memory: n·(6 + dof)·dof numbers for the
    table (a 512-point curve for a 7-DOF arm: 0.36 MB in float64); while it is built, the
    working memory of the searches, all samples at once or ``Lookahead.plan_chunk`` at a
    time (:func:`chunked`).

    Args:
      scaler: the configuration (:class:`~jaxscale.Scaler`), one path (inside ``jax.vmap``
        for a batch).
    Returns:
      :class:`Plan`.
    """
    la = scaler.estimator.lookahead
    check_lookahead(la)
    n, refine = la.curve_points, la.refine
    if n == 0:
        raise ValueError("estimator.lookahead.curve_points: 0 (no plan); the plan needs at least 2 points")
    if jnp.ndim(scaler.path.u_end) != 0:
        raise ValueError("scaler: its path is a batch (u_end has shape "
                         f"{jnp.shape(scaler.path.u_end)}); build the plan inside jax.vmap")
    curve, table = _plan(scaler, n, refine, la.plan_chunk)
    return Plan(curve, table, jnp.asarray(scaler.estimator.psi, curve.dtype))


def check_plan(scaler: Config, plan: Plan | None) -> None:
    """Check that ``plan`` (a state's ``lookahead.plan``) is one :func:`build_plan` gives for
    ``scaler``: present exactly when its look-ahead has ``curve_points``, of the shape those
    and ``refine`` give, with speed terms exactly when it has torque rows; its samples ≥ 0
    and its ψ in (0, 1] when concrete. A :class:`ValueError` names ``state.lookahead.plan``.
    """
    la = scaler.estimator.lookahead
    where = "state.lookahead.plan"
    fresh = "start from scaler_init(scaler), which builds the plan for it"
    if plan is None:
        if la.curve_points:
            raise ValueError(f"{where}: none, but the scaler's look-ahead reads a plan of "
                             f"{la.curve_points} points (curve_points); {fresh}")
        return
    if not isinstance(plan, Plan):
        raise TypeError(f"{where}: expected a jaxscale.bounds.Plan, got {type(plan).__name__}")
    if not la.curve_points:
        raise ValueError(f"{where}: the scaler's look-ahead has no plan (curve_points=0); {fresh}")
    n = (la.curve_points - 1) * la.refine + 1
    if np.ndim(plan.curve) < 1 or np.shape(plan.curve)[-1] != n:
        raise ValueError(f"{where}: curve of shape {np.shape(plan.curve)}, the scaler's look-ahead reads {n} "
                         f"samples (curve_points={la.curve_points}, refine={la.refine}): built for another "
                         f"scaler? {fresh}")
    if (plan.terms is not None) != has_speed_terms(scaler):
        raise ValueError(f"{where}: speed terms {'present' if plan.terms is not None else 'missing'}, but the "
                         f"scaler {'has no' if plan.terms is not None else 'has'} torque rows: built for another "
                         f"scaler? {fresh}")
    if concrete(plan.curve) and not np.all(np.asarray(plan.curve, float) >= 0):
        raise ValueError(f"{where}: R⁺ samples must be >= 0 (NaN or a negative value found)")
    if concrete(plan.psi):
        b = np.asarray(plan.psi, float)
        if not (np.all(np.isfinite(b)) and np.all(b > 0) and np.all(b <= 1)):
            raise ValueError(f"{where}.psi: must be in (0, 1] (the ψ the plan was built for), got {b}")


@functools.partial(jax.jit, static_argnums=(1, 2, 3))
def _plan(scaler: Config, n: int, refine: int, chunk: int):
    """(velocity curve, speed-term table or None) of :func:`build_plan`, as one
    program: called eagerly, its vmapped searches and dynamics would run operation by
    operation (for the 7-DOF arm, ~8 s more than compiled)."""
    u = curve_grid(scaler, (n - 1) * refine + 1, jnp.result_type(scaler.path.u_end, float))

    def at(u_):
        d = path_derivatives(scaler.path, u_)
        return velocity_bound(scaler, d, jnp.zeros_like(u_), speed_terms_of(scaler, d))

    # the speed terms at the cells' ends are evaluated again there: kept from the samples'
    # searches, all (n − 1)·refine + 1 of them would be held at once (for a batch of paths
    # on a GPU, tens of GB)
    table = speed_table(scaler, u[::refine], chunk) if has_speed_terms(scaler) else None
    return chunked(at, u, chunk), table


def chunked(f, xs, chunk: int):
    """``jax.vmap(f)(xs)`` evaluated ``chunk`` elements of ``xs`` at a time (0, or a chunk
    at least as long as ``xs``: all at once): a ``lax.map`` over the chunks, the last one
    padded with copies of the last element, so that the program holds one copy of ``f`` and
    its working memory is that of ``chunk`` elements. The vmap's values, to rounding."""
    n = xs.shape[0]
    if chunk == 0 or chunk >= n:
        return jax.vmap(f)(xs)
    k = -(-n // chunk)
    padded = jnp.concatenate([xs, jnp.broadcast_to(xs[-1:], (k * chunk - n, *xs.shape[1:]))])
    out = lax.map(jax.vmap(f), padded.reshape((k, chunk, *xs.shape[1:])))
    return jax.tree.map(lambda y: y.reshape((k * chunk, *y.shape[2:]))[:n], out)


class TermTable(NamedTuple):
    """The speed terms on the velocity curve's cell ends, read by :func:`table_terms`.

    ``st``: :class:`~jaxscale.bounds.SpeedTerms` with a leading axis over the cells' ends,
    and ``mass``: M(q) there. Along the path b = M(q)·f″ + c(q, f′) and, where ``st`` has
    u-derivatives, a1' = Ṁ·f′ + M(q)·f″ and b' = M(q)·f‴ + (terms in f′ and f″): the
    table holds b − M·f″, a1' − M·f″ and b' − M·f‴, so that the parts that jump or kink
    where f‴ jumps (a cubic spline's knots) are added back at the point with the point's
    own f″ and f‴, and what is interpolated has no jump.
    """

    st: object
    mass: Array | None


def speed_table(scaler: Config, u, chunk: int = 0) -> TermTable:
    """The :class:`TermTable` at ``u`` (the cells' ends), ``chunk`` of them at a time
    (:func:`chunked`; 0: all at once)."""
    robot = scaler.estimator.robot

    def at(u_):
        d = path_derivatives(scaler.path, u_)
        eye = jnp.eye(d.f.shape[-1], dtype=d.f.dtype)
        return speed_terms_of(scaler, d), jax.vmap(lambda e: robot.mass_times(d.f, e))(eye), d.f2, d.f3

    st, mass, f2, f3 = chunked(at, u, chunk)  # M(q) symmetric: its rows are M·eᵢ
    times = lambda x: jnp.einsum("kij,kj->ki", mass, x)  # noqa: E731
    st = st._replace(b=st.b - times(f2))
    if st.da1 is not None:
        st = st._replace(da1=st.da1 - times(f2), db=st.db - times(f3))
    return TermTable(st, mass)


def table_terms(scaler: Config, plan: Plan, u, d):
    """The speed terms at u (path derivatives d there), interpolated linearly in the plan's
    :class:`TermTable` (``plan.terms``) between the ends of the cell holding u, the
    parts in f″ and f‴ completed at u. The look-ahead reads its preview and ramp points'
    speed terms here instead of two inverse-dynamics evaluations and a jvp per point."""
    tb = plan.terms
    j, t = grid_cell(scaler, u, tb.st.a1.shape[0], tb.st.a1.dtype)

    def lerp(a):
        return a[j] + t * (a[j + 1] - a[j])

    st, mass = jax.tree.map(lerp, tb.st), lerp(tb.mass)
    st = st._replace(b=st.b + mass @ d.f2)
    if st.da1 is not None:
        st = st._replace(da1=st.da1 + mass @ d.f2, db=st.db + mass @ d.f3)
    return st


def curve_cells(scaler: Config, plan: Plan):
    """The least R⁺ sample of each braking cell of ``plan.curve`` (its
    ``Lookahead.refine`` + 1 samples, both ends included), one value per cell."""
    c, k = plan.curve, scaler.estimator.lookahead.refine
    return jnp.minimum(jnp.min(c[:-1].reshape(-1, k), axis=1), c[k::k])


def psi_factor(scaler: Config, plan: Plan):
    """The factor on the plan's R⁺ for the scaler's ψ: ψ/``plan.psi`` where ψ is below the ψ
    the plan was built for, else 1 (exactly: the plan's values unchanged).

    Invariant: the curve times this factor is at most R⁺ at the current ψ. R⁺ = min(ψ·R_vel,
    R̃⁺), where the velocity rows R_vel scale with ψ and the feasibility bound R̃⁺ does not, so
    for ψ' ≤ ψ, min(ψ'·R_vel, R̃⁺) ≥ (ψ'/ψ)·min(ψ·R_vel, R̃⁺); for ψ' > ψ the plan's value is
    itself below the new R⁺. Either way the look-ahead brakes to targets no higher than the
    true ones.
    """
    return jnp.minimum(jnp.asarray(scaler.estimator.psi) / plan.psi, 1.0)  # plan.psi > 0 (check_plan)


def _scaled(scaler: Config, plan: Plan, x):
    return x * psi_factor(scaler, plan)


def curve_bound(scaler: Config, plan: Plan, u):
    """R⁺ at each u read from the plan: the lesser of the two samples of the velocity curve
    on either side of u (the last two at u_end and beyond, the first two below 0).

    It is the velocity bound :func:`~jaxscale.bounds._feasibility.velocity_bound` gives at
    u, to the curve's sampling and on the low side of it: at most both samples around u.
    The look-ahead reads its preview and ramp points' bound here instead of searching each.
    """
    c = plan.curve
    j, _ = grid_cell(scaler, u, c.shape[-1], c.dtype)
    return _scaled(scaler, plan, jnp.minimum(c[j], c[j + 1]))


def grid_cell(scaler: Config, u, n: int, dtype):
    """(j, t): u lies in the interval [u_j, u_{j+1}] of n evenly spaced points over
    [0, u_end], a fraction t ∈ [0, 1] of the way along it (the first interval below 0,
    the last at u_end and beyond)."""
    x = u * ((n - 1) / jnp.asarray(scaler.path.u_end, dtype))
    j = jnp.clip(jnp.floor(x), 0, n - 2).astype(jnp.int32)
    return j, jnp.clip(x - j, 0.0, 1.0)


def curve_grid(scaler: Config, n: int, dtype):
    """The u of the plan's curve samples: n evenly spaced in [0, u_end]."""
    return jnp.linspace(0.0, 1.0, n, dtype=dtype) * scaler.path.u_end


CURVE_WINDOW = 128  # braking cells taken one by one from the cell holding u_{k+1} on


CURVE_BLOCK = 8  # cells beyond the window: one conservative target per block of this many


def curve_targets(scaler: Config, plan: Plan, u_next, u_last):
    """Braking targets of ``plan.curve``: each cell [u_j, u_{j+1}] (``Lookahead.refine``
    samples apart) ahead of u_{k+1} and starting before u_last gives (position
    max(u_j, u_{k+1}), the position whose preview-point authority applies, the least R⁺
    sampled in it ahead of u_{k+1} — and, in the cell holding u_{k+1}, R⁺ interpolated
    there —, active). With one sample per cell: the smaller end. Values are times
    :func:`psi_factor` (ψ lowered below the plan's).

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
    c, k = plan.curve, scaler.estimator.lookahead.refine
    uf = curve_grid(scaler, c.shape[-1], c.dtype)
    ug = uf[::k]
    m = ug.shape[0] - 1
    # A cell wholly ahead of u_{k+1} targets its least sample (independent of the state);
    # only the cell holding u_{k+1} is masked, on its k + 1 samples, and takes R⁺
    # interpolated at u_{k+1} (the same pair of samples as on the whole grid). Cells wholly
    # behind u_{k+1} have no sample ahead: +inf (and not active).
    cells = curve_cells(scaler, plan)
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
        return pos, pos, _scaled(scaler, plan, val), active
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
            _scaled(scaler, plan, jnp.concatenate([val, b_val])), jnp.concatenate([active, b_active]))
