"""Cost of one torque + torque-rate evaluation (ID and one jvp) per sample, CPU.

    python benchmarks/dynamics.py [--batches 1 64 1024 8192] [--repeats 5] [--robots rp panda7 panda7:4]
                                  [--dynamics rnea_unrolled rnea_compact mjx] [--no-eager] [--json F]

Jitted `vmap` over a batch of random states, and for comparison an unjitted `vmap` call
(op-by-op dispatch). Median of `repeats` timed calls after a warm-up. Both inverse-dynamics
paths (`load_robot(dynamics=...)`) side by side; the kernel count is that of the compiled
unbatched torque + torque-rate function (XLA fusions and other thunks in its entry).
``NAME:K`` is the built-in arm cut after its K-th joint (the later bodies removed), to see how
a form's cost grows with the chain. XLA_FLAGS set by the caller is kept (e.g.
``--xla_cpu_use_fusion_emitters=true`` to time what jaxlib >= 0.11 does by default).
"""

import argparse
import os
import re
import statistics
import sys
import time

from jaxscale._util.env import set_default_xla_flags  # noqa: E402

set_default_xla_flags()
import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import jaxscale as js  # noqa: E402


def timed(fn, args, repeats):
    jax.block_until_ready(fn(*args))
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


# HLO instructions that run no kernel of their own
SKIP = ("parameter", "constant", "tuple", "get-tuple-element", "bitcast")
# an instruction's opcode: after "name = type", where a type is one token or a parenthesised
# tuple (a loop's state: it has spaces)
_OPCODE = re.compile(r"= (?:\([^()]*\)|\S+) ([\w-]+)\(")


def opcode(line: str) -> str | None:
    """The opcode of one line of an HLO computation (None: the line is no instruction)."""
    m = _OPCODE.search(line)
    return m.group(1) if m else None


def count_kernels(hlo: str) -> int:
    """Instructions of the compiled entry computation that run as thunks (not parameters,
    constants, tuples or bitcasts); loops count once."""
    entry = hlo[hlo.index("ENTRY"):]
    entry = entry[:entry.index("\n}")]
    return sum(op not in SKIP for op in map(opcode, entry.splitlines()) if op is not None)


def robot_source(name: str) -> str:
    """A built-in name or MJCF path; ``NAME:K`` keeps the first K joints of the chain."""
    if ":" not in name:
        return name
    base, k = name.rsplit(":", 1)
    spec = mujoco.MjSpec.from_file(str(js.model_path(base)))
    spec.delete(spec.joints[int(k)].parent)  # the body of joint K+1 and everything below it
    for item in [*spec.actuators, *spec.sensors]:
        spec.delete(item)
    return spec.to_xml()


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024, 8192])
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--robots", nargs="+", default=["rp"])
    p.add_argument("--dynamics", nargs="+", default=["rnea_unrolled", "rnea_compact", "mjx"])
    p.add_argument("--no-eager", action="store_true", help="skip the unjitted vmap column")
    p.add_argument("--json", help="write the rows here (jaxscale.testing.results)")
    a = p.parse_args()
    print(f"jax {jax.__version__}, {jax.devices()[0].device_kind}, XLA_FLAGS={os.environ.get('XLA_FLAGS')!r}")
    rows = []
    print("| robot | dynamics | kernels | batch | jit+vmap µs/sample | vmap (no jit) µs/sample |")
    print("|---|---|---|---|---|---|")
    for name in a.robots:
        for dyn in a.dynamics:
            robot = js.load_robot(robot_source(name), dynamics=dyn)
            f = jax.vmap(robot.torque_rate)
            fj = jax.jit(f)
            z = jnp.zeros(robot.n_dof)
            kernels = count_kernels(jax.jit(robot.torque_rate).lower(z, z, z, z).compile().as_text())
            for b in a.batches:
                rng = np.random.default_rng(0)
                x = [jnp.asarray(rng.normal(size=(b, robot.n_dof))) for _ in range(4)]
                tj = timed(fj, x, a.repeats) / b
                eager = b <= 64 and not a.no_eager
                tn = timed(f, x, 1) / b if eager else float("nan")  # op-by-op dispatch: seconds per call
                print(f"| {name} | {robot.dynamics} | {kernels} | {b} | {tj * 1e6:.2f} | {tn * 1e6:.1f} |", flush=True)
                rows.append({"robot": name, "n_dof": robot.n_dof, "dynamics": robot.dynamics, "kernels": kernels,
                             "batch": b, "us_per_sample": tj * 1e6})
    if a.json:
        from jaxscale.testing.results import write_result

        write_result(a.json, "benchmarks/dynamics.py", sys.argv[1:], {"rows": rows})


if __name__ == "__main__":
    main()
