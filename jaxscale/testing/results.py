"""Benchmark results as data: one JSON per run with its manifest (script, arguments, commit,
machine, versions, date), the form ``benchmarks/results/`` keeps them in."""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from importlib import metadata
from typing import Any


def _commit() -> str | None:
    """The repository's HEAD commit (with ``+dirty`` when the work tree differs), or None."""
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None
    return head + ("+dirty" if dirty else "")


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def manifest(script: str, args: list[str], extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """What a result was measured with: script, arguments, commit, machine, versions,
    XLA_FLAGS, the device JAX used and the UTC date. ``extra``: further settings."""
    import jax

    dev = jax.devices()[0]
    return {
        "script": script,
        "args": list(args),
        "commit": _commit(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "python": platform.python_version(),
                    "device": f"{dev.platform}: {dev.device_kind}"},
        "versions": {d: _version(d) for d in ("jax", "jaxlib", "mujoco", "mujoco-mjx", "numpy", "toppra", "ruckig")},
        "xla_flags": os.environ.get("XLA_FLAGS"),
        "x64": bool(jax.config.jax_enable_x64),
        **({"settings": extra} if extra else {}),
    }


def write_result(path: str, script: str, args: list[str], data: dict[str, Any],
                 extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write ``{"manifest": manifest(...), "data": data}`` as JSON to ``path``; return it."""
    out = {"manifest": manifest(script, args, extra), "data": data}
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w") as f:
        json.dump(out, f, indent=1, allow_nan=True)
        f.write("\n")
    return out
