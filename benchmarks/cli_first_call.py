"""The command line's first call: ``jaxscale scale`` on a 7-DOF spline, as a user runs it.

    python benchmarks/cli_first_call.py [--robot panda7] [--duration 4] [--json F]

A problem file of the 7-DOF arm (a 5-waypoint spline around its home pose, the five limits
of ``js.paper.panda_limits``, constant speed 0.5, T = 1 ms, the defaults: look-ahead 16 and
the 512-point plan) is scaled by ``jaxscale scale`` in a fresh process, twice: first with an
empty persistent compilation cache (``JAXSCALE_CACHE_DIR`` a new folder: everything is
compiled), then with the cache the first call filled (what a second call with the same
shapes costs). For each call: the process's wall time, its peak resident memory, and the
command's own report of the first chunk ("compiled and ran the first 1000 periods in X s":
the plan and the scan compiled and the first 1000 periods run). XLA_FLAGS as the command
sets them (unset here, so its defaults).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time

import numpy as np
from step_latency import HOME  # the 7-DOF problem's home pose


def problem(duration: float) -> dict:
    """The benchmark's problem file (the path of ``step_latency.py``'s 7-DOF problem)."""
    import jaxscale as js

    lim = js.paper.panda_limits()
    limits = {k: [np.asarray(v.lo, float).tolist(), np.asarray(v.hi, float).tolist()]
              for k, v in lim._asdict().items() if v is not None}
    wp = HOME + np.random.default_rng(0).uniform(-0.5, 0.5, (5, 7))
    return {"robot": "panda7", "path": {"kind": "spline", "waypoints": wp.tolist()},
            "time_law": {"kind": "constant_speed", "speed": 0.5}, "limits": limits,
            "dt": 0.001, "duration": duration}


# the console script's own code (``jaxscale = jaxscale.cli:main``), reporting the process's peak RSS
CHILD = ("import resource, sys\nfrom jaxscale.cli import main\nrc = main(sys.argv[1:])\n"
         "print('peak_rss_kb', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, file=sys.stderr)\nsys.exit(rc)")


def run(src: str, out: str, cache: str) -> dict:
    """One ``jaxscale scale`` process: wall time, its peak RSS, the first chunk's time, the summary."""
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["JAXSCALE_CACHE_DIR"] = cache
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", CHILD, "scale", src, "-o", out], env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"jaxscale scale exited {p.returncode}:\n{p.stderr[-2000:]}")
    chunk = re.search(r"compiled and ran the first (\d+) periods in ([\d.]+) s", p.stderr)
    rss = re.search(r"peak_rss_kb (\d+)", p.stderr)
    return {"wall_s": wall, "max_rss_mb": int(rss.group(1)) / 1024, "first_chunk_s": float(chunk.group(2)),
            "summary": p.stdout.strip().splitlines()[-1]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=4.0, help="the problem's horizon [s]")
    ap.add_argument("--json", help="write the rows here, with a manifest")
    a = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "panda7.json")
        with open(src, "w") as f:
            json.dump(problem(a.duration), f)
        cache = os.path.join(tmp, "cache")
        print("| call | compilation cache | wall [s] | first 1000 periods [s] | peak RSS [MB] |")
        print("|---|---|---|---|---|")
        for call, state in (("first", "empty"), ("second", "filled by the first")):
            r = run(src, os.path.join(tmp, "out.npz"), cache)
            rows.append({"robot": "panda7", "call": call, "cache": state, "duration": a.duration, **r})
            print(f"| {call} | {state} | {r['wall_s']:.1f} | {r['first_chunk_s']} | {r['max_rss_mb']:.0f} |",
                  flush=True)
        print(rows[-1]["summary"])
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/cli_first_call.py", sys.argv[1:], {"rows": rows})


if __name__ == "__main__":
    main()
