"""The one formatter of a number in a Markdown table cell: `format(x, spec)`, or "n/a" where the value
is missing (None) or not finite."""
from __future__ import annotations

import math

MISSING = "n/a"


def cell(x: float | None, spec: str = ".3f") -> str:
    """`x` formatted by `spec`, or MISSING for None, NaN and inf."""
    if x is None or not math.isfinite(x):
        return MISSING
    return format(x, spec)
