"""Time-law generator (paper Fig. 2): the reference u_d(t) with u̇_d, ü_d, u⃛_d.

Every time law is a :class:`TimeLaw`, a piecewise polynomial in local time; a
:class:`Reference` is one sample of it, what the scaling filter follows.
"""

from ._law import (
    Reference,
    TimeLaw,
    constant_speed,
    double_s,
    evaluate_time_law,
    piecewise_polynomial,
    reference_at,
    stack_time_laws,
)
from ._validate import check_time_law

__all__ = [
    "Reference",
    "TimeLaw",
    "check_time_law",
    "constant_speed",
    "double_s",
    "evaluate_time_law",
    "piecewise_polynomial",
    "reference_at",
    "stack_time_laws",
]
