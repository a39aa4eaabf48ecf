"""The error every model builder raises for a bad parameter: it names the field."""
from __future__ import annotations


class ParameterError(ValueError):
    """A design or terrain parameter outside what can be built; `field` names it."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


def require(condition: bool, field: str, message: str) -> None:
    if not condition:
        raise ParameterError(field, message)


def require_positive(value: float, field: str) -> None:
    require(bool(value > 0) and value == value and value != float("inf"), field,
            f"must be a positive finite number, got {value!r}")
