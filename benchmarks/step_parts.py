"""Where an unbatched scaler step's time goes: each block of the step compiled and timed alone.

    python benchmarks/step_parts.py [--robots rp panda7] [--dynamics rnea mjx] [--calls 300] [--parts TEXT ...]

CPU, float64, each part compiled ahead of time and called ``--calls`` times from Python with
its result blocked on (median, µs, the dispatch floor included: see the no-op row). The
kernel count is that of the compiled part's entry computation (fusions and other thunks;
a loop counts once, whatever its trip count).
"""

from __future__ import annotations

import argparse
import time

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from dynamics import count_kernels  # noqa: E402  (benchmarks/dynamics.py, the same count)

import jaxscale as js  # noqa: E402
from jaxscale.bounds import _at_speed, _feasibility, _sources  # noqa: E402
from jaxscale.filter import _filter  # noqa: E402

HOME = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])


def timed(fn, args, calls: int) -> tuple[float, int]:
    comp = jax.jit(fn).lower(*args).compile()
    for _ in range(20):
        jax.block_until_ready(comp(*args))
    ns = []
    for _ in range(calls):
        t0 = time.perf_counter_ns()
        jax.block_until_ready(comp(*args))
        ns.append(time.perf_counter_ns() - t0)
    return float(np.median(ns)) / 1e3, count_kernels(comp.as_text())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--dynamics", nargs="*", default=["rnea"])
    ap.add_argument("--calls", type=int, default=300)
    ap.add_argument("--parts", nargs="*", default=None, help="only the parts whose label contains one of these")
    a = ap.parse_args()
    print(f"jax {jax.__version__}, {jax.devices()[0].device_kind}, float64, {a.calls} calls per part")
    noop, _ = timed(lambda x: x + 1.0, (jnp.asarray(0.0),), a.calls)
    print(f"no-op jitted call: {noop:.0f} µs")
    print("| robot | dynamics | part | median µs | kernels |")
    print("|---|---|---|---|---|")
    for name in a.robots:
        for dyn in a.dynamics:
            robot = js.load_robot(name, dynamics=dyn)
            if name == "rp":
                path, lim, u = js.paper.rp_ellipse(), js.paper.rp_limits(), jnp.asarray(0.5)
            else:
                path = js.spline_path(HOME + np.random.default_rng(0).uniform(-0.5, 0.5, (5, 7)))
                lim, u = js.paper.panda_limits(), jnp.asarray(0.3)
            du, ddu = jnp.asarray(1.0), jnp.asarray(0.3)
            sc0 = js.Scaler(path, js.BoundsEstimator(lim, robot=robot, lookahead=js.Lookahead(0)), dt=1e-3)
            sc16 = js.Scaler(path, js.BoundsEstimator(lim, robot=robot, lookahead=js.Lookahead(16)), dt=1e-3)
            sc16c = js.Scaler(path, js.BoundsEstimator(lim, robot=robot, lookahead=js.Lookahead(16, curve_points=512)),
                              dt=1e-3)
            la16c = js.scaler_init(sc16c).lookahead
            deriv = lambda u: js.path_derivatives(path, u)  # noqa: E731
            bounds = js.estimate_bounds(sc0, u, du, ddu)[0].bounds
            fs = _filter.filter_init(u, du, ddu)
            ref = js.reference_at(js.constant_speed(2.0), 0.3, path.u_end)
            parts = {
                "path derivatives f, f', f'', f'''": (deriv, (u,)),
                "torque + torque-rate rows": (lambda u, du, ddu: _sources.levels(sc0, deriv(u), du, ddu, None),
                                              (u, du, ddu)),
                "speed terms (with u-derivatives)": (lambda u: _sources.speed_terms_of(sc0, deriv(u)), (u,)),
                "acceleration interval at one speed": (
                    lambda u, v: _at_speed.acc_interval(sc0, deriv(u), v, _sources.speed_terms_of(sc0, deriv(u))),
                    (u, du)),
                "feasibility bound R̃⁺ (40 bisections)": (
                    lambda u, v: _feasibility.feasible_speed(sc0, deriv(u), v), (u, du)),
                "bounds estimator, look-ahead 0": (lambda u, du, ddu: js.estimate_bounds(sc0, u, du, ddu)[0],
                                                   (u, du, ddu)),
                "bounds estimator, look-ahead 16": (lambda u, du, ddu: js.estimate_bounds(sc16, u, du, ddu)[0],
                                                    (u, du, ddu)),
                "bounds estimator, look-ahead 16 + velocity curve 512": (
                    lambda u, du, ddu: js.estimate_bounds(sc16c, u, du, ddu, None, la16c)[0], (u, du, ddu)),
                "filter step": (lambda fs, r, b: _filter.filter_step(fs, r, b, 1e-3), (fs, ref, bounds)),
            }
            for label, (fn, args) in parts.items():
                if a.parts is not None and not any(p in label for p in a.parts):
                    continue
                med, k = timed(fn, args, a.calls)
                print(f"| {name} | {dyn} | {label} | {med:.0f} | {k} |", flush=True)


if __name__ == "__main__":
    main()
