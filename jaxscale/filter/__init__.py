"""Third-order scaling filter (paper Fig. 2): the jerk u⃛ that makes u follow the reference
u_d as closely as the bounds R±, S±, U± allow, recovering lost time in minimum time."""

from ._filter import FilterState, filter_init, filter_step

__all__ = ["FilterState", "filter_init", "filter_step"]
