"""Modelica unit strings ("N.m.s/rad", "kg.m2", "m/s") as SI base-unit exponents, for the
UnitDefinitions of modelDescription.xml."""

from __future__ import annotations

import re
from dataclasses import dataclass

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

# symbol -> (factor, exponents of BASE_UNITS)
_SYMBOLS: dict[str, tuple[float, tuple[int, ...]]] = {
    "kg": (1.0, (1, 0, 0, 0, 0, 0, 0, 0)), "g": (1e-3, (1, 0, 0, 0, 0, 0, 0, 0)),
    "m": (1.0, (0, 1, 0, 0, 0, 0, 0, 0)), "mm": (1e-3, (0, 1, 0, 0, 0, 0, 0, 0)),
    "s": (1.0, (0, 0, 1, 0, 0, 0, 0, 0)), "A": (1.0, (0, 0, 0, 1, 0, 0, 0, 0)),
    "K": (1.0, (0, 0, 0, 0, 1, 0, 0, 0)), "mol": (1.0, (0, 0, 0, 0, 0, 1, 0, 0)),
    "cd": (1.0, (0, 0, 0, 0, 0, 0, 1, 0)), "rad": (1.0, (0, 0, 0, 0, 0, 0, 0, 1)),
    "N": (1.0, (1, 1, -2, 0, 0, 0, 0, 0)), "J": (1.0, (1, 2, -2, 0, 0, 0, 0, 0)),
    "W": (1.0, (1, 2, -3, 0, 0, 0, 0, 0)), "V": (1.0, (1, 2, -3, -1, 0, 0, 0, 0)),
    "Ohm": (1.0, (1, 2, -3, -2, 0, 0, 0, 0)), "H": (1.0, (1, 2, -2, -2, 0, 0, 0, 0)),
    "Hz": (1.0, (0, 0, -1, 0, 0, 0, 0, 0)), "1": (1.0, (0,) * 8),
}


@dataclass(frozen=True)
class Unit:
    name: str
    factor: float
    exponents: tuple[int, ...]  # of BASE_UNITS


def _factor(text: str) -> tuple[float, tuple[int, ...]]:
    match = re.fullmatch(r"([A-Za-z]+|1)(-?\d+)?", text)
    if not match or match.group(1) not in _SYMBOLS:
        raise ValueError(f"unknown unit {text!r} (known: {', '.join(sorted(_SYMBOLS))})")
    factor, exponents = _SYMBOLS[match.group(1)]
    power = int(match.group(2) or 1)
    return factor ** power, tuple(e * power for e in exponents)


def _product(text: str) -> tuple[float, tuple[int, ...]]:
    text = text.strip().removeprefix("(").removesuffix(")")
    factor, exponents = 1.0, (0,) * len(BASE_UNITS)
    for part in text.split("."):
        f, e = _factor(part)
        factor, exponents = factor * f, tuple(a + b for a, b in zip(exponents, e))
    return factor, exponents


def parse(name: str) -> Unit:
    """Parses a Modelica unit string; raises ValueError naming an unknown symbol."""
    numerator, _, denominator = name.partition("/")
    factor, exponents = _product(numerator)
    if denominator:
        f, e = _product(denominator)
        factor, exponents = factor / f, tuple(a - b for a, b in zip(exponents, e))
    return Unit(name, factor, exponents)


def per_second(name: str) -> str:
    """The unit of the time derivative of a quantity in unit ``name``."""
    if not name or name == "1":
        return "1/s"
    numerator, _, denominator = name.partition("/")
    if not denominator:
        return f"{name}/s"
    denominator = denominator.strip().removeprefix("(").removesuffix(")")
    return f"{numerator}/({denominator}.s)"
