"""Where a batched step's time goes, stage by stage: each stage of the scaler step compiled
alone, vmapped over a batch of states, and timed.

    python benchmarks/batch_stages.py [--robots rp panda7] [--batch 1024 256] [--repeats 5] [--json F]

The problems of ``step_latency.py`` (all five limits, model-based torque rows, look-ahead 16,
the 512-point plan, float64). A batch of states (u ~ U(0.05, 0.9)·u_end, u̇ ~ U(0, 0.6),
ü ~ U(−0.5, 0.5)) is carried through the step once, vmapped, and each stage's inputs kept;
then each stage is compiled alone on its batched inputs (the path's plan closed over, as one
path's batch would read it) and timed: µs per state = median over ``--repeats`` rounds of
the call time / batch. Batched, a stage's cost is its arithmetic (the lanes fill the
kernels), unlike the unbatched step, whose latency follows its kernel count
(``step_kernels.py``). Stages compiled apart cannot fuse across their boundaries, and the
scan of ``scale`` adds its own carry, so the sum is not a path-step of ``throughput.py``.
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
import numpy as np  # noqa: E402
from step_latency import problem  # noqa: E402

import jaxscale as js  # noqa: E402
from jaxscale.bounds import _authority, _feasibility, _lookahead, _point  # noqa: E402
from jaxscale.bounds._estimator import rows as rows_stage  # noqa: E402
from jaxscale.filter import filter_init, filter_step  # noqa: E402


def stages(name: str, batch: int):
    """[(stage, function, batched inputs)] of the problem ``name`` at ``batch`` random states."""
    sc = problem(name, 16, curve=512)
    la_state = js.scaler_init(sc).lookahead
    plan = la_state.plan
    rng = np.random.default_rng(0)
    u = jnp.asarray(rng.uniform(0.05, 0.9, batch) * float(sc.path.u_end))
    du, ddu = jnp.asarray(rng.uniform(0.0, 0.6, batch)), jnp.asarray(rng.uniform(-0.5, 0.5, batch))
    watch = jnp.asarray(jnp.inf)
    ref = js.reference_at(js.constant_speed(2.0), 0.0, sc.path.u_end)
    with_plan = lambda pt: pt._replace(plan=plan)  # noqa: E731

    def carry(u, du, ddu):  # every stage's inputs, in the step's order
        pt = _point.point(sc, u, du, ddu, None, watch, plan)
        rep0 = rows_stage(sc, pt)
        rep1 = _authority.jerk_authority(sc, pt, rep0)
        rep2 = _feasibility.feasibility(sc, pt, rep1)
        s = _lookahead._State(u, du, ddu, jnp.maximum(ddu, 0.0), jnp.maximum(du, 0.0),
                              u + sc.dt * du + 0.5 * sc.dt**2 * ddu, jnp.asarray(sc.path.u_end),
                              jnp.asarray(1e-6))
        ramp, rep3 = _lookahead.ramp_plan(sc, pt, s, rep2)
        pv = _lookahead.preview(sc, pt, s, ramp)
        cap = _lookahead.cap_search(sc, s, rep3.bounds, ramp, pv)
        est = js.estimate_bounds(sc, u, du, ddu, None, la_state._replace(watch=watch))
        return pt._replace(plan=None), rep0, rep1, rep2, s, ramp, rep3, pv, cap, est.report.bounds

    f, arrays, rebuild = batched(carry, (u, du, ddu))
    pt, rep0, rep1, rep2, s, ramp, rep3, pv, cap, bounds = rebuild(f(*arrays))
    point_out = lambda p: (p.d, p.st, p.d_p, p.st_p, p.now)  # noqa: E731  (the plan is not an output)
    return [
        ("point (path derivatives, speed terms at u_k, u_k+1)",
         lambda u, du, ddu: point_out(_point.point(sc, u, du, ddu, None, watch, plan)), (u, du, ddu)),
        ("rows", lambda pt: rows_stage(sc, with_plan(pt)).bounds, (pt,)),
        ("jerk authority", lambda pt, r: _authority.jerk_authority(sc, with_plan(pt), r).bounds, (pt, rep0)),
        ("feasibility", lambda pt, r: _feasibility.feasibility(sc, with_plan(pt), r).bounds, (pt, rep1)),
        ("  ramp plan", lambda pt, s, r: _lookahead.ramp_plan(sc, with_plan(pt), s, r), (pt, s, rep2)),
        ("  preview", lambda pt, s, ramp: _lookahead.preview(sc, with_plan(pt), s, ramp), (pt, s, ramp)),
        ("  cap search (3 braking passes)",
         lambda s, b, ramp, pv: _lookahead.cap_search(sc, s, b, ramp, pv), (s, rep3.bounds, ramp, pv)),
        ("  · one pass, S⁻ alone (passes 1, 2)",
         lambda s, b, ramp, pv: _lookahead.braking(sc, s, b, pv, ramp.v_peak, False, full=False)[0],
         (s, rep3.bounds, ramp, pv)),
        ("  · the last pass, with the plan's targets",
         lambda s, b, ramp, pv: _lookahead.braking(sc, s, b, pv, ramp.v_peak, True)[0], (s, rep3.bounds, ramp, pv)),
        ("  anticipation",
         lambda pt, s, r, ramp, pv, cap: _lookahead.anticipation(sc, with_plan(pt), s, r, ramp, pv, cap[1],
                                                                 cap[2]).bounds,
         (pt, s, rep3, ramp, pv, cap)),
        ("filter", lambda u, du, ddu, b: filter_step(filter_init(u, du, ddu), ref, b, sc.dt), (u, du, ddu, bounds)),
    ]


def batched(fn, args):
    """``fn`` jitted and vmapped over the array leaves of ``args`` (a tuple of pytrees) alone,
    its other leaves (a level's kind, a point's flags: Python values) closed over as they
    are. Returns (the function, the array leaves, ``rebuild``: its output pytree from its
    output's array leaves, the Python leaves put back)."""
    leaves, tree = jax.tree.flatten(args)
    is_array = [isinstance(x, jax.Array) for x in leaves]
    out = {}

    def arrays_only(*arrs):
        it = iter(arrs)
        res = fn(*jax.tree.unflatten(tree, [next(it) if a else x for x, a in zip(leaves, is_array, strict=True)]))
        r_leaves, out["tree"] = jax.tree.flatten(res)
        out["static"] = [None if isinstance(x, jax.Array) else x for x in r_leaves]
        return [x for x in r_leaves if isinstance(x, jax.Array)]

    def rebuild(arrs):
        it = iter(arrs)
        return jax.tree.unflatten(out["tree"], [next(it) if x is None else x for x in out["static"]])

    return jax.jit(jax.vmap(arrays_only)), [x for x, a in zip(leaves, is_array, strict=True) if a], rebuild


def timed(fn, args, batch: int, repeats: int, calls: int = 5) -> float:
    """µs per state: the median over ``repeats`` rounds of ``calls`` calls, over the batch."""
    f, arrays, _ = batched(fn, args)
    c = f.lower(*arrays).compile()
    out = []
    for _ in range(repeats):
        jax.block_until_ready(c(*arrays))
        t0 = time.perf_counter()
        for _ in range(calls):
            jax.block_until_ready(c(*arrays))
        out.append((time.perf_counter() - t0) / calls / batch * 1e6)
    return statistics.median(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--batch", type=int, nargs="*", default=[1024, 256], help="one value, or one per robot")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the rows here, with a manifest")
    a = ap.parse_args()
    batches = a.batch * len(a.robots) if len(a.batch) == 1 else a.batch
    if len(batches) != len(a.robots):
        ap.error("--batch: one value, or one per robot")
    rows = []
    print(f"jax {jax.__version__}, {jax.devices()[0].device_kind}, float64, look-ahead 16, 512-point plan")
    print("| robot | batch | stage | µs per state |")
    print("|---|---|---|---|")
    for name, batch in zip(a.robots, batches, strict=True):
        for stage, fn, args in stages(name, batch):
            us = timed(fn, args, batch, a.repeats)
            print(f"| {name} | {batch} | {stage} | {us:.2f} |", flush=True)
            rows.append({"robot": name, "batch": batch, "stage": stage, "us_per_state": us})
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/batch_stages.py", sys.argv[1:], {"rows": rows},
                     extra={"lookahead": 16, "curve": 512, "repeats": a.repeats})


if __name__ == "__main__":
    main()
