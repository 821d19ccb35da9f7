"""Where an unbatched step's kernels come from: each stage of the scaler step compiled alone.

    python benchmarks/step_kernels.py [--robots rp panda7] [--lookahead 16] [--curve 512] [--json F]

On XLA:CPU an unbatched step runs as a sequence of kernels (thunks) of about a microsecond
each, so its latency follows the number of kernels it executes. Each stage of the step
(the estimator's point record, rows, jerk authority, feasibility bound, look-ahead and its
phases, the filter) is compiled on its own from the same state and its optimised HLO
counted: ``top-level`` are the entry computation's kernels (a loop counts once, as in
``dynamics.count_kernels``); ``executed`` adds each loop body's kernels times its trip count
where XLA knows it (``known_trip_count``) and counts a loop of unknown trip count (an early
exit) once per body. The stages are compiled apart, so XLA cannot fuse across them: their
sum exceeds the whole step's count. All five limits, model-based torque rows, float64.

``work``: the element operations the compiled stage executes (:func:`work`), an estimate of
its arithmetic that kernel counts do not show: each instruction's output elements
(broadcasts and reshapes aside; a reduction's: its operand's), fusions opened, loop bodies
times their known trip counts as above. Two more rows give the plan's cost per curve sample
(``build_plan`` evaluates (n − 1)·refine + 1 of them once per path): the sample (path
derivatives, speed terms, velocity bound) and its velocity bound alone (velocity rows,
feasibility search).
"""

from __future__ import annotations

import argparse
import re
import sys

from jaxscale._util.env import set_default_xla_flags

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
from dynamics import SKIP, opcode  # noqa: E402  (benchmarks/dynamics.py, count_kernels' parse)
from step_latency import problem  # noqa: E402

import jaxscale as js  # noqa: E402
from jaxscale.bounds import _authority, _feasibility, _lookahead, _point, _sources  # noqa: E402
from jaxscale.bounds._estimator import rows as rows_stage  # noqa: E402
from jaxscale.filter import filter_init, filter_step  # noqa: E402


def _computations(hlo: str) -> tuple[dict[str, list[str]], str]:
    comps, entry, name = {}, "", None
    for line in hlo.splitlines():
        head = re.match(r"^(ENTRY\s+)?%?([\w.\-]+)\s.*\{\s*$", line)
        if head and not line.startswith(" "):
            name = head.group(2)
            comps[name] = []
            if head.group(1):
                entry = name
        elif line.startswith("}"):
            name = None
        elif name:
            comps[name].append(line)
    return comps, entry


# an instruction's result type, the first token after "name = " (a tuple's type has parentheses)
_RESULT = re.compile(r"= (pred|[a-z]+\d+)\[([\d,]*)\]")
_NAME = re.compile(r"^\s*(?:ROOT\s+)?%?([\w.\-]+) = ")
_FIRST_OPERAND = re.compile(r"reduce(?:-window)?\(%?([\w.\-]+)")
_FREE = ("broadcast", "reshape")  # shapes only: no operation per element inside a fusion


def _elements(dims: str) -> int:
    n = 1
    for x in dims.split(","):
        n *= int(x) if x else 1
    return n


def _called(line: str, key: str) -> str:
    return re.search(key + r"=%?([\w.\-]+)", line).group(1)


def _branches(line: str) -> list[str]:
    found = re.search(r"branch_computations=\{([^}]*)\}", line)
    return [b.strip().lstrip("%") for b in found.group(1).split(",")] if found else []


def _executed(comps: dict[str, list[str]], entry: str, count) -> int:
    """``count(op, line, sizes, total)`` summed over the instructions that the entry
    computation of :func:`_computations`' ``comps`` executes (parameters, constants, tuples
    and bitcasts aside), a loop's body and condition times its known trip count (once where
    XLA knows none); ``sizes``: the elements of the computation's instructions so far, by
    name; ``total(computation)``: the same sum over a called computation."""
    memo: dict[str, int] = {}

    def total(c: str) -> int:
        if c not in memo:
            n, sizes = 0, {}
            for line in comps.get(c, []):
                op = opcode(line)
                name, res = _NAME.match(line), _RESULT.search(line)
                if name and res:
                    sizes[name.group(1)] = _elements(res.group(2))
                if op is None or op in SKIP:
                    continue
                if op == "while":
                    trips = re.search(r'"known_trip_count":\{"n":"(\d+)"', line)
                    n += (int(trips.group(1)) if trips else 1) * (total(_called(line, "body"))
                                                                 + total(_called(line, "condition")))
                else:
                    n += count(op, line, sizes, total)
            memo[c] = n
        return memo[c]

    return total(entry)


def _kernel(op, line, sizes, total) -> int:
    if op == "conditional":
        return 1 + max((total(b) for b in _branches(line)), default=0)
    if op == "call":
        return total(_called(line, "to_apply"))
    return 1


def _operations(op, line, sizes, total) -> int:
    if op in _FREE:
        return 0
    if op in ("fusion", "call"):
        return total(_called(line, "calls" if op == "fusion" else "to_apply"))
    if op == "conditional":
        return max((total(b) for b in _branches(line)), default=0)
    if op in ("reduce", "reduce-window") and (first := _FIRST_OPERAND.search(line)):
        return sizes.get(first.group(1), 1)
    res = _RESULT.search(line)
    return _elements(res.group(2)) if res else 1


def kernels(hlo: str, parsed=None) -> tuple[int, int]:
    """(top-level kernels, kernels executed) of an optimised HLO module (``parsed``: its
    :func:`_computations`, where the caller has them)."""
    comps, entry = parsed or _computations(hlo)
    top = sum(1 for line in comps[entry] if (op := opcode(line)) is not None and op not in SKIP)
    return top, _executed(comps, entry, _kernel)


def work(hlo: str, parsed=None) -> int:
    """Element operations an optimised HLO module executes: per instruction (parameters,
    constants, tuples, bitcasts, broadcasts and reshapes aside) its result's elements, a
    reduction's its operand's; fusions and calls counted by their instructions, a conditional
    by its largest branch, a loop by its body and condition times its known trip count (once
    where XLA knows none). ``parsed``: as for :func:`kernels`."""
    comps, entry = parsed or _computations(hlo)
    return _executed(comps, entry, _operations)


def compiled_kernels(fn, *args) -> tuple[int, int, int]:
    """(top-level kernels, kernels executed, :func:`work`) of ``fn`` compiled with the float
    leaves of ``args`` as its inputs (the rest, e.g. static flags of a record, closed over)."""
    leaves, tree = jax.tree.flatten(args)
    dyn = [isinstance(x, jax.Array) and jnp.issubdtype(x.dtype, jnp.floating) for x in leaves]

    def g(*d):
        it = iter(d)
        return fn(*jax.tree.unflatten(tree, [next(it) if k else x for x, k in zip(leaves, dyn, strict=True)]))

    hlo = jax.jit(g).lower(*[x for x, k in zip(leaves, dyn, strict=True) if k]).compile().as_text()
    parsed = _computations(hlo)
    return (*kernels(hlo, parsed), work(hlo, parsed))


def stages(name: str, lookahead: int, curve: int) -> list[tuple[str, tuple[int, int, int]]]:
    sc = problem(name, lookahead, curve=curve if lookahead else 0)
    u, du, ddu, watch = jnp.asarray(0.3), jnp.asarray(0.5), jnp.asarray(0.2), jnp.asarray(jnp.inf)
    state = js.scaler_init(sc)
    plan = state.lookahead.plan
    ref = js.reference_at(js.constant_speed(2.0), 0.0, sc.path.u_end)
    out = [("step", compiled_kernels(lambda s, r: js.scaler_step(sc, s, r), state, ref))]
    pt = _point.point(sc, u, du, ddu, None, watch, plan)
    out.append(("point (path derivatives, speed terms at u_k, u_k+1)",
                compiled_kernels(lambda u, du, ddu: _point.point(sc, u, du, ddu, None, watch, plan), u, du, ddu)))
    out.append(("rows", compiled_kernels(lambda pt: rows_stage(sc, pt), pt)))
    rep = rows_stage(sc, pt)
    out.append(("jerk authority", compiled_kernels(lambda pt, rep: _authority.jerk_authority(sc, pt, rep), pt, rep)))
    rep = _authority.jerk_authority(sc, pt, rep)
    out.append(("feasibility", compiled_kernels(lambda pt, rep: _feasibility.feasibility(sc, pt, rep), pt, rep)))
    rep = _feasibility.feasibility(sc, pt, rep)
    if lookahead:
        out.append(("look-ahead", compiled_kernels(lambda pt, rep: _lookahead.lookahead(sc, pt, rep), pt, rep)))
        s = _lookahead._State(u, du, ddu, jnp.maximum(ddu, 0.0), jnp.maximum(du, 0.0), u + sc.dt * du,
                              jnp.asarray(sc.path.u_end), jnp.asarray(1e-6))
        out.append(("  ramp plan", compiled_kernels(lambda pt, rep: _lookahead.ramp_plan(sc, pt, s, rep), pt, rep)))
        ramp, rep4 = _lookahead.ramp_plan(sc, pt, s, rep)
        out.append(("  preview", compiled_kernels(lambda pt, ramp: _lookahead.preview(sc, pt, s, ramp), pt, ramp)))
        pv = _lookahead.preview(sc, pt, s, ramp)
        out.append(("  cap search (3 braking passes)",
                    compiled_kernels(lambda pv: _lookahead.cap_search(sc, s, rep4.bounds, ramp, pv), pv)))
        v, s_lo, acc = _lookahead.cap_search(sc, s, rep4.bounds, ramp, pv)
        out.append(("  anticipation", compiled_kernels(
            lambda pv: _lookahead.anticipation(sc, pt, s, rep4, ramp, pv, s_lo, acc), pv)))
    if curve and lookahead:
        def sample(u):
            d = js.path_derivatives(sc.path, u)
            return _feasibility.velocity_bound(sc, d, jnp.zeros_like(u), _sources.speed_terms_of(sc, d))

        out.append(("plan, one curve sample (path derivatives, speed terms, velocity bound)",
                    compiled_kernels(sample, u)))
        d = js.path_derivatives(sc.path, u)
        out.append(("  its velocity bound (velocity rows, feasibility search)", compiled_kernels(
            lambda d, st: _feasibility.velocity_bound(sc, d, jnp.zeros_like(u), st), d,
            _sources.speed_terms_of(sc, d))))
    est = js.estimate_bounds(sc, u, du, ddu, None, state.lookahead._replace(watch=watch))
    fs = filter_init(u, du, ddu)
    out.append(("filter", compiled_kernels(lambda fs, r, b: filter_step(fs, r, b, sc.dt), fs, ref, est.report.bounds)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="*", default=["rp", "panda7"])
    ap.add_argument("--lookahead", type=int, default=16)
    ap.add_argument("--curve", type=int, default=512)
    ap.add_argument("--json", help="write the rows here, with a manifest")
    a = ap.parse_args()
    rows = []
    print(f"jax {jax.__version__}, look-ahead {a.lookahead}, curve {a.curve}")
    print("| robot | stage | top-level kernels | kernels executed | element operations |")
    print("|---|---|---|---|---|")
    for name in a.robots:
        for stage, (top, ex, ops) in stages(name, a.lookahead, a.curve):
            print(f"| {name} | {stage} | {top} | {ex} | {ops} |", flush=True)
            rows.append({"robot": name, "stage": stage, "top_level": top, "executed": ex, "work": ops})
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/step_kernels.py", sys.argv[1:], {"rows": rows},
                     extra={"lookahead": a.lookahead, "curve": a.curve})


if __name__ == "__main__":
    main()
