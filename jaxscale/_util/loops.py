"""Fixed-round loops that suit each backend (the filter's and the bounds' bisections).

On XLA:CPU an unbatched step is a chain of small kernels: a rolled loop keeps it short,
and an unrolled body only adds kernels (a step with its loops
unrolled was measured at 2.5× the time). On a GPU each round of a rolled loop costs at least a kernel
launch and a device-to-host copy of its predicate: a look-ahead step runs ~1100 rounds in
sequence (the filter's 40 bisections, each with a ramp-length search of up to 21, and four
40-round feasibility searches), which matches the 6.6 ms per step measured for the Panda
at batch 1024 on an H200. There the short inner search is unrolled into its caller, and
the outer bisections are unrolled by ``unroll`` rounds per loop trip (a full unroll of
everything took 11 minutes to compile on the CPU, against 1.4 rolled).
``lax.platform_dependent`` picks the variant when the computation is lowered; it traces
both, so where jax's default backend is the CPU (no other backend to lower for) the rolled
variant is traced alone: the step with look-ahead 16 traced in 5.4–5.8 s instead of 9.0–9.5
(RP) and 15–16 s instead of 23–26 (Panda). ``style`` forces one (benchmarks, tests).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

import jax
import jax.numpy as jnp
from jax import lax

TRACER = getattr(jax.core, "Tracer", jax.Array)  # only traced inputs can be batched or carry tangents


class PlatformChoice:
    """Variants of one computation, picked by platform when the program is lowered (the
    ``cpu`` variant on XLA:CPU, ``other`` elsewhere), or forced by :meth:`force` while a
    block traces (benchmarks, tests).

    ``lax.platform_dependent`` traces every variant; where jax's default backend is the CPU
    (:func:`_cpu_only`) the ``cpu`` variant is traced alone.
    """

    def __init__(self, arg: str, cpu: str, other: str):
        self.arg, self.cpu, self.other = arg, cpu, other
        self.forced: str | None = None

    @contextlib.contextmanager
    def force(self, name: str | None) -> Iterator[None]:
        """Trace the ``name`` variant inside the block (None: by platform)."""
        if name not in (None, self.cpu, self.other):
            raise ValueError(f"{self.arg}: {self.cpu!r}, {self.other!r} or None, got {name!r}")
        old, self.forced = self.forced, name
        try:
            yield
        finally:
            self.forced = old

    def current(self) -> str:
        """The variant a program lowered now for jax's default backend gets."""
        if self.forced is not None:
            return self.forced
        return self.cpu if _cpu_only() else self.other

    def __call__(self, variants: dict[str, Callable], *args):
        """``variants[name](*args)`` for the variant picked (forced, or by platform)."""
        if self.forced is not None:
            return variants[self.forced](*args)
        if _cpu_only():
            return variants[self.cpu](*args)
        return lax.platform_dependent(*args, cpu=variants[self.cpu], default=variants[self.other])


LOOPS = PlatformChoice("name", cpu="rolled", other="unrolled")
style = LOOPS.force  # style("rolled" | "unrolled" | None): trace loops so inside the block


def rounds(n: int, body: Callable, init, until_converged: Callable | None = None, unroll: int | bool = True):
    """``n`` rounds of ``carry = body(carry)`` (a fixed point once converged).

    Rolled (CPU): a ``fori_loop``, or with ``until_converged(carry) -> bool`` a
    ``while_loop`` that may stop early — valid only where further rounds leave the carry
    unchanged, so both variants give the same result. Unrolled (GPU, TPU): a ``fori_loop``
    of all n rounds unrolled ``unroll`` at a time (True: all inline).
    """

    def rolled(c):
        if until_converged is None:
            return lax.fori_loop(0, n, lambda _, x: body(x), c)
        # the round counter bounds the loop at n rounds whatever the predicate says
        _, c = lax.while_loop(lambda kc: (kc[0] < n) & ~until_converged(kc[1]),
                              lambda kc: (kc[0] + 1, body(kc[1])), (0, c))
        return c

    def unrolled(c):
        if unroll is True:
            for _ in range(n):
                c = body(c)
            return c
        return lax.fori_loop(0, n, lambda _, x: body(x), c, unroll=unroll)

    return LOOPS({"rolled": rolled, "unrolled": unrolled}, init)


def _cpu_only() -> bool:
    """Whether jax's default backend is the CPU (``jax.devices()`` lists only that backend's
    devices). Then nothing but XLA:CPU can lower the trace, except a cross-platform
    ``jax.export``, which would get the rolled loops: the same results, slower on a GPU."""
    return jax.default_backend() == "cpu"


def tie_to(*deps) -> Callable:
    """A function that returns its pytree with every leaf made to depend on the traced leaves
    of ``deps`` (values unchanged): for a loop's initial carry.

    Under ``vmap`` and ``jvp``, ``lax.scan`` finds which carries are batched, or have a
    tangent, by a fixpoint: each pass transforms the whole body again. A carry that starts as
    a constant (a rest state) and depends on the inputs after one period costs one more pass
    of each transformation; tying the initial carry to the inputs makes the first pass the
    last. (The tuning objective's 300-period closed loop under ``vmap(jvp(vmap(...)))`` was
    transformed 2 + 3 + 3 times.) The tie adds −0.0 (a sum of the inputs' finite entries
    times zero) to floats and ``False`` to booleans and integers, so values and derivatives
    are exactly those of the pytree. Computed once, it ties any number of pytrees.
    """
    leaves = [x for x in jax.tree.leaves(deps)
              if isinstance(x, TRACER) and jnp.issubdtype(x.dtype, jnp.inexact)]
    if not leaves:
        return lambda tree: tree
    # one concatenation per dtype keeps the tie at a few operations however many leaves
    # (a closed loop has ~400)
    groups: dict = {}
    for x in leaves:
        groups.setdefault(x.dtype, []).append(jnp.ravel(x))
    total = 0.0
    for xs in groups.values():
        v = jnp.concatenate(xs)
        total = total + jnp.sum(jnp.where(jnp.isfinite(v), v, 0) * 0).real.astype(jnp.float32)
    zero = -jnp.abs(total)  # −0.0, the exact identity of + (x + −0 = x for every x, −0 included)
    flag = zero != 0  # False, but traced like the inputs

    def tie(x):
        x = jnp.asarray(x)
        if jnp.issubdtype(x.dtype, jnp.inexact):
            return x + zero.astype(x.dtype)
        if x.dtype == jnp.bool_:
            return x | flag
        if jnp.issubdtype(x.dtype, jnp.integer):
            return x + flag.astype(x.dtype)
        return x  # PRNG keys and the like: left to the fixpoint

    return lambda tree: jax.tree.map(tie, tree)
