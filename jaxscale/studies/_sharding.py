"""Batch axis over devices: ``vmap`` + ``jit`` with the batch sharded on a one-axis mesh.

The same call runs on one CPU, one GPU or all GPUs of a host: the batched arguments'
leading axis is padded to a multiple of the device count (by repeating the last element),
placed with ``NamedSharding(Mesh(devices, ("batch",)), PartitionSpec("batch"))``, the
unbatched arguments are replicated, and GSPMD partitions the vmapped computation; the
padding is dropped from the result. Per-sample results do not depend on the device count
(each sample is computed independently; tested with 4 host devices).

Across hosts, call ``jax.distributed.initialize()`` first on every process: ``jax.devices()``
then lists the devices of all hosts and the same mesh spans them (docs/dev/architecture.md).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ..closedloop import simulate
from ..scaler import scale

AXIS = "batch"


def batch_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """A one-axis mesh named ``"batch"`` over ``devices`` (default: all visible devices)."""
    devices = jax.devices() if devices is None else list(devices)
    return Mesh(np.array(devices), (AXIS,))


def batch_size(tree: Any, name: str = "batch") -> int:
    """The common leading-axis length of every leaf of ``tree`` (ValueError naming ``name`` if not)."""
    sizes = {int(np.shape(x)[0]) if np.ndim(x) else -1 for x in jax.tree.leaves(tree)}
    if not sizes or -1 in sizes or len(sizes) != 1:
        raise ValueError(f"{name}: every leaf needs the same leading batch axis, got sizes {sorted(sizes)}")
    return sizes.pop()


def shard_batch(tree: Any, mesh: Mesh | None = None, size: int | None = None) -> tuple[Any, int]:
    """Pad ``tree``'s leading axis to a multiple of the mesh size and shard it; returns (tree, n).

    ``n`` is the unpadded batch size; padding repeats the last element.
    """
    mesh = batch_mesh() if mesh is None else mesh
    n = batch_size(tree) if size is None else size
    return _place(tree, [0] * len(jax.tree.leaves(tree)), mesh, n), n


def replicate(tree: Any, mesh: Mesh | None = None) -> Any:
    """Place ``tree`` on every device of the mesh."""
    mesh = batch_mesh() if mesh is None else mesh
    return jax.device_put(tree, NamedSharding(mesh, PartitionSpec()))


def batch_axes(tree: Any, *fields: str) -> Any:
    """A vmap ``in_axes`` prefix for dataclass ``tree``: 0 at ``fields``, None elsewhere.

    ``batch_axes(scaler, "path")`` batches a :class:`~jaxscale.Scaler` over stacked paths
    (:func:`~jaxscale.stack_paths`) and shares its estimator and dt; a dotted name reaches
    into a nested dataclass: ``batch_axes(scaler, "path", "estimator.limits")`` batches the
    paths and the limits and shares the rest of the estimator.

    Args:
      tree: a dataclass pytree (a :class:`~jaxscale.Scaler`, a :class:`~jaxscale.ClosedLoop`).
      *fields: the names of its fields that carry the batch axis (dotted for nested ones).
    Returns:
      ``tree`` with 0 or None in place of each data field.
    """
    names = [f.name for f in dataclasses.fields(tree)]
    nested: dict[str, list[str]] = {}
    for f in fields:
        head, _, rest = f.partition(".")
        if head not in names:
            raise ValueError(f"fields: {type(tree).__name__} has no field {head!r}")
        if rest and not dataclasses.is_dataclass(getattr(tree, head)):
            raise ValueError(f"fields: {f!r}: {type(tree).__name__}.{head} is no dataclass to reach into")
        nested.setdefault(head, []).append(rest)
    # pytree data fields only: static (meta) fields must keep their values in a prefix tree
    probe = object()
    data = [n for n in names
            if any(x is probe for x in jax.tree.leaves(dataclasses.replace(tree, **{n: probe})))]

    def axis(n):
        if n not in nested:
            return None
        return 0 if "" in nested[n] else batch_axes(getattr(tree, n), *nested[n])

    return dataclasses.replace(tree, **{n: axis(n) for n in data})


def _leaf_axes(axes: Any, arg: Any) -> list[int | None]:
    """The batch axis (0 or None) of each leaf of ``arg`` under the vmap prefix ``axes``."""
    marked = jax.tree.map(lambda ax, sub: jax.tree.map(lambda _: -1 if ax is None else ax, sub),
                          axes, arg, is_leaf=lambda x: x is None)
    out = jax.tree.leaves(marked)
    if any(a not in (0, -1) for a in out):
        raise ValueError("in_axes: only 0 (leading axis) or None are supported")
    return [None if a == -1 else 0 for a in out]


def _place(arg: Any, leaf_axes: list[int | None], mesh: Mesh, n: int) -> Any:
    k = mesh.devices.size
    padded = -(-n // k) * k
    idx = np.minimum(np.arange(padded), n - 1)
    batched = NamedSharding(mesh, PartitionSpec(AXIS))
    shared = NamedSharding(mesh, PartitionSpec())
    leaves, treedef = jax.tree.flatten(arg)
    placed = [jax.device_put(jnp.asarray(x)[idx] if padded != n else x, batched) if ax == 0
              else jax.device_put(x, shared) for x, ax in zip(leaves, leaf_axes, strict=True)]
    return jax.tree.unflatten(treedef, placed)


@functools.lru_cache(maxsize=64)
def _compiled(fn: Callable, statics: tuple) -> Callable:
    def bound(*dyn):
        it = iter(dyn)
        return fn(*[v if is_static else next(it) for is_static, v in statics])

    return bound


def sharded_vmap(fn: Callable, in_axes: Sequence[Any], static_argnums: Sequence[int] = (),
                 mesh: Mesh | None = None) -> Callable:
    """``jit(vmap(fn, in_axes))`` with the batch axis sharded over ``mesh`` (default: all devices).

    in_axes: one entry per positional argument, as for ``jax.vmap`` but with axis 0 or None
      only (a prefix tree, e.g. :func:`batch_axes`); entries of static arguments are ignored.
    static_argnums: hashable Python arguments (for example ``n_steps``).
    """
    in_axes = tuple(in_axes)
    static_argnums = tuple(static_argnums)

    def call(*args):
        if len(args) != len(in_axes):
            raise TypeError(f"expected {len(in_axes)} positional arguments (one per in_axes entry), got {len(args)}")
        m = batch_mesh() if mesh is None else mesh
        dyn_idx = [i for i in range(len(args)) if i not in static_argnums]
        leaf_axes = {i: _leaf_axes(in_axes[i], args[i]) for i in dyn_idx}
        sizes = {}
        for i in dyn_idx:
            for x, ax in zip(jax.tree.leaves(args[i]), leaf_axes[i], strict=True):
                if ax == 0:
                    if np.ndim(x) == 0:
                        raise ValueError(f"argument {i}: a leaf batched by in_axes is a scalar")
                    sizes.setdefault(int(np.shape(x)[0]), i)
        if not sizes:
            raise ValueError("in_axes: no batched argument")
        if len(sizes) != 1:
            raise ValueError(f"batched leaves have different leading sizes {sorted(sizes)} "
                             f"(arguments {sorted(set(sizes.values()))})")
        n = next(iter(sizes))
        dyn = [_place(args[i], leaf_axes[i], m, n) for i in dyn_idx]
        statics = tuple((True, a) if i in static_argnums else (False, None) for i, a in enumerate(args))
        bound = _compiled(fn, statics)
        out = _jit_vmap(bound, tuple(in_axes[i] for i in dyn_idx))(*dyn)
        return jax.tree.map(lambda x: x[:n], out)

    return call


_JITS: dict = {}


def _jit_vmap(bound: Callable, axes: tuple) -> Callable:
    key = (bound, jax.tree.structure(axes, is_leaf=lambda x: x is None), tuple(jax.tree.leaves(axes)))
    if key not in _JITS:
        _JITS[key] = jax.jit(jax.vmap(bound, in_axes=axes))
    return _JITS[key]


def scale_batch(scaler: Any, time_law: Any, n_steps: int, in_axes: tuple[int | None, int | None] = (0, 0),
                mesh: Mesh | None = None) -> Any:
    """``vmap(scale)`` over a batch of scalers and/or time laws, sharded over the devices.

    in_axes: (scaler, time_law), each 0 (stacked, e.g. by :func:`~jaxscale.stack_paths`
    inside the scaler or :func:`~jaxscale.stack_time_laws`) or None (shared).
    """
    return sharded_vmap(scale, (*in_axes, None), static_argnums=(2,), mesh=mesh)(scaler, time_law, n_steps)


def simulate_batch(loop: Any, time_law: Any, n_steps: int, key: Any = None, record: bool = False,
                   in_axes: tuple[int | None, int | None, int | None] = (0, None, 0),
                   mesh: Mesh | None = None) -> Any:
    """``vmap(simulate)`` over a batch of closed loops / time laws / noise keys, sharded.

    in_axes: (loop, time_law, key); ``key`` None runs without noise keys (all shared).
    """
    if key is None:
        key = jax.random.PRNGKey(0)
        in_axes = (*in_axes[:2], None)
    return sharded_vmap(simulate, (in_axes[0], in_axes[1], None, in_axes[2], None),
                        static_argnums=(2, 4), mesh=mesh)(loop, time_law, n_steps, key, record)
