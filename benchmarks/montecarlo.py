"""Throughput of the Monte-Carlo study of the paper's uncertain model (scenario (d)).

    python benchmarks/montecarlo.py --samples 100000 --steps 6000 [--f32] [--lookahead N]

Compiles ahead of time (``jit(...).lower(...).compile()``), then times the compiled call
(median of ``--repeat`` runs) on one batch of all samples, sharded over the visible devices.
Prints samples/s and path-steps/s (samples × control steps per second), the compile time,
and a summary of the study's results (clipped samples, path-error percentiles).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from jaxscale._util.env import set_default_xla_flags  # noqa: E402

set_default_xla_flags()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--steps", type=int, default=6000)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--f32", action="store_true")
    ap.add_argument("--lookahead", type=int, default=None,
                    help="the scaler's look-ahead points (default: the scenario's 16; 0 compiles several times faster)")
    args = ap.parse_args()
    import jax

    jax.config.update("jax_enable_x64", not args.f32)
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    import jaxscale as js

    study = js.studies.Study(n_samples=args.samples, n_steps=args.steps)
    if args.lookahead is not None:
        study = dataclasses.replace(study, lookahead_points=args.lookahead)
    draws = js.studies.draw(study, 3)
    mesh = Mesh(np.array(jax.devices()), ("batch",))
    draws = jax.device_put(draws, NamedSharding(mesh, PartitionSpec("batch")))
    fn = jax.jit(jax.vmap(lambda d: js.studies.run_sample(study, d)))
    t0 = time.perf_counter()
    compiled = fn.lower(draws).compile()
    t_compile = time.perf_counter() - t0
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        m = jax.block_until_ready(compiled(draws))
        times.append(time.perf_counter() - t0)
    t = float(np.median(times))
    m = jax.tree.map(np.asarray, m)
    dev = jax.devices()[0]
    print(f"device: {len(jax.devices())} x {dev.device_kind} ({dev.platform}); dtype "
          f"{'float32' if args.f32 else 'float64'}; look-ahead {study.lookahead_points}; jax {jax.__version__}")
    print(f"samples {args.samples}, steps {args.steps}: compile {t_compile:.1f} s, run {t:.2f} s (median of "
          f"{args.repeat}) -> {args.samples / t:.1f} samples/s, {args.samples * args.steps / t:.3e} path-steps/s")
    clipped = m.clipped > 0
    p = np.percentile(m.error_curve, [50, 90, 99, 100])
    print(f"clipped samples {clipped.sum()} ({100 * clipped.mean():.3f} %); τ excess > 1e-3: "
          f"{(m.viol_tau > 1e-3).sum()}; τ̇ excess > 1e-3: {(m.viol_taud > 1e-3).sum()}; never finished: "
          f"{np.isinf(m.traversal_time).sum()}; NaN: {m.any_nan.sum()}")
    print(f"path error p50 {p[0]:.3e} p90 {p[1]:.3e} p99 {p[2]:.3e} max {p[3]:.3e} m; "
          f"max τ excess {m.viol_tau.max():.3g}, max τ̇ excess {m.viol_taud.max():.3g}")


if __name__ == "__main__":
    main()
