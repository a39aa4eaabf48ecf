"""Reading the results' sequence columns (`terrain.rises`, `terrain.treads`): Parquet list
columns, which pandas gives as arrays; folders stored before them held the text of a
Python tuple, read here too."""
from __future__ import annotations

import ast
import math
from typing import Any


def sequence(value: Any) -> tuple[float, ...]:
    """A stored sequence cell as a tuple of floats (empty for None)."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ()
    if isinstance(value, str):
        value = ast.literal_eval(value)  # "(0.2, 0.2)": a tuple's text is no JSON
    if not hasattr(value, "__len__"):
        return (float(value),)
    return tuple(float(v) for v in value)


def first(value: Any) -> float:
    """The first element of a sequence cell (the first riser, the first tread); NaN for an
    empty one (a single riser has no tread)."""
    seq = sequence(value)
    return seq[0] if seq else math.nan
