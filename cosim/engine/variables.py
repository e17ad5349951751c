"""Description of the variables a component exposes."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Causality(enum.Enum):
    """Role of a variable towards the outside of its component."""

    INPUT = "input"
    OUTPUT = "output"
    PARAMETER = "parameter"
    LOCAL = "local"


class VariableType(enum.Enum):
    """Value type of a variable, by FMI 3's names (FMI 2's Real is REAL, its Integer INTEGER).

    Numeric types (every float and integer width, Boolean, enumeration) are exchanged as
    float64 values, exactly: a conversion that would change a value is refused (an Int64 or
    UInt64 with no exact float64, i.e. some beyond 2**53 in magnitude; a non-integer or
    out-of-range value for an integer; not 0/1 for a Boolean). A Float32 is set to the
    nearest float32. STRING and BINARY values are Python ``str`` and ``bytes`` objects
    (``Component.resolve_objects``).
    """

    REAL = "real"
    """64-bit float (FMI 2 Real, FMI 3 Float64)."""
    FLOAT32 = "float32"
    INT8 = "int8"
    UINT8 = "uint8"
    INT16 = "int16"
    UINT16 = "uint16"
    INTEGER = "integer"
    """32-bit signed integer (FMI 2 Integer, FMI 3 Int32)."""
    UINT32 = "uint32"
    INT64 = "int64"
    UINT64 = "uint64"
    BOOLEAN = "boolean"
    ENUMERATION = "enumeration"
    STRING = "string"
    BINARY = "binary"

    @property
    def numeric(self) -> bool:
        """True if exchanged as float64 values (every type but STRING and BINARY)."""
        return self not in (VariableType.STRING, VariableType.BINARY)

    @property
    def continuous(self) -> bool:
        """True for the float types: the only ones that may be extrapolated or ramped."""
        return self in (VariableType.REAL, VariableType.FLOAT32)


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

    ``unit`` is the unit string of the model ("" when it has none), ``start`` its start value
    (a float for numeric types, ``str`` / ``bytes`` for STRING / BINARY).
    ``variability`` None: the default of its causality (a parameter is tunable, any other
    variable continuous). ``element_of`` names the FMI 3 array variable this one is an
    element of (``name[i]``, 1-based, row-major): elements can be recorded and connected
    from, but not set.
    """

    name: str
    causality: Causality
    type: VariableType = VariableType.REAL
    unit: str = ""
    start: float | str | bytes | None = None
    variability: Variability | None = None
    element_of: str | None = None

    @property
    def changeable(self) -> bool:
        """True if the value may be set between communication steps (an input, or a
        tunable parameter), not only before initialisation."""
        if self.causality is Causality.INPUT:
            return True
        return self.causality is Causality.PARAMETER and self.variability in (None, Variability.TUNABLE)


_INTEGER_BITS = {VariableType.INT8: (True, 8), VariableType.UINT8: (False, 8),
                 VariableType.INT16: (True, 16), VariableType.UINT16: (False, 16),
                 VariableType.INTEGER: (True, 32), VariableType.UINT32: (False, 32),
                 VariableType.INT64: (True, 64), VariableType.UINT64: (False, 64),
                 VariableType.ENUMERATION: (True, 64)}
"""Signedness and width of the integer types (an FMI 2 enumeration is 32-bit: the FMU
refuses a wider value when it is set)."""


def exchanged_value(variable: Variable, value: object) -> float | str | bytes:
    """``value`` as the engine exchanges it for ``variable``: a float for numeric types (a
    Boolean as 0.0 / 1.0), ``str`` / ``bytes`` for STRING / BINARY. ValueError (saying
    why) if it is not a value of that type, or an integer without an exact float64 (some
    beyond 2**53 in magnitude), which the float64 exchange cannot carry."""
    kind = variable.type
    if kind is VariableType.STRING or kind is VariableType.BINARY:
        wanted = str if kind is VariableType.STRING else bytes
        if not isinstance(value, wanted):
            raise ValueError(f"{kind.value} variable '{variable.name}' needs a {wanted.__name__}, not {value!r}")
        return value
    if isinstance(value, (str, bytes)) or not isinstance(value, (int, float)):
        raise ValueError(f"{kind.value} variable '{variable.name}' needs a number, not {value!r}")
    number = float(value)
    if kind.continuous:
        return number
    if kind is VariableType.BOOLEAN:
        if number not in (0.0, 1.0):
            raise ValueError(f"boolean variable '{variable.name}' needs true/false (1/0), not {value!r}")
        return number
    signed, bits = _INTEGER_BITS[kind]
    low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1) if signed else (0, 2 ** bits - 1)
    if not (math.isfinite(number) and number == int(number) and int(value) == value
            and low <= value <= high):
        raise ValueError(f"{kind.value} variable '{variable.name}' needs a whole number in "
                         f"[{low}, {high}], not {value!r}")
    if int(number) != value:
        raise ValueError(f"{kind.value} value {value} of '{variable.name}' has no exact float64 "
                         "(it is beyond 2**53): the exchange cannot carry it")
    return number
