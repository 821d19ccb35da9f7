"""``benchmarks/step_kernels.py``'s HLO counts: a loop's body is executed its trip count times,
in kernels and in element operations."""

import jax
import jax.numpy as jnp
from helpers import repo_script


def test_a_loop_body_counts_its_trip_count_times():
    sk = repo_script("benchmarks", "step_kernels")

    def fn(x):
        # a reduction and a sort per round: kernels XLA:CPU cannot fuse into one
        return jax.lax.fori_loop(0, 7, lambda i, y: jnp.sort(y * jnp.sum(y)) + i, x)

    top, executed, _ = sk.compiled_kernels(fn, jnp.linspace(0.0, 1.0, 33))
    _, straight, _ = sk.compiled_kernels(lambda x: jnp.sort(x * jnp.sum(x)) + 1.0, jnp.linspace(0.0, 1.0, 33))
    assert top >= 1
    assert executed >= 7 * (straight - 1)  # the loop's body holds at least the straight-line kernels
    assert executed > top


def test_work_counts_elements_reductions_and_loop_rounds():
    """The element operations: an element-wise product and sum of n elements are 2n, a sum
    over n elements at least n (its operand, not its one result), and a loop of 10 rounds of
    an element-wise body 10 times that body's, give or take the loop's own copies."""
    sk = repo_script("benchmarks", "step_kernels")
    x = jnp.linspace(0.0, 1.0, 1000)
    work = lambda fn, *a: sk.compiled_kernels(fn, *a)[2]  # noqa: E731
    assert work(lambda a, b, c: a * b + c, x, x + 1.0, x + 2.0) == 2000
    assert 1000 <= work(lambda a: jnp.sum(a), x) < 1100
    body = work(lambda a: jnp.sin(a) * 2.0, x)
    assert body == 2000
    looped = work(lambda a: jax.lax.fori_loop(0, 10, lambda i, v: jnp.sin(v) * 2.0, a), x)
    assert 10 * body <= looped <= 10 * (body + 2 * x.size) + 2 * x.size


def test_count_kernels_counts_a_loop_with_a_tuple_state():
    """``benchmarks/dynamics.py``'s count (step_latency's kernel column): a loop counts once.
    Its result type is a tuple with spaces in it, which the count once skipped, so a program
    that is a bare loop counted no kernel at all."""
    dyn = repo_script("benchmarks", "dynamics")

    def fn(x):  # the trip count depends on x: XLA keeps the loop
        return jax.lax.while_loop(lambda c: c[1] < c[0][0] * 100.0, lambda c: (c[0] * 1.5, c[1] + 1.0), (x, 0.0))

    hlo = jax.jit(fn).lower(jnp.linspace(1.0, 2.0, 5)).compile().as_text()
    entry = hlo[hlo.index("ENTRY"):]
    entry = entry[:entry.index("\n}")]
    # the loop stays a while, or XLA:CPU runs a small one as a call: a tuple-typed
    # instruction either way, one kernel beside the copies of its state
    loops = entry.count(" while(") + entry.count(" call(")
    assert loops == 1
    assert dyn.count_kernels(hlo) >= entry.count(" copy(") + loops
