"""Description of the variables a component exposes."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Causality(enum.Enum):
    """Role of a variable towards the outside of its component."""

    INPUT = "input"
    OUTPUT = "output"
    PARAMETER = "parameter"
    LOCAL = "local"


class VariableType(enum.Enum):
    """Value type of a variable; the engine exchanges REAL values only."""

    REAL = "real"
    INTEGER = "integer"
    BOOLEAN = "boolean"
    STRING = "string"


@dataclass(frozen=True)
class Variable:
    """One variable of a component.

    ``unit`` is the unit string of the model ("" when it has none), ``start`` its start value.
    """

    name: str
    causality: Causality
    type: VariableType = VariableType.REAL
    unit: str = ""
    start: float | None = None
