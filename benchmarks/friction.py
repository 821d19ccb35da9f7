"""Torque limits under real Coulomb friction, with and without the friction-robust rows.

    python benchmarks/friction.py [--robot rp] [--cases 64] [--seed 5] [--bands 0 0.1 0.2 0.3]
                                  [--steps N] [--json F]

The property suite's random cases (``jaxscale.testing.cases``) scaled once per friction band
δ (``js.load_robot(..., friction_band=δ)``; 0: the model's V₂·tanh(q̇/ε) alone), every
sample's torque re-checked by MuJoCo's C ``mj_inverse`` with MuJoCo's own friction loss and
with the model's tanh term (``jaxscale.testing.friction``). Per δ: the worst excess over the
torque limits and the number of cases over 1e-6 of the range for each, and the traversal
time against δ = 0 case by case (the cost of the robust rows).
"""

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

from jaxscale.testing import cases, friction  # noqa: E402

TOL = 1e-6  # an excess counted as one, a fraction of the torque range


def summary(records: list[dict]) -> list[dict]:
    """One row per δ: worst excesses, cases over TOL, traversal-time ratios to the first δ."""
    base = np.asarray(records[0]["T"])
    rows = []
    for r in records:
        t = np.asarray(r["T"])
        ok = np.isfinite(t) & np.isfinite(base)
        ratio = t[ok] / base[ok]  # over the cases finished with both bands (none: NaN)
        stat = lambda f: float(f(ratio)) if ratio.size else float("nan")  # noqa: E731
        rows.append({"band": r["band"], "cases": len(r["T"]),
                     "mujoco_worst": max(r["mujoco"]), "mujoco_over": int(sum(x > TOL for x in r["mujoco"])),
                     "tanh_worst": max(r["tanh"]), "tanh_over": int(sum(x > TOL for x in r["tanh"])),
                     "time_ratio_median": stat(np.median), "time_ratio_max": stat(np.max),
                     "time_ratio_min": stat(np.min), "unfinished": int(np.sum(~np.isfinite(r["T"]))),
                     "empty": int(sum(r["empty"])), "seconds": r["seconds"]})
    return rows


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robot", default="rp", choices=["rp", "panda7"])
    p.add_argument("--cases", type=int, default=64)
    p.add_argument("--seed", type=int, default=5)
    p.add_argument("--bands", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3])
    p.add_argument("--steps", type=int, help="horizon in periods (1 ms; default: the property suite's)")
    p.add_argument("--json", help="write the rows and the per-case records here")
    a = p.parse_args()
    steps = a.steps or cases.STEPS[a.robot]
    records = friction.run(a.robot, a.cases, a.seed, a.bands, steps, log=lambda s: print(s, file=sys.stderr))
    rows = summary(records)
    print(f"{a.robot}, {a.cases} cases (seed {a.seed}); excess: worst over the torque limits, fraction of range\n")
    print("| δ | MuJoCo friction loss: worst | cases > 1e-6 | tanh model: worst | cases > 1e-6 "
          "| traversal / δ=0: median | min | max | unfinished | empty |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for x in rows:
        print(f"| {x['band']:g} | {x['mujoco_worst']:.3g} | {x['mujoco_over']}/{x['cases']} | {x['tanh_worst']:.3g} "
              f"| {x['tanh_over']}/{x['cases']} | {x['time_ratio_median']:.4f} | {x['time_ratio_min']:.4f} "
              f"| {x['time_ratio_max']:.4f} | {x['unfinished']} | {x['empty']} |")
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/friction.py", sys.argv[1:],
                     {"robot": a.robot, "seed": a.seed, "rows": rows, "records": records})
    return 0


if __name__ == "__main__":
    sys.exit(main())
