"""Command line (``jaxscale demo | scale | montecarlo | model``) and problem files."""

from ._main import main
from ._problem import ProblemError, build, run_file

__all__ = ["ProblemError", "build", "main", "run_file"]
