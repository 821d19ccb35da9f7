"""Progress lines of the long runs (the command line's scale, the Monte-Carlo study, the
property suite): a text bar that reads the same in a terminal and in a log file."""

from __future__ import annotations


def bar(done: int, total: int, width: int = 20) -> str:
    """``[########------------] 2000/5000``: ``done`` of ``total`` as a bar of ``width`` cells.

    Args:
      done, total: work done and in all (``total`` ≥ 1; ``done`` is clipped to [0, total]).
      width: the bar's cells.
    Returns:
      the bar and the count, as text.
    """
    total = max(int(total), 1)
    done = min(max(int(done), 0), total)
    full = round(width * done / total)
    return f"[{'#' * full}{'-' * (width - full)}] {done}/{total}"
