"""Path generator (paper Fig. 2): geometric paths q = f(u) in joint space and their
u-derivatives, tool paths with inverse kinematics, forward kinematics.

A :class:`Path` is a pytree; :func:`path_derivatives` gives f, f', f'', f''' (and the tool
pose's derivatives when the path carries one) by nested forward-mode autodiff.
"""

from ._kinematics import Chain, forward_kinematics, kinematic_chain
from ._path import Path, PathDerivatives, ToolDerivatives, path_derivatives, spline_path, stack_paths
from ._tool import ToolPath, ik_path, sampled_tool_motion, tool_circle, tool_line, with_tool

__all__ = [
    "Chain",
    "Path",
    "PathDerivatives",
    "ToolDerivatives",
    "ToolPath",
    "forward_kinematics",
    "ik_path",
    "kinematic_chain",
    "path_derivatives",
    "sampled_tool_motion",
    "spline_path",
    "stack_paths",
    "tool_circle",
    "tool_line",
    "with_tool",
]
