"""Minimum-time use at longer control periods: what a coarser T buys in throughput, and what
it costs in traversal time and in limit violations between the samples.

    python benchmarks/control_period.py [--periods-ms 1 2 5 10 20 50] [--batch 100] [--repeats 3] [--json F]

The RP problem of ``toppra_compare.py`` (its ellipse, all five limits, look-ahead 16, the
512-point velocity curve, u_d = u_end from t = 0), with the scaler's period T set to each
value. jaxscale's cost is per period, so paths/s grows as 1/T; the question is how far T can
grow before the motion changes or a limit is broken *between* samples, where a robot
controller running at 1 kHz or faster would still read the set-point.

Re-check: the filter applies a constant jerk u⃛_k over [t_k, t_k + T), so u(t) between two
samples is the cubic u_k + u̇_k τ + ü_k τ²/2 + u⃛_k τ³/6 exactly. It is evaluated every
0.1 ms (``--fine-ms``, the spacing of TOPP-RA's re-check in ``toppra_compare.py``), q and its
derivatives by the path's own derivatives (q = f(u), q̇ = f'u̇, q̈ = f''u̇² + f'ü), q⃛ and τ̇ by
finite differences on that grid, τ by MuJoCo's C ``mj_inverse``: violations as fractions of
each limit's range, as in ``toppra_compare.py``.

Throughput: ``toppra_compare.throughput`` (the vmapped ``scale``, each path's scaler built
inside the timed program, compiled ahead of time) on ``--batch`` jittered ellipses, with
ceil(1.3 × T_TOPP-RA / T) periods a path; TOPP-RA's paths/s (q̇ + q̈, N = 100 grid, one path
after another) in the same run, for the ratio of the CPU throughput target. Also timed alone: the
batch's velocity curves (``curve_rate``), a cost per path that no choice of T removes.
``--json``: the rows with a manifest (``benchmarks/report.py`` renders them).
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
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import toppra_compare as tc  # noqa: E402  (benchmarks/toppra_compare.py: its RP problem, scaler, re-check)

import jaxscale as js  # noqa: E402
from jaxscale.testing import peers  # noqa: E402

KEYS = ("qd", "qdd", "qddd", "tau", "taud")


def between_samples(path: js.Path, samples, n: int, dt: float, fine: float):
    """(q, q̇, q̈) of the first n periods on a grid of spacing ``fine``, by the exact cubic u(t)
    of each period (the samples' u, u̇, ü and the jerk u⃛ applied over it)."""
    m = max(1, round(dt / fine))
    tau = np.arange(m) * (dt / m)
    u, du, ddu, dddu = (np.asarray(x)[:n, None] for x in (samples.u, samples.du, samples.ddu, samples.dddu))

    def cubic(t):  # (u, u̇, ü) at t into each period
        return u + du * t + ddu * t**2 / 2 + dddu * t**3 / 6, du + ddu * t + dddu * t**2 / 2, ddu + dddu * t

    # the cubic at the end of each period must be the next sample's state (the integrator chain)
    for name, end, nxt in zip(("u", "u̇", "ü"), cubic(dt), (samples.u, samples.du, samples.ddu), strict=True):
        nxt = np.asarray(nxt)[1:n, None]  # up to the sample that reached the end
        gap = np.max(np.abs(end[: n - 1] - nxt) / (1.0 + np.abs(nxt)), initial=0.0)
        if not gap < 1e-9:
            raise RuntimeError(f"{name} at a period's end differs from the next sample by {gap:.2g}")
    uf, duf, dduf = (x.reshape(-1) for x in cubic(tau))
    f, f1, f2, _ = jax.jit(jax.vmap(lambda x: js.path_derivatives(path, x)[:4]))(jnp.asarray(uf))
    f, f1, f2 = (np.asarray(x) for x in (f, f1, f2))
    return f, f1 * duf[:, None], f2 * duf[:, None] ** 2 + f1 * dduf[:, None], dt / m


def quality(path: js.Path, prob: dict, n_steps: int, fine: float):
    """Traversal time and the between-sample violations of one run at the period ``tc.DT``."""
    sc = tc.make_scaler(path, prob, "all", 0.1)
    law = js.constant_speed(0.0, u0=float(path.u_end))
    tr = jax.block_until_ready(jax.jit(js.scale, static_argnums=2)(sc, law, n_steps))
    done = np.asarray(tr.samples.done)
    if not done.any():
        raise RuntimeError(f"the path did not reach its end in {n_steps} periods of {tc.DT} s")
    n = int(np.argmax(done)) + 1
    q, dq, ddq, h = between_samples(path, tr.samples, n, tc.DT, fine)
    viol = tc.recheck(prob["c"], mujoco.MjData(prob["c"]), q, dq, ddq, h, prob["limits"])
    return float(tr.traversal_time), viol, bool(tr.any_empty), bool(tr.any_bad)


def curve_rate(prob: dict, batch: int, repeats: int) -> float:
    """paths/s of building the batch's scalers alone (their velocity curves: 511 cells × 8
    feasibility bounds a path, independent of T): the most paths/s as T grows."""
    paths = tc.rp_batch(batch)  # the batch of toppra_compare.throughput
    fn = jax.jit(jax.vmap(lambda p: js.bounds.build_plan(tc.make_scaler(p, prob, "all", 0.1)).curve))
    fn = fn.lower(paths).compile()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(paths))
        times.append(time.perf_counter() - t0)
    return batch / statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--periods-ms", type=float, nargs="*", default=[1.0, 2.0, 5.0, 10.0, 20.0, 50.0])
    ap.add_argument("--batch", type=int, default=100, help="paths of the throughput batch (0: no throughput)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fine-ms", type=float, default=0.1, help="spacing of the re-check")
    ap.add_argument("--grid", type=int, default=100, help="TOPP-RA's grid")
    ap.add_argument("--json", help="write the rows here, with a manifest")
    a = ap.parse_args()
    for name, x in (("--periods-ms", min(a.periods_ms, default=1.0)), ("--fine-ms", a.fine_ms)):
        if not x > 0:
            raise SystemExit(f"{name}: must be > 0")
    prob = tc.problems(0)[0]
    path = prob["paths"][0]
    T_all, _, _ = tc.run_toppra(path, prob, "all", a.grid)  # its q̇, q̈, τ optimum
    secs = [tc.run_toppra(path, prob, "va", a.grid)[1] for _ in range(max(3, a.repeats))]
    topp_rate = 1.0 / statistics.median(secs)
    print(f"jax {jax.__version__}, device {jax.devices()[0].device_kind}; RP ellipse, all five limits; "
          f"TOPP-RA (q̇, q̈, τ; N = {a.grid}) T = {T_all:.4f} s; TOPP-RA q̇ + q̈: {topp_rate:.1f} paths/s "
          f"(median of {len(secs)}); re-check every {a.fine_ms} ms")
    curve = float("nan")
    if a.batch:
        curve = curve_rate(prob, a.batch, a.repeats)
        print(f"velocity curves alone, batch {a.batch}: {curve:.1f} paths/s ({curve / topp_rate:.3f} × TOPP-RA's)")
    print("\n| T [ms] | periods a path | traversal [s] | / TOPP-RA's | violations between samples "
          "(q̇ q̈ q⃛ τ τ̇) | empty / bad | paths/s (batch) | compile [s] | / TOPP-RA's paths/s |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    for ms in a.periods_ms:
        # the period of the scalers make_scaler builds (jaxscale.testing.peers reads its own DT)
        peers.DT = tc.DT = ms * 1e-3
        T, viol, empty, bad = quality(path, prob, int(np.ceil(3.0 * T_all / tc.DT)), a.fine_ms * 1e-3)
        n_steps = int(np.ceil(1.3 * T_all / tc.DT))
        rate, comp = tc.throughput(prob, "all", a.batch, n_steps, a.repeats) if a.batch else (float("nan"),) * 2
        v = " ".join(f"{viol[k]:.1e}" for k in KEYS)
        print(f"| {ms:g} | {n_steps} | {T:.4f} | {T / T_all:.3f} | {v} | {empty} / {bad} | {rate:.1f} ({a.batch}) | "
              f"{comp:.0f} | {rate / topp_rate:.3f} |", flush=True)
        rows.append({"period_ms": ms, "periods": n_steps, "traversal_s": T, "toppra_T_s": T_all,
                     "violations": {k: viol[k] for k in KEYS}, "empty": empty, "bad": bad,
                     "batch": a.batch, "paths_per_s": rate, "compile_s": comp, "toppra_paths_per_s": topp_rate})
    if a.json:
        from jaxscale.testing.results import write_result
        write_result(a.json, "benchmarks/control_period.py", sys.argv[1:],
                     {"rows": rows, "curve_paths_per_s": curve, "toppra_paths_per_s": topp_rate, "toppra_T_s": T_all},
                     extra={"batch": a.batch, "grid": a.grid, "fine_ms": a.fine_ms})


if __name__ == "__main__":
    main()
