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


class Variability(enum.Enum):
    """When a variable's value may change (FMI's variability)."""

    CONSTANT = "constant"
    FIXED = "fixed"
    """Set before initialisation only."""
    TUNABLE = "tunable"
    """May be changed between communication steps (a tunable parameter)."""
    DISCRETE = "discrete"
    CONTINUOUS = "continuous"


@dataclass(frozen=True)
class Variable:
    """One variable of a component.

    ``unit`` is the unit string of the model ("" when it has none), ``start`` its start value.
    ``variability`` None: the default of its causality (a parameter is tunable, any other
    variable continuous).
    """

    name: str
    causality: Causality
    type: VariableType = VariableType.REAL
    unit: str = ""
    start: float | None = None
    variability: Variability | None = None

    @property
    def changeable(self) -> bool:
        """True if the value may be set between communication steps (an input, or a
        tunable parameter), not only before initialisation."""
        if self.causality is Causality.INPUT:
            return True
        return self.causality is Causality.PARAMETER and self.variability in (None, Variability.TUNABLE)
