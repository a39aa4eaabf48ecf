"""The value forms of a study file: a fixed value, a list, a stepped range, a distribution.

`parse_param` turns one TOML value into a `Param`, checking its type; `grid_values` and
`sample` turn a param into concrete values. Errors are `ValueProblem(message)`; the study
loader adds the file, table and key.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from typing import Any, Union

from scipy.special import ndtr, ndtri

MAX_RANGE_POINTS = 1_000_000  # a range is expanded eagerly; refuse absurd ones up front
TRUNC = 3.0  # normal distributions are truncated to mean +- 3 std (draws stay physical)

# Value types of a key: "float", "int", "bool", "str" or "tuple" (an array of numbers).
VTYPES = ("float", "int", "bool", "str", "tuple")


class ValueProblem(ValueError):
    """A malformed value; the message says what is wrong with it."""


@dataclasses.dataclass(frozen=True)
class Fixed:
    value: Any


@dataclasses.dataclass(frozen=True)
class Choice:
    values: tuple


@dataclasses.dataclass(frozen=True)
class Range:
    min: float
    max: float
    step: float

    @property
    def values(self) -> tuple:
        return _range_values(self.min, self.max, self.step)


@dataclasses.dataclass(frozen=True)
class Dist:
    distribution: str  # uniform | loguniform | normal
    a: float  # min, or mean
    b: float  # max, or std


@dataclasses.dataclass(frozen=True)
class Cases:
    """Keys of one table that vary together (a `cases = [{...}, ...]` list): one axis of
    the grid whose values are whole rows of (key, value) pairs."""

    values: tuple[tuple[tuple[str, Any], ...], ...]


Param = Union[Fixed, Choice, Range, Dist, Cases]
_DIST_KEYS = {"uniform": ("min", "max"), "loguniform": ("min", "max"), "normal": ("mean", "std")}


def canon(x: float) -> float:
    """12 significant digits: 0.1 + 3 * 0.1 and 0.4 are the same grid point."""
    return float(f"{x:.12g}")


def close_match(word: str, known) -> str | None:
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.6)
    return close[0] if close else None


def suggest(word: str, known) -> str:
    """' (did you mean 'x'?)' for a near miss, else the list of known words."""
    close = close_match(word, known)
    return f" (did you mean {close!r}?)" if close else f"; known: {', '.join(sorted(known))}"


def check_scalar(x: Any, vtype: str, options: tuple[str, ...] | None = None) -> Any:
    """Check one value against its type and return it normalised (ints of a float key
    become floats, arrays become tuples of floats)."""
    if vtype == "tuple":
        if not isinstance(x, list):
            raise ValueProblem(f"must be an array of numbers, got {x!r}")
        return tuple(check_scalar(v, "float") for v in x)
    if vtype in ("float", "int"):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ValueProblem(f"must be {'an integer' if vtype == 'int' else 'a number'}, "
                               f"got {x!r}")
        if vtype == "int" and not isinstance(x, int):
            raise ValueProblem(f"must be an integer, got {x!r}")
        if not math.isfinite(x):
            raise ValueProblem(f"must be finite, got {x!r}")
        return x if vtype == "int" else float(x)
    if vtype == "bool":
        if not isinstance(x, bool):
            raise ValueProblem(f"must be true or false, got {x!r}")
        return x
    if not isinstance(x, str):
        raise ValueProblem(f"must be a string, got {x!r}")
    if options is not None and x not in options:
        hint = close_match(x, options)
        raise ValueProblem(f"must be one of {', '.join(options)}, got {x!r}"
                           + (f" (did you mean {hint!r}?)" if hint else ""))
    return x


def parse_param(raw: Any, vtype: str, options: tuple[str, ...] | None = None) -> Param:
    """One TOML value -> a Param. A list sweeps over its items, except that a flat array
    of numbers is one value of a tuple key (a list of arrays sweeps over tuples)."""
    if isinstance(raw, dict):
        return _parse_dist(raw, vtype) if "distribution" in raw else _parse_range(raw, vtype)
    if isinstance(raw, list) and (vtype != "tuple" or any(isinstance(v, list) for v in raw)):
        if not raw:
            raise ValueProblem("empty list: give at least one value")
        values = []
        for item in raw:
            try:
                values.append(check_scalar(item, vtype, options))
            except ValueProblem as e:
                raise ValueProblem(f"list item {item!r}: {e}") from None
            if values[-1] in values[:-1]:
                raise ValueProblem(f"duplicate value {item!r} in the list")
        return Choice(tuple(values))
    return Fixed(check_scalar(raw, vtype, options))


def _exact_keys(raw: dict, need: tuple[str, ...], what: str) -> None:
    for key in raw:
        if key not in need:
            raise ValueProblem(f"unknown key {key!r} in {what}{suggest(key, need)}")
    missing = [k for k in need if k not in raw]
    if missing:
        raise ValueProblem(f"{what} needs {', '.join(need)}; missing {', '.join(missing)}")


def _parse_range(raw: dict, vtype: str) -> Range:
    if vtype not in ("float", "int"):
        raise ValueProblem(f"a range {{min, max, step}} needs a numeric key, this one is {vtype}")
    if "step" not in raw and set(raw) <= {"min", "max"}:
        raise ValueProblem("a range needs min, max and step; for a continuous draw "
                           "write distribution = \"uniform\"")
    _exact_keys(raw, ("min", "max", "step"), "a range")
    lo, hi, step = (check_scalar(raw[k], vtype) for k in ("min", "max", "step"))
    if step <= 0:
        raise ValueProblem(f"range step must be positive, got {step}")
    if lo > hi:
        raise ValueProblem(f"range min ({lo}) is above max ({hi})")
    if (hi - lo) / step + 1 > MAX_RANGE_POINTS:
        raise ValueProblem(f"range has more than {MAX_RANGE_POINTS} points")
    return Range(lo, hi, step)


def _parse_dist(raw: dict, vtype: str) -> Dist:
    kind = raw["distribution"]
    if not isinstance(kind, str) or kind not in _DIST_KEYS:
        raise ValueProblem(f"distribution must be one of {', '.join(_DIST_KEYS)}, got {kind!r}")
    if vtype != "float":
        what = {"int": "integer", "bool": "true/false", "str": "string",
                "tuple": "array"}.get(vtype, vtype)
        raise ValueProblem(f"distributions draw real numbers and this key takes {what} "
                           "values: use a list or a range")
    need = _DIST_KEYS[kind]
    _exact_keys({k: v for k, v in raw.items() if k != "distribution"}, need,
                f"a {kind} distribution")
    a, b = (check_scalar(raw[k], "float") for k in need)
    if kind == "normal" and b <= 0:
        raise ValueProblem(f"normal std must be positive, got {b}")
    if kind != "normal" and a >= b:
        raise ValueProblem(f"{kind} min ({a}) must be below max ({b})")
    if kind == "loguniform" and a <= 0:
        raise ValueProblem(f"loguniform min must be positive, got {a}")
    return Dist(kind, a, b)


def _range_values(lo, hi, step) -> tuple:
    if all(isinstance(v, int) for v in (lo, hi, step)):
        return tuple(range(lo, hi + 1, step))
    n = math.floor((hi - lo) / step + 1e-9) + 1  # max lands on the grid despite float error
    return tuple(canon(lo + i * step) for i in range(n))


def bounds(p: Param) -> tuple[Any, ...]:
    """The extreme values a param can take (for range checks without expanding)."""
    if isinstance(p, Fixed):
        return (p.value,)
    if isinstance(p, (Choice, Cases)):
        return p.values
    if isinstance(p, Range):
        return (p.min, p.values[-1])
    if p.distribution == "normal":
        return (p.a - TRUNC * p.b, p.a + TRUNC * p.b)
    return (p.a, p.b)


def grid_values(p: Param) -> tuple:
    if isinstance(p, Fixed):
        return (p.value,)
    if isinstance(p, Dist):
        raise ValueProblem("distributions need sampling = \"random\" or \"sobol\"")
    return p.values


def sample(p: Param, u: float) -> Any:
    """The value at quantile u in [0, 1): lists and ranges pick a grid point (uniformly),
    distributions use their inverse CDF."""
    if isinstance(p, Fixed):
        return p.value
    if isinstance(p, (Choice, Range, Cases)):
        vals = p.values
        return vals[min(int(u * len(vals)), len(vals) - 1)]
    if p.distribution == "uniform":
        return canon(p.a + u * (p.b - p.a))
    if p.distribution == "loguniform":
        return canon(math.exp(math.log(p.a) + u * (math.log(p.b) - math.log(p.a))))
    lo, hi = ndtr(-TRUNC), ndtr(TRUNC)
    return canon(p.a + p.b * float(ndtri(lo + u * (hi - lo))))


def to_json(p: Param) -> Any:
    """The canonical JSON form of a param (for the study spec and hash)."""
    plain = lambda v: list(v) if isinstance(v, tuple) else v  # noqa: E731
    if isinstance(p, Fixed):
        return plain(p.value)
    if isinstance(p, Choice):
        return {"values": [plain(v) for v in p.values]}
    if isinstance(p, Range):
        return {"min": p.min, "max": p.max, "step": p.step}
    if isinstance(p, Cases):
        return [{k: plain(v) for k, v in row} for row in p.values]
    a, b = _DIST_KEYS[p.distribution]
    return {"distribution": p.distribution, a: p.a, b: p.b}
