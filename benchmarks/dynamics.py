"""Cost of one torque + torque-rate evaluation (ID and one jvp) per sample, CPU.

    python benchmarks/dynamics.py [--batches 1 64 1024 8192] [--repeats 5]

Jitted `vmap` over a batch of random states, and for comparison an unjitted `vmap` call
(op-by-op dispatch). Median of `repeats` timed calls after a warm-up.
"""

import argparse
import os
import statistics
import time

from jaxscale._env import set_default_xla_flags  # noqa: E402

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402


def timed(fn, args, repeats):
    jax.block_until_ready(fn(*args))
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 8192])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--robots", nargs="+", default=["rp"])
    a = p.parse_args()
    print(f"jax {jax.__version__}, {jax.devices()[0].device_kind}, XLA_FLAGS={os.environ['XLA_FLAGS']}")
    print("| robot | batch | jit+vmap µs/sample | vmap (no jit) µs/sample |")
    print("|---|---|---|---|")
    for name in a.robots:
        robot = js.load_robot(name)
        f = jax.vmap(robot.torque_rate)
        fj = jax.jit(f)
        for b in a.batches:
            rng = np.random.default_rng(0)
            x = [jnp.asarray(rng.normal(size=(b, robot.n_dof))) for _ in range(4)]
            tj = timed(fj, x, a.repeats) / b
            tn = timed(f, x, 1) / b if b <= 64 else float("nan")  # op-by-op dispatch: seconds per call
            print(f"| {name} | {b} | {tj * 1e6:.2f} | {tn * 1e6:.1f} |")


if __name__ == "__main__":
    main()
