"""Where a batched scaler step's time goes: the RP problem of ``toppra_compare.py`` (all five
limits, look-ahead 16, the 512-point velocity curve) with parts of the step removed.

    python benchmarks/batch_ablation.py [--batch 128] [--steps 200] [--repeats 5]

Each variant's scalers and their first states (the paths' plans included) are built once,
outside the timing; the
vmapped ``scale`` of ``--steps`` periods from rest is compiled ahead of time, then the
variants are timed in turn, ``--repeats`` rounds (the VM's load drifts: side by side is what
compares). µs per path-step = median run time / (batch × steps). Variants:
  full           the benchmark's scaler;
  no-curve       without the velocity curve (the look-ahead's preview points only);
  no-lookahead   without the look-ahead (and so without the curve);
  feasibility-1  full, with the feasibility bound's 40-round search cut to one round
                 (timing only: its bound is wrong, and so is the motion).
The differences to ``full`` are what the curve's braking targets, the look-ahead and the
feasibility search cost per path-step.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import statistics
import time

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import toppra_compare as tc  # noqa: E402  (benchmarks/toppra_compare.py: its RP problem and scaler)

import jaxscale as js  # noqa: E402
from jaxscale.bounds import _feasibility  # noqa: E402

VARIANTS = ("full", "no-curve", "no-lookahead", "feasibility-1")


@contextlib.contextmanager
def cuts(variant: str):
    saved = _feasibility.feasible_speed.__defaults__
    if variant == "feasibility-1":
        _feasibility.feasible_speed.__defaults__ = (1, None)
    try:
        yield
    finally:
        _feasibility.feasible_speed.__defaults__ = saved


def scalers(paths, prob, variant: str):
    """The batch's scalers: toppra_compare's own (``make_scaler``), with the variant's parts removed."""

    def make(p):
        sc = tc.make_scaler(p, prob, "all", 0.1)
        la = sc.estimator.lookahead
        if variant in ("no-curve", "no-lookahead"):
            la = dataclasses.replace(la, curve_points=0)
        if variant == "no-lookahead":
            la = dataclasses.replace(la, points=0)
        sc = js.scaler.with_estimator(sc, lookahead=la)
        return sc, js.scaler_init(sc)

    return jax.block_until_ready(jax.jit(jax.vmap(make))(paths))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=VARIANTS)
    a = ap.parse_args()
    prob = tc.problems(0)[0]
    paths = tc.rp_batch(a.batch)  # the jittered ellipses of toppra_compare's throughput
    law = js.constant_speed(0.0, u0=float(prob["paths"][0].u_end))
    fns, scs = {}, {}
    for v in a.variants:
        scs[v] = scalers(paths, prob, v)
        t0 = time.perf_counter()
        with cuts(v):
            fns[v] = jax.jit(jax.vmap(lambda s: js.scale(s[0], law, a.steps, state=s[1]).traversal_time)).lower(
                scs[v]).compile()
        print(f"{v}: compiled in {time.perf_counter() - t0:.1f} s", flush=True)
    times: dict = {v: [] for v in a.variants}
    for _ in range(a.repeats):
        for v in a.variants:
            t0 = time.perf_counter()
            jax.block_until_ready(fns[v](scs[v]))
            times[v].append(time.perf_counter() - t0)
    n = a.batch * a.steps
    base = statistics.median(times["full"]) if "full" in times else None
    print(f"\nbatch {a.batch}, {a.steps} periods, {jax.devices()[0].platform}, float64")
    print("| variant | µs / path-step | − full |\n|---|---|---|")
    for v in a.variants:
        m = statistics.median(times[v])
        diff = f"{(m - base) / n * 1e6:+.1f}" if base is not None else "—"
        print(f"| {v} | {m / n * 1e6:.1f} | {diff} |")


if __name__ == "__main__":
    main()
