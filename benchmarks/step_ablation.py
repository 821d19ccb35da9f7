"""Where an unbatched online step's time goes: ``js.compile_step`` latency with each of its
loops cut to one round (timing only: the cut steps' outputs are wrong).

    python benchmarks/step_ablation.py [--robot panda7] [--steps 2000] [--lookahead 16 --curve 512] [--loop]
                                       [--sync] [--json F]

Variants: ``full``; ``filter-1`` (the filter's root bisection, 40 rounds in float64, cut to
one); ``ramp-0`` (the ramp-length search inside each of those rounds replaced by its upper
end); ``feasibility-1`` (the feasibility bound's 40-round bisection cut to one); ``none``
(all three). Each variant is traced with its cuts and compiled, then the variants are timed
in interleaved blocks of ``--block`` steps (the VM's load drifts: side by side is what
compares); the difference to ``full`` is what that loop costs per step. ``none`` is the
straight-line part of the step, a chain of small XLA:CPU kernels; "kernels" counts the
compiled program's top-level instructions other than parameters, constants and tuples
(a loop counts once; ``dynamics.count_kernels``). ``--sync``: ``jax_cpu_enable_async_dispatch``
off, as ``step_latency.py --sync``; ``--json``: the rows with a manifest.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import step_latency as sl  # noqa: E402
from dynamics import count_kernels  # noqa: E402  (benchmarks/dynamics.py, the same count)

import jaxscale as js  # noqa: E402
from jaxscale.bounds import _feasibility  # noqa: E402
from jaxscale.filter import _filter  # noqa: E402
from jaxscale.scaler import CompiledStep  # noqa: E402

VARIANTS = ("full", "filter-1", "ramp-0", "feasibility-1", "none")


@contextlib.contextmanager
def cuts(variant: str):
    saved = _filter._iterations, _filter._ramp_length, _feasibility.feasible_speed.__defaults__
    if variant in ("filter-1", "none"):
        _filter._iterations = lambda dtype: 1
    if variant in ("ramp-0", "none"):
        _filter._ramp_length = lambda lands, k_max: jax.lax.stop_gradient(k_max)
    if variant in ("feasibility-1", "none"):
        _feasibility.feasible_speed.__defaults__ = (1, None)
    try:
        yield
    finally:
        _filter._iterations, _filter._ramp_length, _feasibility.feasible_speed.__defaults__ = saved


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robot", default="panda7")
    ap.add_argument("--steps", type=int, default=2000, help="timed steps per variant")
    ap.add_argument("--block", type=int, default=500)
    ap.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=VARIANTS)
    ap.add_argument("--lookahead", type=int, default=0, help="preview points (0: none)")
    ap.add_argument("--curve", type=int, default=0, help="points of the path's plan (0: none)")
    ap.add_argument("--loop", action="store_true",
                    help="compile_step as users get it (the step in its one-trip while loop)")
    ap.add_argument("--sync", action="store_true", help="jax_cpu_enable_async_dispatch off")
    ap.add_argument("--json", help="write the rows here, with a manifest")
    a = ap.parse_args()
    if a.sync:
        jax.config.update("jax_cpu_enable_async_dispatch", False)
    sc = sl.problem(a.robot, a.lookahead, curve=a.curve)
    u_end = float(sc.path.u_end)
    steps = {}
    init = js.scaler_init(sc)
    for v in a.variants:
        with cuts(v):
            steps[v] = CompiledStep(sc, init, loop=a.loop)
    ns = {v: [] for v in steps}
    for _ in range(max(1, a.steps // a.block)):
        for v, step in steps.items():
            state = init
            for k in range(min(a.block, a.steps)):
                ref = sl.online_reference(k, u_end)
                t0 = time.perf_counter_ns()
                state, sample = step(state, ref)
                jax.block_until_ready(sample.q)
                ns[v].append(time.perf_counter_ns() - t0)
    print(f"{a.robot}, js.compile_step, {len(ns[a.variants[0]])} steps per variant in blocks of {a.block} "
          f"(CPU, float64, look-ahead {a.lookahead}, plan {a.curve}, loop {a.loop})")
    print("| variant | median µs | p99 µs | top-level kernels |")
    print("|---|---|---|---|")
    rows = []
    for v, x in ns.items():
        med, p99 = sl.stats(x)
        kernels = count_kernels(steps[v].compiled.as_text())
        print(f"| {v} | {med:.1f} | {p99:.1f} | {kernels} |", flush=True)
        rows.append({"robot": a.robot, "lookahead": a.lookahead, "curve": a.curve, "variant": v,
                     "median_us": med, "p99_us": p99, "kernels": kernels})
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/step_ablation.py", sys.argv[1:], {"rows": rows},
                     extra={"async_dispatch": not a.sync, "loop": a.loop, "block": a.block})


if __name__ == "__main__":
    main()
