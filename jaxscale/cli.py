"""Command line: ``jaxscale demo``."""

from __future__ import annotations

import argparse
import os
import sys
import time


def _setup_jax() -> None:
    # Measured on a 2-core CPU: XLA:CPU's fusion emitters make small unbatched kernels
    # ~100x slower to run; the classic emitters are the better default for this workload.
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
    import jax

    jax.config.update("jax_enable_x64", True)


def _demo(args: argparse.Namespace) -> int:
    _setup_jax()
    from . import _demo

    t0 = time.perf_counter()
    report = _demo.run(args.out, progress=lambda msg: print(msg, flush=True))
    print(f"report written to {report} ({time.perf_counter() - t0:.1f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="jaxscale", description="Online trajectory scaling in JAX.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="scale the paper's RP problem and write a report with figures")
    p.add_argument("--out", default="docs/demo", help="output folder (default: docs/demo)")
    p.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
