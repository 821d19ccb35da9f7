"""Scaler throughput: path-steps/s against batch size, float32 and float64, RP and Panda-like arm.

    python benchmarks/throughput.py [--batches 1 64 1024 ...] [--steps 500] [--robots rp panda7]
                                    [--dynamics rnea mjx] [--loops auto rolled unrolled] [--curve N]
                                    [--plan-chunk C] [--plan-apart] [--products auto elementwise reduce]
                                    [--json F]

All five limits (torque and torque-rate rows of the MJX model), look-ahead 16 (with
``--curve N`` each path's N-point velocity curve and speed-term table, built in the batch
and timed with it; ``--plan-apart``: built by ``scaler_init`` in a call of its own, timed
apart, the runs starting from those states; ``--plan-chunk C``: ``Lookahead.plan_chunk``,
C samples per path at a time, for batches whose plans do not fit at once), a batch of
different paths (RP: ellipse axes × U(0.95, 1.05); Panda: random splines) scaled for
``--steps`` periods by ``scale_batch`` (vmap, batch axis sharded over the visible devices).
The first call (compile plus one run of the batch) is reported apart; the run time is the
median of ``--repeats`` runs after it.
``--loops`` traces the bisections rolled or unrolled (``auto``: by platform, the package's
default; see jaxscale/_util/loops.py) to compare the two on one device; ``--products``
likewise the compact inverse dynamics' 3×3 products (``auto``: by platform, element-wise on
the CPU, reduced elsewhere; jaxscale/dynamics/_rnea.py), recorded per row for robots whose
``dynamics="rnea"`` takes the compact form.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402
from jaxscale._util import loops as _loops  # noqa: E402
from jaxscale.dynamics import _rnea  # noqa: E402

HOME = np.array([0.0, 0.0, 0.0, -1.57, 0.0, 1.57, -0.785])


def batch_scaler(name: str, batch: int, dtype, dynamics: str = "rnea") -> js.Scaler:
    rng = np.random.default_rng(0)
    if name == "rp":
        paths = js.stack_paths([js.paper.rp_ellipse(0.4 * a, 0.8 * b) for a, b in rng.uniform(0.95, 1.05, (batch, 2))])
        lim, robot = js.paper.rp_limits(), js.load_robot("rp", dynamics=dynamics)
    else:
        # the batch's natural splines in one solve (building them one by one took minutes at
        # batch 65 536)
        paths = js.spline_path(HOME + rng.uniform(-0.5, 0.5, (batch, 5, 7)))
        lim, robot = js.paper.panda_limits(), js.load_robot("panda7", dynamics=dynamics)
    c = lambda t: jax.tree.map(lambda x: jnp.asarray(x, dtype) if jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating) else x, t)  # noqa: E731,E501
    return js.Scaler(c(paths),
                     js.BoundsEstimator(c(lim), robot=c(robot),
                                        lookahead=js.Lookahead(16)), dt=jnp.asarray(1e-3, dtype))


def measure(name: str, batch: int, steps: int, repeats: int, dtype, dynamics: str = "rnea",
            loops: str = "auto", curve: int = 0, plan_chunk: int = 0,
            plan_apart: bool = False, products: str = "auto") -> tuple[float, float, float | None, str | None]:
    """(path-steps/s, first call [s], the plans' build [s] or None, the compact inverse
    dynamics' products or None where the robot's dynamics is not that form): the median of
    ``repeats`` runs of the batch after a first one; with ``plan_apart`` the plans are built
    in a call of their own (timed alike) and the runs start from those states."""
    sc = batch_scaler(name, batch, dtype, dynamics)
    law = js.constant_speed(2.0)
    law = jax.tree.map(lambda x: jnp.asarray(x, dtype), law)
    axes = (js.batch_axes(sc, "path"), None)
    u0 = jnp.asarray(0.0, dtype)

    def planned(sc):
        la = dataclasses.replace(sc.estimator.lookahead, curve_points=curve, plan_chunk=plan_chunk)
        return js.scaler.with_estimator(sc, lookahead=la)

    def scale(sc, *args):  # a function of its own: no trace shared across --loops
        # the plan is built per path inside the batch and counted in the time
        return js.scale(planned(sc), *args)

    def init(sc, u0):
        return js.scaler_init(planned(sc), u0)

    def scale_from(sc, law, steps, state):
        return js.scale(planned(sc), law, steps, state=state)

    def timed(fn):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn())
        first = time.perf_counter() - t0
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(fn())
            times.append(time.perf_counter() - t0)
        return out, first, statistics.median(times)

    with _loops.style(None if loops == "auto" else loops), _rnea.products(None if products == "auto" else products):
        plan_s, first_plan = None, 0.0
        if plan_apart:
            plans = js.studies.sharded_vmap(init, (axes[0], None))
            states, first_plan, plan_s = timed(lambda: plans(sc, u0))
            run = js.studies.sharded_vmap(scale_from, (*axes, None, 0), static_argnums=(2,))
            go = lambda: run(sc, law, steps, states).samples.u  # noqa: E731
        else:
            run = js.studies.sharded_vmap(scale, (*axes, None, None), static_argnums=(2,))
            go = lambda: run(sc, law, steps, u0).samples.u  # noqa: E731
        u, first, t = timed(go)
        assert u.dtype == dtype and bool(jnp.all(jnp.isfinite(u)))
        form = _rnea.PRODUCTS.current() if sc.estimator.robot.dynamics == "rnea_compact" else None
    return batch * steps / t, first + first_plan, plan_s, form


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--batches", type=int, nargs="*", default=[1, 16, 256, 1024])
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--dtypes", nargs="*", default=["float32", "float64"])
    ap.add_argument("--dynamics", nargs="*", default=["rnea"], help="inverse-dynamics paths to compare")
    ap.add_argument("--loops", nargs="*", default=["auto"], choices=["auto", "rolled", "unrolled"])
    ap.add_argument("--curve", type=int, default=0,
                    help="points of each path's velocity curve (its plan, built inside the batch and timed); 0: none")
    ap.add_argument("--plan-chunk", type=int, default=0,
                    help="Lookahead.plan_chunk: plan samples evaluated at once per path (0: all)")
    ap.add_argument("--plan-apart", action="store_true",
                    help="build the plans in a call of their own, timed apart; path-steps/s from the runs alone")
    ap.add_argument("--products", nargs="*", default=["auto"], choices=["auto", "elementwise", "reduce"],
                    help="the compact inverse dynamics' 3x3 products (auto: by platform)")
    ap.add_argument("--json", help="write the rows here, with a manifest")
    a = ap.parse_args()
    rows = []
    print(f"jax {jax.__version__}, {len(jax.devices())} × {jax.devices()[0].device_kind}, {a.steps} steps")
    print("| robot | dynamics | loops | dtype | batch | path-steps/s | first call: compile + run [s] | plans [s] |")
    print("|---|---|---|---|---|---|---|---|")
    for name in a.robots:
        for dyn in a.dynamics:
            for dt in a.dtypes:
                for b in a.batches:
                    for lp, pr in [(lp, pr) for lp in a.loops for pr in a.products]:
                        rate, comp, plan_s, form = measure(name, b, a.steps, a.repeats, jnp.dtype(dt), dyn, lp,
                                                           a.curve, a.plan_chunk, a.plan_apart, pr)
                        plans = "—" if plan_s is None else f"{plan_s:.3g}"
                        row = {"robot": name, "dynamics": dyn, "loops": lp, "dtype": dt, "batch": b,
                               "steps": a.steps, "path_steps_per_s": rate, "first_call_s": comp, "plan_s": plan_s}
                        if form is not None:
                            row["products"] = form
                        shown = dyn + (f", {row['products']} products" if "products" in row else "")
                        print(f"| {name} | {shown} | {lp} | {dt} | {b} | {rate:.3g} | {comp:.0f} | {plans} |",
                              flush=True)
                        rows.append(row)
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/throughput.py", sys.argv[1:], {"rows": rows},
                     extra={"curve": a.curve, "plan_chunk": a.plan_chunk, "plan_apart": a.plan_apart})


if __name__ == "__main__":
    main()
