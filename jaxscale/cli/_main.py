"""Command line: ``jaxscale demo``, ``jaxscale scale PROBLEM.json -o OUT.npz [--plot OUT.png]``,
``jaxscale plot OUT.npz``, ``jaxscale montecarlo STUDY.json``, ``jaxscale model NAME``."""

from __future__ import annotations

import argparse
import pathlib
import sys
import time


def _setup_jax() -> None:
    # Measured on a 2-core CPU: XLA:CPU's fusion emitters make small unbatched kernels
    # ~100x slower to run; the classic emitters are the better default for this workload.
    from .._util.env import compilation_cache_dir, set_default_xla_flags

    set_default_xla_flags()
    import jax

    jax.config.update("jax_enable_x64", True)
    # The persistent compilation cache: a second run with the same shapes loads its
    # programs (JAXSCALE_CACHE_DIR moves it, or turns it off with "off").
    cache = compilation_cache_dir()
    if cache is not None:
        jax.config.update("jax_compilation_cache_dir", cache)


def _demo(args: argparse.Namespace) -> int:
    _setup_jax()
    from ..paper import _demo

    t0 = time.perf_counter()
    report = _demo.run(args.out, progress=lambda msg: print(msg, flush=True))
    print(f"report written to {report} ({time.perf_counter() - t0:.1f} s)")
    return 0


def _scale(args: argparse.Namespace) -> int:
    _setup_jax()
    from ._problem import ProblemError, run_file

    events: list = []
    say = None if args.quiet else (lambda msg: print(f"jaxscale scale: {msg}", file=sys.stderr, flush=True))
    try:
        summary = run_file(args.problem, args.output, events, progress=say, plot=args.plot,
                           warn=lambda msg: print(f"jaxscale scale: warning: {msg}", file=sys.stderr, flush=True))
    except ProblemError as err:
        print(f"jaxscale scale: error: {args.problem}: {err}", file=sys.stderr)
        return 2
    except ImportError as err:  # --plot without matplotlib (the .npz is written)
        print(f"jaxscale scale: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args.output}: {summary}")
    for ev in events[:10]:
        print(f"jaxscale scale: {ev}", file=sys.stderr)
    if len(events) > 10:
        print(f"jaxscale scale: … {len(events) - 10} more events (js.diagnose)", file=sys.stderr)
    # Exit status 1 where the limits may not have held (an empty bound interval, a non-finite
    # reference or bound) unless --allow-violations; with --strict also where the end was not
    # reached. The .npz is written either way.
    violations = []
    if summary["empty_intervals"]:
        violations.append(f"{summary['empty_intervals']} samples with an empty bound interval")
    if summary["bad_samples"]:
        violations.append(f"{summary['bad_samples']} samples with a non-finite reference or bound")
    unfinished = [] if summary["reached_end"] else ["the path end was not reached"]
    if violations and not args.allow_violations:
        print(f"jaxscale scale: the limits may not have held: {'; '.join(violations)} (the events above say "
              "when and which limit; --allow-violations accepts the run)", file=sys.stderr)
        return 1
    if args.strict and (violations or unfinished):
        print(f"jaxscale scale: --strict: {'; '.join(unfinished + violations)}", file=sys.stderr)
        return 1
    return 0


def _plot(args: argparse.Namespace) -> int:
    import numpy as np

    from ._plot import plot_result

    out = args.output or str(pathlib.Path(args.result).with_suffix(".png"))
    try:
        with np.load(args.result) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError) as err:
        print(f"jaxscale plot: error: {args.result}: cannot read it: {err}", file=sys.stderr)
        return 2
    missing = [k for k in ("t", "u", "du", "du_min", "du_max", "ddu", "ddu_min", "ddu_max", "dddu", "dddu_min",
                           "dddu_max", "dq") if k not in data]
    if missing:
        print(f"jaxscale plot: error: {args.result}: not a jaxscale scale result (no {', '.join(missing)})",
              file=sys.stderr)
        return 2
    try:
        print(f"wrote {plot_result(data, out, title=pathlib.Path(args.result).name)}")
    except ImportError as err:
        print(f"jaxscale plot: error: {err}", file=sys.stderr)
        return 2
    return 0


def _montecarlo(args: argparse.Namespace) -> int:
    _setup_jax()
    from ..studies import _montecarlo

    try:
        return _montecarlo.main(args.study, args.out)
    except ValueError as err:
        print(f"jaxscale montecarlo: error: {args.study}: {err}", file=sys.stderr)
        return 2


def _model(args: argparse.Namespace) -> int:
    from ..dynamics import BUILTIN_MODELS, model_path

    if args.name not in BUILTIN_MODELS:
        print(f"jaxscale model: error: unknown model {args.name!r}; known: {sorted(BUILTIN_MODELS)}", file=sys.stderr)
        return 2
    print(model_path(args.name))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The ``jaxscale`` command: ``demo``, ``scale``, ``plot``, ``montecarlo``, ``model``; returns the exit status."""
    parser = argparse.ArgumentParser(prog="jaxscale", description="Online trajectory scaling in JAX.")
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("demo", help="scale the paper's RP problem and write a report with figures")
    p.add_argument("--out", default="docs/demo", help="output folder (default: docs/demo)")
    p.set_defaults(func=_demo)
    p = sub.add_parser("scale", help="run one scaling problem described in a JSON file")
    p.add_argument("problem")
    p.add_argument("-o", "--output", required=True, help="output .npz")
    p.add_argument("--strict", action="store_true",
                   help="also exit 1 if the path end is not reached (the .npz is still written)")
    p.add_argument("--allow-violations", action="store_true",
                   help="exit 0 even if a sample has an empty bound interval or a non-finite reference or bound "
                        "(by default: exit 1; the .npz is written either way)")
    p.add_argument("-q", "--quiet", action="store_true", help="print no progress (errors and the summary only)")
    p.add_argument("--plot", metavar="PNG",
                   help="also draw the result against its bounds and limits (needs matplotlib)")
    p.set_defaults(func=_scale)
    p = sub.add_parser("plot", help="draw a saved result (jaxscale scale's .npz) against its bounds and limits")
    p.add_argument("result", help="the .npz written by jaxscale scale")
    p.add_argument("-o", "--output", help="the PNG to write (default: the .npz's name with .png)")
    p.set_defaults(func=_plot)
    p = sub.add_parser("montecarlo", help="run a Monte-Carlo study of the closed loop (JSON file)")
    p.add_argument("study")
    p.add_argument("-o", "--out", default="montecarlo", help="output folder (default: montecarlo)")
    p.set_defaults(func=_montecarlo)
    p = sub.add_parser("model", help="print the path of a built-in model's MJCF file")
    p.add_argument("name")
    p.set_defaults(func=_model)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
