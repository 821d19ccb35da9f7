"""Sensor and actuator faults in the paper's closed loop: the study table.

    python benchmarks/faults.py [--start 2200] [--json F]

The paper's "full" scenario (RP robot, all five limits, look-ahead, exact model) with one
fault from period ``--start`` on (``jaxscale.testing.faults``): measurements lost (NaN) or
frozen for 10, 50 or 200 periods, a bias step of 0.5, 2 or 5 mrad (mm) on the measured q, an
actuator whose torque limit is 0.9, 0.8 or 0.7 of the model's. Per run: the path error, each
limit's worst excess (the set-point's q̇, q̈, q⃛, the commanded τ, τ̇; fractions of the range),
the periods the plant clipped the torque, the measurements the loop's guard rejected, the
traversal time.
"""

import argparse
import sys

import jax

jax.config.update("jax_enable_x64", True)

from jaxscale.testing import faults  # noqa: E402

ROWS = [("none", 0.0)] + [(k, s) for k, ss in (("lost", (10, 50, 200)), ("frozen", (10, 50, 200)),
                                               ("bias", (5e-4, 2e-3, 5e-3)), ("actuator", (0.9, 0.8, 0.7)))
                          for s in ss]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--start", type=int, default=2200, help="the period the fault starts")
    p.add_argument("--steps", type=int, help="periods per run (default: the scenario's)")
    p.add_argument("--json", help="write the rows here")
    a = p.parse_args()
    rows = faults.run(ROWS, a.start, a.steps, log=lambda s: print(s, file=sys.stderr))
    print("| fault | severity | path error [m] | q̇ | q̈ | q⃛ | τ | τ̇ | clipped | rejected | traversal [s] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['kind']} | {r['severity']:g} | {r['error_curve']:.3g} | {r['viol_qd']:.2g} | {r['viol_qdd']:.2g} "
              f"| {r['viol_qddd']:.2g} | {r['viol_tau']:.2g} | {r['viol_taud']:.2g} | {r['clipped']:.0f} "
              f"| {r['fault_periods']:.0f} | {r['traversal_time']:.3f} |")
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/faults.py", sys.argv[1:], {"start": a.start, "rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
