"""A speed-reduction request at a random period: limits through the transition, its length.

    python benchmarks/limits_online.py [--robot rp] [--cases 64] [--seed 11] [--curve 512] [--steps N] [--json F]

The property suite's random cases with ψ lowered to U(0.3, 0.7) at a random time
(``jaxscale.testing.online``): per case the transition window (from the request until every q̇ is
within its bound again) beside the slowest joint's Ruckig velocity brake from the same state,
and every limit re-checked outside jaxscale (the lowered velocity limit after the window).
"""

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

from jaxscale.testing import online  # noqa: E402

TOL = 1e-3  # the property suite's: a fraction of each limit's range


def summary(res: dict) -> dict:
    cs = res["cases"]
    braked = [c for c in cs if c["events"]]
    ratio = np.array([c["window"] / c["ruckig"] for c in braked if c["ruckig"] > 0])
    worst = {k: max(c["excess"][k] for c in cs) for k in cs[0]["excess"]}
    return {"cases": len(cs), "braked": len(braked),
            "failed": sum(bool(c["nan"] or c["empty"] or not c["finished"] or c["later_events"]
                               or max(c["excess"].values()) > TOL) for c in cs),
            "worst": worst, "window_median_s": float(np.median([c["window"] for c in braked])) if braked else None,
            "window_max_s": max((c["window"] for c in braked), default=None),
            "ratio_median": float(np.median(ratio)) if ratio.size else None,
            "ratio_min": float(np.min(ratio)) if ratio.size else None,
            "ratio_max": float(np.max(ratio)) if ratio.size else None, "seconds": res["seconds"]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robot", default="rp", choices=["rp", "panda7"])
    p.add_argument("--cases", type=int, default=64)
    p.add_argument("--seed", type=int, default=11)
    p.add_argument("--curve", type=int, default=512, help="points of the plan's velocity curve (0: none)")
    p.add_argument("--steps", type=int, help="horizon in periods (default: twice the property suite's)")
    p.add_argument("--json", help="write the summary and the per-case records here")
    a = p.parse_args()
    res = online.run(a.robot, a.cases, a.seed, steps=a.steps, curve=a.curve, log=lambda s: print(s, file=sys.stderr))
    x = summary(res)
    print("| robot | cases | braked | failed | worst excess: q̇ after, q̈, q⃛, τ | window median / max [s] "
          "| window / Ruckig brake: median (min–max) |")
    print("|---|---|---|---|---|---|---|")
    w = x["worst"]
    f = lambda v, spec=".3f": "—" if v is None else format(v, spec)  # noqa: E731
    print(f"| {a.robot} | {x['cases']} | {x['braked']} | {x['failed']} "
          f"| {w['qd_after']:.2g}, {w['qdd']:.2g}, {w['qddd']:.2g}, {w['tau']:.2g} "
          f"| {f(x['window_median_s'])} / {f(x['window_max_s'])} "
          f"| {f(x['ratio_median'], '.2f')} ({f(x['ratio_min'], '.2f')}–{f(x['ratio_max'], '.2f')}) |")
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/limits_online.py", sys.argv[1:],
                     {"robot": a.robot, "seed": a.seed, "summary": x, "cases": res["cases"]})
    return 0


if __name__ == "__main__":
    sys.exit(main())
