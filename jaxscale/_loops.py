"""Fixed-round loops that suit each backend (the filter's and the bounds' bisections).

On XLA:CPU an unbatched step is a chain of small kernels: a rolled loop keeps it short,
and an unrolled body only adds kernels (an earlier session measured a step with its loops
unrolled at 2.5× the time). On a GPU each round of a rolled loop costs at least a kernel
launch and a device-to-host copy of its predicate: a look-ahead step runs ~1100 rounds in
sequence (the filter's 40 bisections, each with a ramp-length search of up to 21, and four
40-round feasibility searches), which matches the 6.6 ms per step measured for the Panda
at batch 1024 on an H200. There the short inner search is unrolled into its caller, and
the outer bisections are unrolled by ``unroll`` rounds per loop trip (a full unroll of
everything took 11 minutes to compile on the CPU, against 1.4 rolled).
``lax.platform_dependent`` picks the variant when the computation is lowered; ``style``
forces one (benchmarks, tests).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator

from jax import lax

_STYLE: str | None = None  # None: by platform; "rolled" or "unrolled": forced


@contextlib.contextmanager
def style(name: str | None) -> Iterator[None]:
    """Trace loops as ``"rolled"`` or ``"unrolled"`` inside the block (None: by platform)."""
    global _STYLE
    if name not in (None, "rolled", "unrolled"):
        raise ValueError(f"name: 'rolled', 'unrolled' or None, got {name!r}")
    old, _STYLE = _STYLE, name
    try:
        yield
    finally:
        _STYLE = old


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

    if _STYLE == "rolled":
        return rolled(init)
    if _STYLE == "unrolled":
        return unrolled(init)
    return lax.platform_dependent(init, cpu=rolled, default=unrolled)
