"""Cost of one filter_step: µs per step at batch 1 and ns per element at batch B (CPU).

    python benchmarks/filter_step.py [--batch 4096] [--steps 200] [--repeats 5]

Each measurement is a jitted lax.scan of `steps` filter steps (so Python dispatch is not
counted), timed `repeats` times after a warm-up; the median is reported. The state is a
rest-to-rest transfer in progress (the expensive case: the position law's root search is
active), float32 and float64.
"""

import argparse
import os
import statistics
import time

from jaxscale._util.env import set_default_xla_flags  # noqa: E402

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

import jaxscale as js  # noqa: E402


def measure(batch: int, steps: int, repeats: int, dtype) -> float:
    c = lambda x: jnp.asarray(x, dtype)  # noqa: E731
    ref = js.Reference(c(1.0), c(0.0), c(0.0))
    bounds = js.Bounds(c(-1.0), c(1.0), c(-5.0), c(5.0), c(-50.0), c(50.0))

    def body(s, _):
        return js.filter_step(s, ref, bounds, c(1e-3)), None

    run = jax.jit(lambda s: jax.lax.scan(body, s, None, length=steps)[0])
    s0 = js.filter_init(jnp.linspace(0.0, 0.5, batch, dtype=dtype))
    run(s0).u.block_until_ready()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        run(s0).u.block_until_ready()
        times.append((time.perf_counter() - t) / steps)
    return statistics.median(times)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batch", type=int, default=4096)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--repeats", type=int, default=5)
    a = p.parse_args()
    print(f"jax {jax.__version__}, device {jax.devices()[0].device_kind}, XLA_FLAGS={os.environ['XLA_FLAGS']}")
    print("| dtype | batch | µs / step | ns / element-step |")
    print("|---|---|---|---|")
    for dtype in (jnp.float32, jnp.float64):
        for b in (1, a.batch):
            t = measure(b, a.steps, a.repeats, dtype)
            print(f"| {jnp.dtype(dtype).name} | {b} | {t * 1e6:.1f} | {t / b * 1e9:.0f} |")


if __name__ == "__main__":
    main()
