"""Scenario values with a unit: ``Kp: "50 V/mm"``, ``V_max: "48 V"``, ``K: "3 kN/m"``, read by
pint, dimension-checked and converted to the unit the key expects (a gain's paper unit, an FMU
parameter's unit); a plain number is already in that unit. pint, not cosim.toolchain.units:
users write prefixes and units (kN, mH, rpm, g.cm^2) that the FMUs' SI unit table does not list."""

from __future__ import annotations

import functools
import math
import re


class UnitMismatch(ValueError):
    """A value whose unit does not fit the key (or is not a unit at all)."""


@functools.cache
def _registry():
    import pint  # ~0.5 s to load its definitions: only when a value has a unit

    return pint.UnitRegistry()


def pint_unit(modelica_unit: str) -> str:
    """A Modelica unit string in pint's syntax: "N.m.s/rad" -> "N*m*s/rad", "kg.m2" -> "kg*m**2"."""
    if modelica_unit in ("", "1"):
        return "dimensionless"
    text = re.sub(r"([A-Za-z]+)(-?\d+)", r"\1**\2", modelica_unit).replace(".", "*")
    return re.sub(r"\bOhm\b", "ohm", text)


def magnitude(value: float | str, unit: str) -> float:
    """``value`` in ``unit`` (pint syntax): a number as it is, a string such as "50 V/mm"
    converted; raises UnitMismatch (one line, without the value: the caller names it) if its
    dimension differs or it is no quantity."""
    if not isinstance(value, str):
        return value
    registry = _registry()
    import pint

    try:
        quantity = registry.Quantity(value)
    except (pint.errors.PintError, ValueError, SyntaxError, TypeError, AttributeError) as error:
        raise UnitMismatch(f"not a number with a unit ({' '.join(str(error).split())})") from None
    try:
        number = float(quantity.magnitude if quantity.unitless else quantity.to(unit).magnitude)
    except pint.errors.DimensionalityError:
        raise UnitMismatch(f"in {quantity.units:~}, not in a unit of {unit} "
                           f"({quantity.dimensionality} is not {registry.Unit(unit).dimensionality})") from None
    if not math.isfinite(number):
        raise UnitMismatch("not a finite number")
    return number
