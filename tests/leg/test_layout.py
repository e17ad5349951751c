"""`cosim.leg.layout`: a declared layout packs and reads back what it was given."""

from dataclasses import dataclass

import numpy as np
import pytest

from cosim.leg.layout import Field, Layout

LAYOUT = Layout([Field("mass", "kg"), Field("force", "N", labels=("x", "z")), Field("gains", "1", size=3)])


def test_offsets_slices_columns_and_units_follow_the_declaration_order():
    assert LAYOUT.size == len(LAYOUT) == 6
    assert [LAYOUT.offset(n) for n in LAYOUT.names] == [0, 1, 3]
    assert LAYOUT.slice("force") == slice(1, 3)
    assert LAYOUT.columns == ("mass", "force_x", "force_z", "gains_0", "gains_1", "gains_2")
    assert LAYOUT.units == ("kg", "N", "N", "1", "1", "1")
    assert LAYOUT.unit("force_z") == LAYOUT.unit("force") == "N"


def test_pack_takes_a_mapping_or_a_dataclass_and_unpack_returns_it():
    @dataclass
    class Values:
        mass: float
        force: tuple
        gains: np.ndarray

    values = Values(2.0, (1.0, -3.0), np.array([4.0, 5.0, 6.0]))
    packed = LAYOUT.pack(values)
    assert np.array_equal(packed, [2, 1, -3, 4, 5, 6]) and not packed.flags.writeable
    assert np.array_equal(LAYOUT.pack(vars(values)), packed)
    back = LAYOUT.unpack(packed)
    assert back["mass"] == 2.0 and np.array_equal(back["force"], [1, -3]) and np.array_equal(back["gains"], [4, 5, 6])
    rows = LAYOUT.unpack(np.stack([packed, 2 * packed]))  # rows of a record
    assert np.array_equal(rows["mass"], [2.0, 4.0])


def test_mistakes_are_named():
    with pytest.raises(ValueError, match="'force' needs 2"):
        LAYOUT.pack({"mass": 1.0, "force": 1.0, "gains": (1, 2, 3)})
    with pytest.raises(ValueError, match="declared twice"):
        Layout([Field("a", "m"), Field("a", "s")])
    with pytest.raises(KeyError, match="no field 'speed'"):
        LAYOUT.offset("speed")
