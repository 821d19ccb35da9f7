"""``benchmarks/step_kernels.py``'s HLO count: a loop's body is executed its trip count times."""

import jax
import jax.numpy as jnp
from helpers import repo_script


def test_a_loop_body_counts_its_trip_count_times():
    sk = repo_script("benchmarks", "step_kernels")

    def fn(x):
        # a reduction and a sort per round: kernels XLA:CPU cannot fuse into one
        return jax.lax.fori_loop(0, 7, lambda i, y: jnp.sort(y * jnp.sum(y)) + i, x)

    top, executed = sk.compiled_kernels(fn, jnp.linspace(0.0, 1.0, 33))
    _, straight = sk.compiled_kernels(lambda x: jnp.sort(x * jnp.sum(x)) + 1.0, jnp.linspace(0.0, 1.0, 33))
    assert top >= 1
    assert executed >= 7 * (straight - 1)  # the loop's body holds at least the straight-line kernels
    assert executed > top
