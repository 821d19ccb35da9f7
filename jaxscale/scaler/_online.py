"""The online step of a control loop: :func:`scaler_step` compiled once, called with flat arrays.

A call of a compiled JAX program from Python costs per argument and per result leaf; the
step's state and sample are ~50 leaves. :class:`CompiledStep` packs them: one flat input
vector (state, reference, measurement) and one flat output vector (next state, sample),
split into NumPy views on the host. The state a call returned is passed back without
packing it again (its flat vector is kept).

Latency of a call also depends on how the CPU client runs a program: by default a program
above a small cost estimate runs on a worker thread (a thread switch per call). A control
loop that owns its process can run programs inline, before JAX's first computation:
``jax.config.update("jax_cpu_enable_async_dispatch", False)``.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._util.env import jaxlib_version, small_loop_threshold
from ..bounds import check_plan
from ..timelaw import Reference
from ._scaler import Scaler, ScalerState, planned_step, scaler_init, with_plan, without_plan
from ._validate import check_scaler


class GuaranteeWarning(UserWarning):
    """A configuration whose limits the docs do not guarantee (docs/limitations.md#conditions),
    e.g. a step compiled without the look-ahead; ``warnings.simplefilter("ignore",
    GuaranteeWarning)`` where that is the intent."""


class _Leaf(NamedTuple):
    """Where a pytree leaf lies in a flat vector: offset, size, shape and its own dtype."""

    offset: int
    size: int
    shape: tuple
    dtype: np.dtype


def _layout(leaves, offset: int = 0) -> tuple[list[_Leaf], int]:
    """The leaves' places in a flat vector from ``offset``; and the offset after the last."""
    out = []
    for x in leaves:
        shape = tuple(np.shape(x))
        n = int(np.prod(shape, dtype=int))
        out.append(_Leaf(offset, n, shape, np.dtype(jnp.result_type(x))))
        offset += n
    return out, offset


def _unpack(x, layout: list[_Leaf]):
    """The leaves of ``layout`` cut from the flat vector ``x`` in the program (on the host:
    :class:`_HostUnpack`)."""
    out = []
    for leaf in layout:
        v = x[leaf.offset:leaf.offset + leaf.size].reshape(leaf.shape)
        if leaf.dtype == np.bool_:
            v = v != 0
        elif leaf.dtype != x.dtype:
            v = v.astype(leaf.dtype)
        out.append(v)
    return out


class _HostUnpack:
    """:func:`_unpack` on the host, its indices computed once: float leaves of the flat
    dtype are views of the output vector, a 0-d one indexed with an Ellipsis (a 0-d view, not
    a NumPy scalar); the elements of each other dtype are gathered and converted once per
    call, its leaves views of that."""

    def __init__(self, layout: list[_Leaf], flat_dtype: np.dtype):
        groups: dict[np.dtype, list[int]] = {}
        self._items = []
        for leaf in layout:
            if leaf.dtype == flat_dtype:
                src, start = 0, leaf.offset
            else:
                idx = groups.setdefault(np.dtype(leaf.dtype), [])
                src, start = 1 + list(groups).index(np.dtype(leaf.dtype)), len(idx)
                idx.extend(range(leaf.offset, leaf.offset + leaf.size))
            if leaf.shape == ():
                index = (start, Ellipsis)
            elif len(leaf.shape) == 1:
                index = slice(start, start + leaf.size)
            else:
                index = None
            self._items.append((src, index, start, leaf))
        self._groups = [(d, np.asarray(i, np.intp)) for d, i in groups.items()]

    def __call__(self, x: np.ndarray) -> list[np.ndarray]:
        srcs = [x] + [x[i] != 0 if d == np.bool_ else x[i].astype(d) for d, i in self._groups]
        return [srcs[src][index] if index is not None
                else srcs[src][start:start + leaf.size].reshape(leaf.shape)
                for src, index, start, leaf in self._items]


# The loop form's compilation: XLA's loop-invariant code motion off (a pass of this program's
# own compilation, not a process-wide flag), so that the step's constants stay inside the
# one-trip loop with the rest of the step (see CompiledStep's program).
LOOP_OPTIONS = {"xla_disable_hlo_passes": "while-loop-invariant-code-motion"}


class CompiledStep:
    """``step(state, reference[, measurement], psi=None) → (next state, Sample)``:
    :func:`scaler_step` with the scaler closed over, compiled ahead of time for one state's
    shapes and dtypes. ``psi``: the global velocity factor ψ for this period (None: the
    scaler's), an input of the program, so that a speed override changes at any period
    without compiling again (docs/guide/online.md#limits-online).

    The results are NumPy arrays (already computed: nothing to block on). ``compiled`` is
    the JAX executable (``compiled.as_text()``: its optimised HLO); ``flat_dtype`` the dtype
    of its one input and one output vector. ``loop``: compile the step inside a one-trip
    while loop (True), as it is (False), or (None) inside one exactly where XLA:CPU emits
    the loop as one call (:func:`small_loops`: jaxlib ≥ 0.12, or XLA_FLAGS setting XLA:CPU's
    small-while-loop byte threshold,
    ``--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=N``); elsewhere
    the loop's body runs the same kernels as the step as it is. ``loop`` is the form chosen.
    """

    def __init__(self, scaler: Scaler, state: ScalerState, measurement=None, loop: bool | None = None):
        check_scaler(scaler)
        loop = small_loops() if loop is None else bool(loop)
        self.loop = loop
        dtype = np.dtype(jnp.result_type(state.filter.u))
        self.flat_dtype = dtype
        # The path's plan is a constant of the program (it does not change from step to
        # step): the flat vectors carry the rest of the state, and the states returned carry
        # the example's plan again.
        state, plan = without_plan(state)
        check_plan(scaler, plan)
        self._plan = plan
        s_leaves, self._s_tree = jax.tree.flatten(state)
        self._s_layout, n_s = _layout(s_leaves)
        self._n_state = n_s
        self._has_measurement = measurement is not None
        # the input vector: state, reference (4), ψ, measurement, then the trip count
        est = scaler.estimator
        if jnp.ndim(est.psi) != 0:
            raise ValueError(f"estimator.psi: compile_step takes one scalar ψ, got shape {jnp.shape(est.psi)}")
        self._psi = float(est.psi)
        if measurement is not None:
            m_leaves, self._m_tree = jax.tree.flatten(measurement)
            self._m_layout, n_in = _layout(m_leaves, n_s + 5)
        else:
            self._m_tree, self._m_layout, n_in = None, [], n_s + 5
        self._n_in = n_in
        ex_ref = Reference(*(jnp.zeros((), dtype) for _ in range(4)))
        args = (state, ex_ref) if measurement is None else (state, ex_ref, measurement)
        next_state, sample = jax.eval_shape(lambda s, r, *m: planned_step(scaler, plan, s, r, *m), *args)
        if jax.tree.structure(next_state) != self._s_tree:
            raise TypeError("state: scaler_step returns a state of another structure than the example")
        o_leaves, self._o_tree = jax.tree.flatten((next_state, sample))
        self._o_layout, n_out = _layout(o_leaves)
        self._unpack_out = _HostUnpack(self._o_layout, dtype)
        for a, b in zip(self._s_layout, self._o_layout[:len(self._s_layout)], strict=True):
            if a.shape != b.shape or a.dtype != b.dtype:
                raise TypeError(f"state: compiled for leaves {a.shape} {a.dtype}, the step returns {b.shape} {b.dtype}")
        s_tree, m_tree, s_layout, m_layout = self._s_tree, self._m_tree, self._s_layout, self._m_layout

        def flat_step(xs, x):
            s = jax.tree.unflatten(s_tree, _unpack(xs, s_layout))
            ref = Reference(*(x[n_s + i] for i in range(4)))
            m = () if m_tree is None else (jax.tree.unflatten(m_tree, _unpack(x, m_layout)),)
            sc = dataclasses.replace(scaler, estimator=dataclasses.replace(est, psi=x[n_s + 4]))
            out = jax.tree.leaves(planned_step(sc, plan, s, ref, *m))
            return jnp.concatenate([jnp.ravel(v).astype(dtype) for v in out])

        def program(x):
            # The step inside a while loop whose trip count (1) is read at run time, the state
            # carried: XLA:CPU can then emit the whole step as one kernel (a "small" while
            # loop, below its byte threshold) instead of a sequence of ~10² kernels. Below no
            # threshold it runs the body's kernels as the plain step would (hence small_loops()
            # picks the form).
            def body(c):
                # Invariant: no part of the step is hoisted out of the loop. The barrier hides
                # that the input passes through unchanged, and the program is compiled without
                # XLA's loop-invariant code motion (LOOP_OPTIONS), which would move the step's
                # constants out: outside the loop the program slices the state for the loop's
                # start and reads the trip count, a few kernels, which XLA:CPU runs in order on
                # the calling thread (at most 8: no hand-off to its thread pool).
                i, xs, x_ = jax.lax.optimization_barrier((c[0], c[1], x))
                out = flat_step(xs, x_)
                return i + 1, out[:n_s], out

            if not loop:  # the step as it is
                return flat_step(x[:n_s], x)
            trips = x[n_in].astype(jnp.int32)
            init = (jnp.int32(0), x[:n_s], jnp.zeros(n_out, dtype))
            return jax.lax.while_loop(lambda c: c[0] < trips, body, init)[2]

        lowered = jax.jit(program).lower(jax.ShapeDtypeStruct((n_in + 1,), dtype))
        self.compiled = lowered.compile(compiler_options=LOOP_OPTIONS) if loop else lowered.compile()
        self._last: tuple[Any, np.ndarray] | None = None  # (state returned last, its flat vector)

    def _pack_state(self, state) -> np.ndarray:
        if self._last is not None and state is self._last[0]:
            return self._last[1]
        state, plan = without_plan(state)
        if plan is not self._plan and not _same(plan, self._plan):
            raise ValueError("state.lookahead.plan: not the plan this step was compiled with (its program holds "
                             "the example state's plan); compile_step again for another plan")
        leaves = jax.tree.leaves(state)
        if len(leaves) != len(self._s_layout):
            raise TypeError(f"state: {len(leaves)} leaves, compiled for {len(self._s_layout)}")
        parts = []
        for i, (x, leaf) in enumerate(zip(leaves, self._s_layout, strict=True)):
            x = np.asarray(x)
            if x.shape != leaf.shape or x.dtype != leaf.dtype:
                raise TypeError(f"state{_leaf_names(state)[i]}: compiled for {leaf.dtype}{list(leaf.shape)}, "
                                f"got {x.dtype}{list(x.shape)}")
            parts.append(x.reshape(-1))
        return np.concatenate(parts).astype(self.flat_dtype, copy=False)

    def __call__(self, state: ScalerState, reference: Reference, measurement=None, psi: float | None = None):
        if (measurement is not None) != self._has_measurement:
            raise TypeError("measurement: " + ("required: compiled with one" if self._has_measurement
                                               else "this step was compiled without one"))
        if psi is None:
            psi = self._psi
        elif not 0.0 < psi <= 1.0:  # also NaN
            raise ValueError(f"psi: expected a factor in (0, 1], got {psi!r}")
        x = np.empty(self._n_in + 1, self.flat_dtype)
        x[-1] = 1.0  # the program's trip count
        n_s = self._n_state
        x[:n_s] = self._pack_state(state)
        ref = tuple(reference)
        x[n_s:n_s + len(ref)] = ref
        x[n_s + len(ref):n_s + 4] = 0.0
        x[n_s + 4] = psi
        if measurement is not None:
            for v, leaf in zip(jax.tree.leaves(measurement), self._m_layout, strict=True):
                x[leaf.offset:leaf.offset + leaf.size] = np.ravel(v)
        out = np.asarray(self.compiled(x))
        next_state, sample = jax.tree.unflatten(self._o_tree, self._unpack_out(out))
        next_state = with_plan(next_state, self._plan)
        self._last = (next_state, out[:n_s])
        return next_state, sample


def small_loops() -> bool:
    """Whether XLA:CPU emits a small while loop as one call, so that :class:`CompiledStep`
    picks its loop form by default: jax's default backend is the CPU, and XLA_FLAGS sets a
    positive small-while-loop byte threshold
    (``--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=N``) or, where it
    sets none, jaxlib is 0.12 or newer, whose default threshold holds the whole step
    (jaxlib 0.10 and 0.11 keep a small one). XLA reads the flags when JAX starts its CPU
    backend, so set them before that."""
    if jax.default_backend() != "cpu":
        return False
    threshold = small_loop_threshold(os.environ.get("XLA_FLAGS", ""))
    if threshold is not None:
        return threshold > 0
    version = jaxlib_version()
    return version is not None and version >= (0, 12)


def _same(a, b) -> bool:
    """Two plans (or None) of equal structure and values."""
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    return ta == tb and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb, strict=True))


def _leaf_names(tree) -> list[str]:
    """``.filter.u``-style names of a pytree's leaves (for error messages)."""
    paths, _ = jax.tree_util.tree_flatten_with_path(tree)
    return [jax.tree_util.keystr(p) for p, _ in paths]


def compile_step(scaler: Scaler, state: ScalerState | None = None, measurement=None) -> CompiledStep:
    """:func:`scaler_step` for a control loop: the scaler checked once and closed over, the
    step compiled ahead of time, called with one flat input and one flat output vector.

    Args:
      scaler: the configuration.
      state: the example the program is compiled for (default ``scaler_init(scaler)``;
        ``scaler_init(scaler, jnp.float32(0))`` for float32); later states must have its
        shapes and dtypes (a :class:`TypeError` names the leaf that does not).
      measurement: an example measurement for controller mode (then
        ``step(state, reference, measurement)``).

    Returns:
      :class:`CompiledStep`: ``step(state, reference[, measurement])`` → (next state,
      :class:`Sample`) as NumPy arrays; ``reference`` a :class:`Reference` of floats.

    Warns (:class:`GuaranteeWarning`) for a scaler without the look-ahead, whose limits can be
    exceeded where a bound falls faster than the filter can brake (docs/limitations.md#conditions).
    """
    if scaler.estimator.lookahead.points == 0:
        warnings.warn("scaler: estimator.lookahead.points is 0 (the paper's estimator alone): where a bound falls "
                      "faster than the filter can brake a limit can be exceeded; Lookahead(points=16) brakes ahead "
                      "of time (docs/limitations.md#conditions)", GuaranteeWarning, stacklevel=2)
    state = scaler_init(scaler) if state is None else state
    return CompiledStep(scaler, state, measurement)  # checks the scaler
