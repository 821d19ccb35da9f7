"""``examples/01_scale_rp_kinematic.py``, run as a user runs it: the kinematic limits of §V
hold on its printed extremes, and it writes its figure."""

import os
import pathlib
import re
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).parents[2]
EXAMPLE = ROOT / "examples" / "01_scale_rp_kinematic.py"


def test_the_example_keeps_its_limits_and_draws_them(tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "fig.png"
    run = subprocess.run([sys.executable, str(EXAMPLE), "--plot", str(png)], capture_output=True, text=True,
                         cwd=tmp_path, env=os.environ.copy(), timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    out = run.stdout
    T = float(re.search(r"traversal time ([0-9.]+) s", out).group(1))
    assert 4.52 < T < 6.0  # slower than the time law (it reaches 2π at 4.522 s), and it finishes
    limits = {"q̇": (-0.8, 2.5), "q̈": (-8.0, 10.0), "q⃛": (-110.0, 180.0)}
    for name, (lo, hi) in limits.items():
        line = next(x for x in out.splitlines() if x.startswith(name + ":"))
        mins, maxs = (np.array(s.split(), float) for s in re.findall(r"\[([^\]]+)\]", line)[:2])
        span = hi - lo
        assert np.all(mins >= lo - 1e-9 * span) and np.all(maxs <= hi + 1e-9 * span), line
    assert png.exists() and png.stat().st_size > 10_000
