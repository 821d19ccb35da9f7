"""Compile time and program size of one scaler step, per robot.

    python benchmarks/compile_time.py [--robots rp panda7] [--lookaheads 0 16] [--dtypes float64]
                                      [--dynamics rnea_unrolled rnea_compact] [--curve N] [--json F]

The step is the one of ``step_latency.py`` (all five limits, model-based torque rows; the
dynamics forms of ``load_robot(dynamics=...)``): ``jax.jit(scaler_step).lower(...)``
(tracing; the StableHLO's size in characters is printed) then ``.compile()`` (XLA), each
timed once in a fresh trace cache. Compile time is what a user waits for before the first
step, and what each test that builds a new scaler configuration costs CI. To compare two
versions, run the script from each checkout (e.g. a ``git worktree``), one after the other
on the same machine.
"""

from __future__ import annotations

import argparse
import sys
import time

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
from step_latency import problem  # noqa: E402

import jaxscale as js  # noqa: E402


def measure(name: str, lookahead: int, dtype: str, dynamics: str, curve: int = 0) -> tuple[float, float, int]:
    scaler = problem(name, lookahead, dynamics, curve=curve if lookahead > 0 else 0)
    if dtype == "float32":
        scaler = jax.tree.map(
            lambda x: jnp.asarray(x, jnp.float32) if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating) else x, scaler)
    state = js.scaler_init(scaler)
    ref = js.reference_at(js.constant_speed(2.0), 0.0, scaler.path.u_end)
    jax.clear_caches()
    t0 = time.perf_counter()
    low = jax.jit(js.scaler_step).lower(scaler, state, ref)
    t1 = time.perf_counter()
    low.compile()
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, len(low.as_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", nargs="+", default=["rp", "panda7"])
    ap.add_argument("--lookaheads", nargs="+", type=int, default=[0, 16])
    ap.add_argument("--dtypes", nargs="+", default=["float64"], choices=["float32", "float64"])
    ap.add_argument("--dynamics", nargs="+", default=["rnea_unrolled", "rnea_compact"])
    ap.add_argument("--curve", type=int, default=0, help="points of the velocity curve where the look-ahead is on")
    ap.add_argument("--json", help="write the rows here, with a manifest")
    args = ap.parse_args()
    rows = []
    print(f"jax {jax.__version__}, {jax.devices()[0].platform}, jaxscale from {js.__file__}")
    print("| robot | dynamics | look-ahead | dtype | trace [s] | compile [s] | StableHLO [M chars] |")
    print("|---|---|---|---|---|---|---|")
    for name in args.robots:
        for dyn in args.dynamics:
            for la in args.lookaheads:
                for dt in args.dtypes:
                    tr, co, n = measure(name, la, dt, dyn, args.curve)
                    print(f"| {name} | {dyn} | {la} | {dt} | {tr:.1f} | {co:.1f} | {n / 1e6:.2f} |", flush=True)
                    rows.append({"robot": name, "dynamics": dyn, "lookahead": la, "dtype": dt, "trace_s": tr,
                                 "compile_s": co, "stablehlo_chars": n})
    if args.json:
        from jaxscale.testing.results import write_result

        write_result(args.json, "benchmarks/compile_time.py", sys.argv[1:], {"rows": rows},
                     extra={"curve": args.curve})


if __name__ == "__main__":
    main()
