"""Online step latency: one scaler step called from Python the way a 1 kHz loop calls it.

    python benchmarks/step_latency.py [--steps 10000] [--robots rp panda7] [--dynamics rnea mjx]

One step = bounds (kinematic rows, torque and torque-rate rows of the MJX model, the
feasibility bound, optionally the look-ahead) + filter + path generator, compiled once;
then called step by step with the state fed back, timing each call with
``time.perf_counter_ns`` (the result blocked on). Variants:
  jit        ``jax.jit(scaler_step)`` called with (scaler, state, reference);
  aot        ``jax.jit(...).lower(...).compile()`` with the scaler closed over (no pytree
             flattening of the scaler per call), the reference computed inside;
  js.compile_step  the library's ahead-of-time step, the reference passed as plain floats
             (what a control loop with its own u_d sample calls);
  k-per-call a ``lax.scan`` of k steps per call (latency per call / k: what batching
             cycles buys when the references of the next k periods are known);
  noop       a compiled x + 1 (the dispatch floor of a jitted call from Python).
Ruckig (``ruckig.Ruckig(n, 1 ms)``): per-cycle ``update`` of a state-to-target motion with
the same number of joints, velocity/acceleration/jerk limits, re-targeted when reached.
float64 on CPU; medians and p99 in µs.

Options: ``--sync`` runs programs on the calling thread (``jax_cpu_enable_async_dispatch``
off: no thread switch per call, what a control loop that owns its process can set);
``--small-loops`` sets XLA:CPU's small-while-loop byte threshold high (XLA_FLAGS, before
JAX starts) so that ``js.compile_step``'s one-trip loop is emitted as a single kernel;
``--json`` writes the medians, p99s, kernel counts and the raw latencies (µs) with a
manifest; ``--plot`` a histogram PNG of the ``js.compile_step`` latencies against Ruckig's.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

from jaxscale._util.env import SMALL_LOOP_OPTION, set_default_xla_flags

SMALL_LOOPS = f"--xla_backend_extra_options={SMALL_LOOP_OPTION}=1000000000"
set_default_xla_flags(SMALL_LOOPS if "--small-loops" in sys.argv else "")
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from dynamics import count_kernels  # noqa: E402  (benchmarks/dynamics.py, the same count)

import jaxscale as js  # noqa: E402

# the paper's estimator alone (look-ahead 0) is timed on purpose
warnings.simplefilter("ignore", js.scaler.GuaranteeWarning)
from jaxscale.scaler import CompiledStep  # noqa: E402

HOME = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])


def problem(name: str, lookahead: int, dynamics: str = "rnea", curve: int = 0) -> js.Scaler:
    """The benchmark's scaler: ``name`` ("rp": the paper's ellipse; "panda7": a 5-waypoint
    spline) with all five limits, ``lookahead`` preview points and a plan of ``curve``
    points (0: none)."""
    robot = js.load_robot(name, dynamics=dynamics)
    la = js.Lookahead(lookahead, curve_points=curve)
    if name == "rp":
        return js.Scaler(js.paper.rp_ellipse(), js.BoundsEstimator(js.paper.rp_limits(), robot=robot, lookahead=la),
                         dt=1e-3)
    rng = np.random.default_rng(0)
    path = js.spline_path(HOME + rng.uniform(-0.5, 0.5, (5, 7)))
    return js.Scaler(path, js.BoundsEstimator(js.paper.panda_limits(), robot=robot, lookahead=la), dt=1e-3)


RAW: dict[str, list[float]] = {}  # variant label → latencies in µs (for --json / --plot)
SMALL_CALLS: dict[str, int] = {}  # "last": loops XLA:CPU emitted as one call each (the last compile_step's entry)


def stats(ns: list[int]) -> tuple[float, float]:
    a = np.asarray(ns, float) / 1e3
    stats.last = a
    return float(np.median(a)), float(np.percentile(a, 99))


def online_reference(k: int, u_end: float) -> js.Reference:
    """The control loop's own u_d sample of period k as plain floats: 2 per second, held at u_end."""
    u_d = 2.0 * k * 1e-3
    return js.Reference(min(u_d, u_end), 2.0 if u_d < u_end else 0.0, 0.0)


def _loop(scaler: js.Scaler, steps: int, call) -> tuple[float, float]:
    """Time ``state, sample = call(state, k)`` for k = 0 … steps − 1 (the sample blocked on),
    restarting the path every 2000 steps so that it stays in motion."""
    state = js.scaler_init(scaler)
    ns = []
    for k in range(steps):
        t0 = time.perf_counter_ns()
        state, sample = call(state, k)
        jax.block_until_ready(sample.q)
        ns.append(time.perf_counter_ns() - t0)
        if k % 2000 == 1999:
            state = js.scaler_init(scaler)
    return stats(ns)


def time_jit(scaler: js.Scaler, steps: int) -> tuple[float, float]:
    step = jax.jit(js.scaler_step)
    law = js.constant_speed(2.0)
    ref_fn = jax.jit(lambda t: js.reference_at(law, t, scaler.path.u_end))
    refs = [ref_fn(k * 1e-3) for k in range(steps)]  # computed before the timed calls
    step(scaler, js.scaler_init(scaler), refs[0])
    return _loop(scaler, steps, lambda state, k: step(scaler, state, refs[k]))


def time_aot(scaler: js.Scaler, steps: int) -> tuple[float, float]:
    law = js.constant_speed(2.0)

    def one(state, t):
        return js.scaler_step(scaler, state, js.reference_at(law, t, scaler.path.u_end))

    comp = jax.jit(one).lower(js.scaler_init(scaler), jnp.asarray(0.0)).compile()
    return _loop(scaler, steps, lambda state, k: comp(state, np.float64(k * 1e-3)))


def time_compile_step(scaler: js.Scaler, steps: int, loop: bool | None = None) -> tuple[float, float, int]:
    """``js.compile_step`` (its own choice of form; ``loop=False``: without the one-trip
    loop, True: with it): the control loop's own u_d sample passed as plain floats. Also
    returns the entry's kernel count."""
    step = CompiledStep(scaler, js.scaler_init(scaler), loop=loop)
    u_end = float(scaler.path.u_end)

    def call(state, k):
        return step(state, online_reference(k, u_end))

    hlo = step.compiled.as_text()
    entry = hlo[hlo.index("ENTRY"):]
    SMALL_CALLS["last"] = entry[:entry.index("\n}")].count('xla_cpu_small_call="true"')
    return (*_loop(scaler, steps, call), count_kernels(hlo))


def time_k(scaler: js.Scaler, steps: int, k: int) -> float:
    law = js.constant_speed(2.0)

    def many(state, t0):
        def body(s, i):
            return js.scaler_step(scaler, s, js.reference_at(law, t0 + i * 1e-3, scaler.path.u_end))

        return jax.lax.scan(body, state, jnp.arange(k))

    state = js.scaler_init(scaler)
    comp = jax.jit(many).lower(state, jnp.asarray(0.0)).compile()
    ns = []
    for c in range(max(1, steps // k)):
        t0 = time.perf_counter_ns()
        state, sample = comp(state, np.float64(c * k * 1e-3))
        sample.q.block_until_ready()
        ns.append((time.perf_counter_ns() - t0) / k)
        if (c * k) % 2000 >= 2000 - k:
            state = js.scaler_init(scaler)
    return stats(ns)[0]


def time_noop(steps: int) -> tuple[float, float]:
    f = jax.jit(lambda x: x + 1.0)
    x = jnp.asarray(0.0)
    f(x).block_until_ready()
    ns = []
    for _ in range(steps):
        t0 = time.perf_counter_ns()
        x = f(x)
        x.block_until_ready()
        ns.append(time.perf_counter_ns() - t0)
    return stats(ns)


def time_ruckig(n: int, steps: int, lim: js.JointLimits) -> tuple[float, float] | None:
    try:
        import ruckig
    except ImportError:
        return None
    otg = ruckig.Ruckig(n, 1e-3)
    inp, out = ruckig.InputParameter(n), ruckig.OutputParameter(n)
    inp.max_velocity = list(np.asarray(lim.qd.hi))
    inp.max_acceleration = list(np.asarray(lim.qdd.hi))
    inp.max_jerk = list(np.asarray(lim.qddd.hi))
    rng = np.random.default_rng(0)
    inp.current_position = [0.0] * n
    inp.target_position = list(rng.uniform(-1, 1, n))
    ns = []
    for _ in range(steps):
        t0 = time.perf_counter_ns()
        res = otg.update(inp, out)
        ns.append(time.perf_counter_ns() - t0)
        out.pass_to_input(inp)
        if res == ruckig.Result.Finished:
            inp.target_position = list(rng.uniform(-1, 1, n))
    return stats(ns)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--lookaheads", type=int, nargs="*", default=[0, 16])
    ap.add_argument("--dynamics", nargs="*", default=["rnea"], help="inverse-dynamics paths to compare")
    ap.add_argument("--curve", type=int, default=0,
                    help="points of the path's plan (js.Lookahead.curve_points) where the look-ahead is on; 0: none")
    ap.add_argument("--variants", nargs="*", default=["jit", "aot", "compile_step", "compile_step-noloop"],
                    choices=["jit", "aot", "compile_step", "compile_step-noloop", "compile_step-loop"])
    ap.add_argument("--sync", action="store_true", help="jax_cpu_enable_async_dispatch off")
    ap.add_argument("--small-loops", action="store_true", help="XLA:CPU's small-while-loop threshold high")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--plot", help="write a latency histogram PNG here (matplotlib)")
    a = ap.parse_args()
    if a.sync:  # before the first computation creates the CPU client
        jax.config.update("jax_cpu_enable_async_dispatch", False)
    print(f"jax {jax.__version__}, device {jax.devices()[0].device_kind}, XLA_FLAGS={os.environ.get('XLA_FLAGS')!r}, "
          f"async dispatch {'off' if a.sync else 'on'}, {a.steps} steps")
    med, p99 = time_noop(a.steps)
    print(f"noop jitted call: median {med:.1f} µs, p99 {p99:.1f} µs")
    rows = [{"robot": "-", "dynamics": "-", "lookahead": None, "variant": "noop", "median_us": med, "p99_us": p99}]
    print("| robot | dynamics | look-ahead | variant | median µs | p99 µs | kernels |")
    print("|---|---|---|---|---|---|---|")
    fns = {"jit": time_jit, "aot": time_aot, "compile_step": time_compile_step,
           "compile_step-noloop": lambda sc, n: time_compile_step(sc, n, loop=False),
           "compile_step-loop": lambda sc, n: time_compile_step(sc, n, loop=True)}

    def record(name, dyn, la, variant, med, p99, kernels=None):
        print(f"| {name} | {dyn} | {la} | {variant} | {med:.1f} | {p99 if p99 is None else f'{p99:.1f}'} | "
              f"{'—' if kernels is None else kernels} |", flush=True)
        rows.append({"robot": name, "dynamics": dyn, "lookahead": la, "variant": variant, "median_us": med,
                     "p99_us": p99, "kernels": kernels})

    for name in a.robots:
        for dyn in a.dynamics:
            for la in a.lookaheads:
                sc = problem(name, la, dyn, curve=a.curve if la > 0 else 0)
                dyn = sc.estimator.robot.dynamics  # the form "rnea" took (rnea_form)
                for variant in a.variants:
                    res = fns[variant](sc, a.steps)
                    record(name, dyn, la, variant, *res)
                    if variant.startswith("compile_step"):
                        rows[-1]["small_calls"] = SMALL_CALLS["last"]
                    RAW[f"{name}/{dyn}/la{la}/{variant}"] = np.round(stats.last, 2).tolist()
                if a.k > 0:
                    record(name, dyn, la, f"{a.k} per call (per step)", time_k(sc, a.steps, a.k), None)
        r = time_ruckig(sc.path(0.0).shape[0], a.steps, sc.estimator.limits)
        if r is not None:
            n = sc.path(0.0).shape[0]
            record(name, "—", None, f"Ruckig {n} DOF update", *r)
            RAW[f"{name}/ruckig"] = np.round(stats.last, 3).tolist()
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/step_latency.py", sys.argv[1:], {"rows": rows, "raw_us": RAW},
                     extra={"async_dispatch": not a.sync})
    if a.plot:
        plot(a.plot, RAW)


def plot(path: str, raw: dict[str, list[float]]) -> None:
    """Histogram of each robot's ``js.compile_step`` latencies next to Ruckig's (the figure of
    the performance page, ``report.latency_histogram``)."""
    from report import latency_histogram

    latency_histogram(raw, path)


if __name__ == "__main__":
    main()
