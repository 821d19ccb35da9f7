"""Randomised property suite: random splines, asymmetric limits, reference laws and start points.

    python benchmarks/property_suite.py [--cases 100000] [--chunk 2048 [512]] [--seed 0] [--robots rp panda7]
                                        [--json out.json] [--max-seconds S] [--curve 512] [--first-chunk K]
                                        [--plan-chunk C] [--split-steps 3500] [--straggler-batch B]
                                        [--loops auto|rolled|unrolled] [--dynamics rnea|rnea_unrolled|rnea_compact|mjx]
    python benchmarks/property_suite.py --merge a.json b.json [...] [--json out.json]

The cases, their checks and the JSON's layout: :mod:`jaxscale.testing.cases`.
"""

from __future__ import annotations

import argparse
import json
import sys

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from jaxscale._util.progress import bar  # noqa: E402
from jaxscale.dynamics import DYNAMICS  # noqa: E402
from jaxscale.testing.cases import CURVE, merge, run  # noqa: E402
from jaxscale.testing.results import write_result  # noqa: E402


def row(r: dict) -> str:
    c, w = r["counts"], r["worst"]
    return (f"| {r['robot']} | {r['cases']} | {r['failed']} | {r.get('violated', '—')} "
            f"| {c['qd']} | {c['qdd']} | {c['qddd']} | {c['tau']} "
            f"| {c['taud']} | "
            f"{c['nan']} | {c['unfinished']} | {c['empty']} | "
            + " ".join(f"{w[k]:.1e}" for k in ("qd", "qdd", "qddd", "tau", "taud"))
            + f" | {r['traversal_time_median']:.3f} | {r['seconds']:.0f} |")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=100000, help="total, split evenly over the robots")
    ap.add_argument("--chunk", type=int, nargs="*", default=[2048], help="one value, or one per robot")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--json", default=None)
    ap.add_argument("--curve", type=int, default=CURVE,
                    help="points of the scalers' plan (js.Lookahead.curve_points); 0: none")
    ap.add_argument("--plan-chunk", type=int, default=0,
                    help="js.Lookahead.plan_chunk: plan samples evaluated at once per case (0: all; "
                         "bounds the plan's memory for big chunks of cases)")
    ap.add_argument("--max-seconds", type=float, default=float("inf"), help="per robot; stops after a chunk")
    ap.add_argument("--first-chunk", type=int, default=0,
                    help="skip the seed's first K chunks (drawn and dropped): continue a run cut short")
    ap.add_argument("--loops", default="auto", choices=["auto", "rolled", "unrolled"],
                    help="the bisections rolled or unrolled (auto: by platform; the GPU's unrolled program "
                         "compiles for minutes for the 7-DOF arm)")
    ap.add_argument("--split-steps", type=int, default=3500,
                    help="run each chunk this many steps, then resume its stragglers apart (0: one pass; "
                         "the outputs are the same, see jaxscale.testing.cases.run)")
    ap.add_argument("--straggler-batch", type=int, default=0,
                    help="cases resumed at once past --split-steps (0: a sixteenth of the chunk)")
    ap.add_argument("--dynamics", default=None, choices=list(DYNAMICS),
                    help="js.load_robot's dynamics (default: its default)")
    ap.add_argument("--merge", nargs="+", default=None, metavar="JSON",
                    help="add up these runs' JSONs (disjoint chunk ranges of one seed, per robot); no run")
    a = ap.parse_args()
    header = ("| robot | cases | failed | violated | q̇ | q̈ | q⃛ | τ | τ̇ | NaN | unfinished | empty interval "
              "| worst (q̇ q̈ q⃛ τ τ̇) | median T [s] | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    if a.merge:
        by_robot: dict[str, list[dict]] = {}
        for f in a.merge:
            d = json.load(open(f))
            for r in d["data"] if isinstance(d, dict) else d:  # with its manifest, or a bare list
                by_robot.setdefault(r["robot"], []).append(r)
        res = [merge(parts) for parts in by_robot.values()]
        if a.json:
            write_result(a.json, "benchmarks/property_suite.py", sys.argv[1:], res)
        for r in res:
            print(f"{r['robot']}: seed {r['seed']}, cases {' '.join(f'{lo}–{hi}' for lo, hi in r['ranges'])}")
        print(header, *map(row, res), sep="\n")
        return
    print(f"jax {jax.__version__}, device {jax.devices()[0].device_kind}")
    if len(a.chunk) not in (1, len(a.robots)):
        raise SystemExit(f"--chunk: give one value or one per robot ({len(a.robots)}), got {len(a.chunk)}")
    sizes = a.chunk * len(a.robots) if len(a.chunk) == 1 else a.chunk
    res = []

    def dump(partial):  # the JSON is rewritten after every chunk: a run cut short keeps its figures
        print(f"{partial['robot']}: {bar(partial['cases'], a.cases // len(a.robots))} cases, "
              f"{partial['failed']} failed, {partial['seconds']:.0f} s", file=sys.stderr, flush=True)
        if a.json:
            write_result(a.json, "benchmarks/property_suite.py", sys.argv[1:], res + [partial])

    for i, r in enumerate(a.robots):  # each robot's row is printed as soon as it is done
        res.append(run(r, a.cases // len(a.robots), sizes[i], a.seed + i, a.tol, max_seconds=a.max_seconds,
                       on_chunk=dump, curve=a.curve, first_chunk=a.first_chunk, loops=a.loops,
                       dynamics=a.dynamics, plan_chunk=a.plan_chunk, split_steps=a.split_steps,
                       straggler_batch=a.straggler_batch))
        print(header, row(res[-1]), sep="\n", flush=True)
    print(header, *map(row, res), sep="\n")


if __name__ == "__main__":
    main()
