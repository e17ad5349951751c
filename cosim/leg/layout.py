"""Declared layouts of the leg's packed float arrays: ordered named fields with units.

A kernel takes floats in one flat float64 array; a `Layout` says once which name sits at
which offset, in which unit, and every reader derives its offsets from it (kernels read
module constants such as ``TRUNK_MASS = PARAMETERS.offset("trunk_mass")``, which numba
freezes at compile time; recorders take `columns` and `units`). Example::

    LAYOUT = Layout([Field("mass", "kg"), Field("force", "N", labels=("x", "z"))])
    LAYOUT.offset("force"), LAYOUT.slice("force"), LAYOUT.columns  # 1, slice(1, 3), ('mass', 'force_x', 'force_z')
    LAYOUT.pack({"mass": 2.0, "force": (1.0, 0.0)})  # array([2., 1., 0.]), read-only
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Field:
    """One named entry of a layout: `size` consecutive floats in `unit` (SI, "1" for a
    dimensionless number). With `labels` the size is their number and each element has
    the column name ``f"{name}_{label}"``."""

    name: str
    unit: str
    size: int = 1
    labels: tuple[str, ...] | None = None
    description: str = ""

    def __post_init__(self) -> None:
        if self.labels is not None:
            object.__setattr__(self, "labels", tuple(self.labels))
            object.__setattr__(self, "size", len(self.labels))
        if self.size < 1:
            raise ValueError(f"Field {self.name!r}: size must be >= 1, got {self.size}")

    @property
    def columns(self) -> tuple[str, ...]:
        """Flat names of the field's elements (the name itself when it is one float)."""
        if self.labels is not None:
            return tuple(f"{self.name}_{label}" for label in self.labels)
        return (self.name,) if self.size == 1 else tuple(f"{self.name}_{i}" for i in range(self.size))


class Layout:
    """Ordered fields of a packed float array -> offsets, slices, units, column names."""

    def __init__(self, fields: Iterable[Field]) -> None:
        self.fields = tuple(fields)
        self._offset: dict[str, int] = {}
        offset = 0
        for f in self.fields:
            if f.name in self._offset:
                raise ValueError(f"Layout: field {f.name!r} declared twice")
            self._offset[f.name] = offset
            offset += f.size
        self._field = {f.name: f for f in self.fields}
        self.size = offset
        """Length of the packed array."""

    def __len__(self) -> int:
        return self.size

    def __contains__(self, name: str) -> bool:
        return name in self._field

    @property
    def names(self) -> tuple[str, ...]:
        """Field names in order."""
        return tuple(f.name for f in self.fields)

    def field(self, name: str) -> Field:
        """The field called `name` (KeyError naming the known fields otherwise)."""
        try:
            return self._field[name]
        except KeyError:
            raise KeyError(f"no field {name!r} in layout ({', '.join(self.names)})") from None

    def offset(self, name: str) -> int:
        """Offset of the field's first element."""
        self.field(name)
        return self._offset[name]

    def slice(self, name: str) -> slice:
        """Slice of the field's elements."""
        start = self.offset(name)
        return slice(start, start + self._field[name].size)

    def unit(self, name: str) -> str:
        """Unit of a field, by field name or by column name."""
        if name in self._field:
            return self._field[name].unit
        return self.units[self.columns.index(name)]

    @property
    def columns(self) -> tuple[str, ...]:
        """One name per element of the packed array (see `Field.columns`)."""
        return tuple(c for f in self.fields for c in f.columns)

    @property
    def units(self) -> tuple[str, ...]:
        """One unit per element of the packed array."""
        return tuple(f.unit for f in self.fields for _ in range(f.size))

    def pack(self, values: Mapping | object, out: np.ndarray | None = None) -> np.ndarray:
        """The packed array of `values`, a mapping or an object (e.g. a dataclass) with
        one item or attribute per field name (scalars, or sequences of the field's size).
        Read-only unless written into `out`."""
        get = values.__getitem__ if isinstance(values, Mapping) else lambda name: getattr(values, name)
        packed = np.empty(self.size) if out is None else out
        for f in self.fields:
            value = np.asarray(get(f.name), dtype=float).reshape(-1)
            if value.size != f.size:
                raise ValueError(f"Layout.pack: field {f.name!r} needs {f.size} value(s), got {value.size}")
            packed[self.slice(f.name)] = value
        if out is None:
            packed.flags.writeable = False
        return packed

    def unpack(self, packed: np.ndarray) -> dict[str, float | np.ndarray]:
        """Field name -> value (float, or array for a field of several elements); for
        rows of packed arrays (..., size), arrays over the rows."""
        packed = np.asarray(packed, dtype=float)
        if packed.shape[-1] != self.size:
            raise ValueError(f"Layout.unpack: expected {self.size} values, got {packed.shape[-1]}")
        out: dict[str, float | np.ndarray] = {}
        for f in self.fields:
            if f.size > 1:
                out[f.name] = packed[..., self.slice(f.name)].copy()
            else:
                value = packed[..., self._offset[f.name]]
                out[f.name] = float(value) if packed.ndim == 1 else value.copy()
        return out
