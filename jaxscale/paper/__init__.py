"""The source documents' scenarios: the paper's RP manipulator with its path (41), time law
(42), gains and limits, its five §V closed-loop scenarios and the demo that reproduces them;
the thesis' Paths 2 and 3 and the Panda-like arm's limits."""

from ._limits import panda_limits, rp_limits
from ._paths import rp_ellipse, thesis_path2, thesis_path3
from ._scenarios import (
    CUTOFF_HZ,
    DT,
    LOOKAHEAD_POINTS,
    N_STEPS,
    NOISE_STD,
    PAPER_ERRORS,
    SCENARIOS,
    paper_scenario,
    paper_time_law,
    rp_gains,
    with_noise,
)

__all__ = [
    "CUTOFF_HZ",
    "DT",
    "LOOKAHEAD_POINTS",
    "NOISE_STD",
    "N_STEPS",
    "PAPER_ERRORS",
    "SCENARIOS",
    "panda_limits",
    "paper_scenario",
    "paper_time_law",
    "rp_ellipse",
    "rp_gains",
    "rp_limits",
    "thesis_path2",
    "thesis_path3",
    "with_noise",
]
