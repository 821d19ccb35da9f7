"""jaxscale's minimum-time use against TOPP-RA: traversal time, limit violations, cost.

    python benchmarks/toppra_compare.py [--panda-paths 3] [--batches 1 100 1000] [--grid 100] [--json F]

The problems, the limit sets, both methods' runs and the re-check outside either are those of
:mod:`jaxscale.testing.peers` (its docstring says what each is).

Throughput: the vmapped ``scale`` is compiled ahead of time ("compile [s]" is compilation
alone); ``--repeats`` runs are then timed, the first of them also checking that every path
of the batch reached its end; paths/s is batch / median run time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402
from jaxscale.testing.peers import (  # noqa: E402, F401  (the names sibling scripts read as tc.X)
    CURVE,
    DT,
    HOME,
    SAFETY,
    make_scaler,
    problems,
    recheck,
    rp_batch,
    run_jaxscale,
    run_toppra,
    subset,
)


def throughput(prob, which, batch, n_steps, repeats):
    """paths/s of the vmapped ``scale`` on ``batch`` copies of the problem's paths (axes/waypoints jittered)."""
    base = prob["paths"]
    if prob["name"] == "rp":
        stacked = rp_batch(batch)
    else:
        rng = np.random.default_rng(1)
        paths = [base[i % len(base)] for i in range(batch)]
        paths = [js.Path(p.fn, jax.tree.map(lambda x: x * (1 + 0.01 * rng.standard_normal()), p.params), p.u_end)
                 for p in paths]
        stacked = js.stack_paths(paths)
    law = js.constant_speed(0.0, u0=float(base[0].u_end))
    # each path's scaler, velocity curve included, is built inside the timed program
    fn = jax.jit(jax.vmap(lambda p: js.scale(make_scaler(p, prob, which, 0.1), law, n_steps).traversal_time))
    t0 = time.perf_counter()
    fn = fn.lower(stacked).compile()  # compile alone (the first call would also run the whole batch)
    compile_s = time.perf_counter() - t0

    def timed_run() -> tuple[float, np.ndarray]:
        t0 = time.perf_counter()
        T = np.asarray(fn(stacked))  # the copy to the host waits for the device
        return time.perf_counter() - t0, T

    # already compiled, so the first run is timed too (a batch of 10 000 runs for minutes on a GPU)
    first, T = timed_run()
    assert bool(np.all(np.isfinite(T))), "a path of the batch did not reach its end"
    times = [first] + [timed_run()[0] for _ in range(repeats - 1)]
    return batch / statistics.median(times), compile_s


def main() -> None:
    global SAFETY, CURVE
    ap = argparse.ArgumentParser()
    ap.add_argument("--panda-paths", type=int, default=3)
    ap.add_argument("--grid", type=int, default=100)
    ap.add_argument("--batches", type=int, nargs="*", default=[1, 100, 1000])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--margin", type=float, default=0.1)
    ap.add_argument("--problems", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--skip-quality", action="store_true")
    ap.add_argument("--safety", type=float, default=1.0, help="js.Lookahead.safety")
    ap.add_argument("--curve", type=int, default=CURVE, help="points of the velocity curve; 0: none")
    ap.add_argument("--json", help="write the quality and throughput rows here, with a manifest")
    a = ap.parse_args()
    SAFETY, CURVE = a.safety, a.curve
    print(f"jax {jax.__version__}, device {jax.devices()[0].device_kind}, toppra grid N = {a.grid}, "
          f"look-ahead safety {a.safety}, feasibility margin {a.margin}, velocity curve {a.curve}")
    probs = [p for p in problems(a.panda_paths) if p["name"] in a.problems]
    keys = ("qd", "qdd", "qddd", "tau", "taud")
    quality, rates = [], []
    if not a.skip_quality:
        print("\n| robot | path | limits | TOPP-RA T [s] | jaxscale T [s] | ratio | TOPP-RA s/path | "
              "TOPP-RA violations (q̇ q̈ q⃛ τ τ̇) | jaxscale violations (q̇ q̈ q⃛ τ τ̇) | FD q̇ err |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for prob in probs:
            for i, path in enumerate(prob["paths"]):
                for which in ("va", "vt", "all"):
                    T_t, sec, v_t = run_toppra(path, prob, which, a.grid)
                    n_steps = int(np.ceil(3.0 * (T_t or 5.0) / DT))
                    T_j, v_j = run_jaxscale(path, prob, which, n_steps, a.margin)
                    fmt = lambda v: " ".join(f"{v[k]:.1e}" for k in keys) if v else "failed"  # noqa: E731
                    ratio = T_j / T_t if T_t else float("nan")
                    print(f"| {prob['name']} | {i} | {which} | {T_t or float('nan'):.3f} | {T_j:.3f} | {ratio:.3f} | "
                          f"{sec:.4f} | {fmt(v_t)} | {fmt(v_j)} | {v_j['fd_qd']:.1e} |", flush=True)
                    quality.append({"robot": prob["name"], "path": i, "limits": which, "toppra_T": T_t,
                                    "jaxscale_T": T_j, "ratio": ratio, "toppra_s_per_path": sec,
                                    "toppra_violations": v_t and {k: v_t[k] for k in keys},
                                    "jaxscale_violations": {k: v_j[k] for k in keys}, "fd_qd_err": v_j["fd_qd"]})
    print("\n| robot | limits | method | batch | paths/s | compile [s] |")
    print("|---|---|---|---|---|---|")
    for prob in probs:
        path = prob["paths"][0]
        for which in ("va", "vt"):
            secs = [run_toppra(path, prob, which, a.grid)[1] for _ in range(max(3, a.repeats))]
            print(f"| {prob['name']} | {which} | TOPP-RA | 1 (sequential) | {1 / statistics.median(secs):.1f} | — |",
                  flush=True)
            rates.append({"robot": prob["name"], "limits": which, "method": "toppra", "batch": 1,
                          "paths_per_s": 1 / statistics.median(secs), "compile_s": None})
        T_t = run_toppra(path, prob, "all", a.grid)[0] or 5.0
        n_steps = int(np.ceil(1.3 * T_t / DT))
        for b in a.batches:
            rate, comp = throughput(prob, "all", b, n_steps, a.repeats)
            print(f"| {prob['name']} | all five ({n_steps} steps) | jaxscale | {b} | {rate:.1f} | {comp:.0f} |",
                  flush=True)
            rates.append({"robot": prob["name"], "limits": "all", "method": "jaxscale", "batch": b, "steps": n_steps,
                          "paths_per_s": rate, "compile_s": comp})
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/toppra_compare.py", sys.argv[1:], {"quality": quality, "throughput": rates},
                     extra={"grid": a.grid, "safety": a.safety, "margin": a.margin, "curve": a.curve})


if __name__ == "__main__":
    main()
