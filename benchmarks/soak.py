"""Soak: a long online run of ``js.compile_step``, as a robot repeating its cycle runs it.

    python benchmarks/soak.py [--periods 1000000] [--dtypes float64 float32] [--speed 0.8]
                              [--lookahead 16] [--window 10000] [--json F]

The RP robot on the paper's ellipse driven lap after lap (a path of as many laps as the run
needs, u ∈ [0, 2π·laps]) with the paper's five limits and look-ahead (without the path's
plan: a 512-point velocity curve over a hundred laps would be a few points per lap, so the
look-ahead evaluates its preview points itself; a step is therefore not the latency
table's), the reference
u_d = v·t at a speed the limits allow everywhere, so that u follows u_d exactly once it has
caught up and any growth of u − u_d is drift. Each period the step is called from Python
with the state it returned, as a 1 kHz loop would. Reported per dtype: |u − u_d| in the first
and the last window of periods (its growth is the drift; float32 rounds u to ~6e-8·u), the
worst use of each limit by the step's own samples (q̇, q̈, q⃛ against their limits, τ, τ̇ of
the model), non-finite samples, empty intervals, the process's resident memory at the start
and the end of the run (after the first window), and the call latency's median and p99 in
the first and the last window.
"""

import argparse
import math
import statistics
import sys
import time
import warnings

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()  # as the command line and the other benchmarks (the manifest records it)
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402

# the paper's estimator alone (look-ahead 0) is timed on purpose
warnings.simplefilter("ignore", js.scaler.GuaranteeWarning)
from jaxscale.paper._paths import _ellipse_fn  # noqa: E402


def rss_mb() -> float:
    """The process's resident memory now (MB; /proc, Linux)."""
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * 4096 / 1e6


def used(x, lim) -> float:
    """Worst fraction of its limit that ``x`` uses (x/hi for x ≥ 0, x/lo below)."""
    lo, hi = np.asarray(lim.lo), np.asarray(lim.hi)
    return float(np.max(np.where(x >= 0, x / hi, x / lo)))


def soak(periods: int, dtype: str, speed: float, lookahead: int, window: int, log=print) -> dict:
    """One soak run; returns its record (see the module docstring)."""
    dt = 1e-3
    laps = math.ceil(speed * periods * dt / (2 * math.pi)) + 1
    f = jnp.float32 if dtype == "float32" else jnp.float64
    def cast(tree):  # every float leaf in the run's dtype
        return jax.tree.map(lambda x: jnp.asarray(x, f) if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating) else x,
                            tree)

    path = js.Path(_ellipse_fn, {"a": 0.4, "b": 0.8}, 2 * math.pi * laps)
    lim = js.paper.rp_limits()
    scaler = cast(js.Scaler(path,
                            js.BoundsEstimator(lim, robot=js.load_robot("rp"),
                                               lookahead=js.Lookahead(lookahead)), dt=dt))
    state = js.scaler_init(scaler, f(0.0))
    t0 = time.perf_counter()
    step = js.compile_step(scaler, state)
    compile_s = time.perf_counter() - t0
    names = ("qd", "qdd", "qddd", "tau", "taud")
    worst = dict.fromkeys(names, -np.inf)
    # written through now, so that their pages are resident before the first memory reading
    # (an untouched array's pages would count as growth when the loop fills them)
    lag = np.full(periods, np.nan)
    calls = np.full(periods, np.nan)
    bad = empty = 0
    rss = []
    for k in range(periods):
        u_d = speed * k * dt
        ref = js.Reference(u_d, speed, 0.0, 0.0)
        c0 = time.perf_counter()
        state, s = step(state, ref)
        calls[k] = time.perf_counter() - c0
        lag[k] = float(s.u) - u_d
        fields = (s.dq, s.ddq, s.dddq, s.extra.tau, s.extra.dtau)
        if not all(np.all(np.isfinite(x)) for x in fields) or not np.isfinite(s.u):
            bad += 1
        empty += int(np.any(s.empty))
        for name, x in zip(names, fields, strict=True):
            worst[name] = max(worst[name], used(x, getattr(lim, name)))
        if k == window or k == periods - 1:
            rss.append(rss_mb())
        if (k + 1) % 100000 == 0:
            log(f"  {dtype}: {k + 1} periods, |u − u_d| {abs(lag[k]):.3g}, rss {rss_mb():.0f} MB")
    first, last = slice(window, 2 * window), slice(periods - window, periods)
    us = calls * 1e6
    return {"dtype": dtype, "periods": periods, "speed": speed, "laps": laps, "lookahead": lookahead,
            "compile_s": compile_s, "lag_first": float(np.max(np.abs(lag[first]))),
            "lag_last": float(np.max(np.abs(lag[last]))), "u_end": float(state.filter.u),
            "worst_use": worst, "nonfinite": bad, "empty": empty,
            "rss_start_mb": rss[0], "rss_end_mb": rss[-1],
            "latency_first_us": [statistics.median(us[first]), float(np.percentile(us[first], 99))],
            "latency_last_us": [statistics.median(us[last]), float(np.percentile(us[last], 99))]}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--periods", type=int, default=1_000_000)
    p.add_argument("--dtypes", nargs="+", default=["float64", "float32"], choices=["float64", "float32"])
    p.add_argument("--speed", type=float, default=0.8, help="reference speed u̇_d (rad/s of the ellipse)")
    p.add_argument("--lookahead", type=int, default=16)
    p.add_argument("--window", type=int, default=10000, help="periods of the first and the last window")
    p.add_argument("--json", help="write the records here")
    a = p.parse_args()
    if a.periods < 3 * a.window:
        p.error(f"--periods: at least 3 windows ({3 * a.window}), got {a.periods}")
    rows = [soak(a.periods, d, a.speed, a.lookahead, a.window, log=lambda s: print(s, file=sys.stderr))
            for d in a.dtypes]
    print("| dtype | periods | max abs(u − u_d): first window | last window | worst limit use | non-finite | empty "
          "| memory start → end [MB] | latency first window: median / p99 [µs] | last window |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['dtype']} | {r['periods']} | {r['lag_first']:.3g} | {r['lag_last']:.3g} "
              f"| {max(r['worst_use'].values()):.6f} | {r['nonfinite']} | {r['empty']} "
              f"| {r['rss_start_mb']:.0f} → {r['rss_end_mb']:.0f} "
              f"| {r['latency_first_us'][0]:.0f} / {r['latency_first_us'][1]:.0f} "
              f"| {r['latency_last_us'][0]:.0f} / {r['latency_last_us'][1]:.0f} |")
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/soak.py", sys.argv[1:], {"rows": rows})
    return 0


if __name__ == "__main__":
    sys.exit(main())
