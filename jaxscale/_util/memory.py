"""Memory estimates checked before anything is allocated (problem and study files).

A check compares an upper estimate of the bytes a request needs with what the machine
has and raises ``ValueError`` naming the request's key where it cannot fit; nothing of
the request is allocated by the check itself."""

from __future__ import annotations

import json
import os
import pathlib
from typing import Any


def physical_memory() -> int | None:
    """This machine's memory in bytes (None where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return None


def parse_bytes(file_bytes: int) -> int:
    """An upper estimate of the bytes that reading a JSON file of ``file_bytes`` takes: its
    text, and for each number (two characters at least, as in ``0,``) a Python float
    (24 bytes) in a list slot (8 bytes) and its float64 copy (8 bytes): 21 bytes per
    character, rounded up to 24."""
    return 24 * file_bytes


def fits(need: int, have: int | None) -> bool:
    """Whether ``need`` bytes fit half of ``have`` (True where ``have`` is unknown)."""
    return have is None or need <= have / 2


def too_large(key: str, what: str, need: int, have: int) -> str:
    """The message of a refused request: ``key``, what it asks for, the estimate, the machine."""
    return (f"{key}: {what} would need ~{need / 1e9:.3g} GB, more than half of this machine's "
            f"{have / 1e9:.3g} GB")


def device_memory(device) -> int | None:
    """The memory a JAX device's allocator may use, in bytes: its ``bytes_limit`` where the
    device reports one (GPUs), else this machine's physical memory (the CPU)."""
    stats = None
    try:
        stats = device.memory_stats()
    except Exception:  # noqa: BLE001 - a backend without memory statistics
        stats = None
    if stats and stats.get("bytes_limit"):
        return int(stats["bytes_limit"])
    return physical_memory()


def compiled_bytes(compiled) -> int | None:
    """XLA's own count of the bytes a compiled program holds while it runs (arguments,
    outputs and temporaries, per device), or None where the backend does not say."""
    try:
        m = compiled.memory_analysis()
    except Exception:  # noqa: BLE001 - not every backend implements it
        return None
    if m is None:
        return None
    return int(m.argument_size_in_bytes + m.output_size_in_bytes + m.temp_size_in_bytes - m.alias_size_in_bytes)


def read_json(path, key: str) -> Any:
    """The parsed JSON file ``path``, its parse estimated first (:func:`parse_bytes`); raises
    ``ValueError``: ``"{key}: reading a JSON file of … would need …"`` where it cannot fit,
    ``"cannot read it: …"`` where it cannot be read, is not UTF-8 or JSON, or is nested too
    deeply."""
    path = pathlib.Path(path)
    try:
        size = path.stat().st_size
        need, have = parse_bytes(size), physical_memory()
        if not fits(need, have):
            raise ValueError(too_large(key, f"reading a JSON file of {size / 1e6:.3g} MB", need, have))
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"cannot read it: {err}") from err
    except RecursionError as err:
        raise ValueError("cannot read it: its JSON is nested too deeply") from err
