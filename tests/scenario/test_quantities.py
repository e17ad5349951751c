"""Scenario values with units (pint): converted into the key's unit, a wrong dimension is a
one-line mistake at the key; every FMU parameter unit reads in pint with the dimension the
toolchain's own unit table gives it."""

from pathlib import Path

import pytest

from cosim.engine.variables import Causality
from cosim.scenario.loader import ScenarioError, load_built, parse
from cosim.scenario.quantities import UnitMismatch, magnitude, pint_unit, _registry
from cosim.toolchain import units

ROOT = Path(__file__).resolve().parents[2]


def built(tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text("name: u\n" + text)
    return load_built(path)


def test_values_with_units_equal_the_plain_numbers_in_the_keys_units(tmp_path):
    plain = built(tmp_path, "gains: {e2: {Kp: 40, Kd: 0.5}}\nmotor: {V_max: 48, r_drum: 0.012}\nmuscle: {K: 30000}\n")
    united = built(tmp_path, 'gains: {e2: {Kp: "4e4 V/m", Kd: "0.5 V*s/mm"}}\n'
                             'motor: {V_max: "48000 mV", r_drum: "12 mm"}\nmuscle: {K: "30 kN/m"}\n')
    assert united[0] == plain[0]  # the scenario as built: numbers in the same units
    drive = {c.name: c for c in united[1].system.components}["drive_e2"]
    assert drive.start_values["Kp"] == pytest.approx(4e4) and drive.start_values["V_max"] == pytest.approx(48.0)


@pytest.mark.parametrize("text, location, message", [
    ('motor: {V_max: "48 A"}\n', "s.yaml:2: motor.V_max: ", "'48 A': in A, not in a unit of V"),
    ('gains: {e2: {Kp: "50 V/s", Kd: 1}}\n', "s.yaml:2: gains.e2.Kp: ", "'50 V/s': in V / s, not in a unit of V/mm"),
    ('muscle: {K: "3000 N/parsec2"}\n', "s.yaml:2: muscle.K: ", "not a number with a unit"),
])
def test_a_value_in_the_wrong_unit_is_a_mistake_at_its_key(tmp_path, text, location, message):
    with pytest.raises(ScenarioError) as raised:
        built(tmp_path, text)
    assert str(raised.value).startswith(str(tmp_path / location)) and message in str(raised.value)
    assert "\n" not in str(raised.value)


def test_plain_numbers_and_number_strings_keep_todays_units():
    assert magnitude(50.0, "V/mm") == 50.0 and magnitude("50", "V/mm") == 50.0
    with pytest.raises(UnitMismatch):
        magnitude("1 m", "s")
    scenario, _ = parse("name: g\ngains: {e2: {Kp: 5, Kd: 0.1}}\n")
    assert scenario.gains["e2"].Kp == 5.0


def test_every_fmu_parameter_unit_reads_in_pint_with_the_toolchains_dimension():
    _, built_system, _ = load_built(ROOT / "scenarios" / "stance.yaml")
    base = {"kg": "[mass]", "m": "[length]", "s": "[time]", "A": "[current]", "K": "[temperature]"}
    seen = set()
    for component in built_system.system.components[1:3]:  # one MotorDrive, one Muscle
        for variable in component.variables.values():
            if variable.causality is not Causality.PARAMETER or variable.unit in seen:
                continue
            seen.add(variable.unit)
            exponents = dict(zip(units.BASE_UNITS, units.parse(variable.unit or "1").exponents))
            expected = {base[u]: e for u, e in exponents.items() if e and u in base}
            dimensionality = _registry().Unit(pint_unit(variable.unit)).dimensionality
            assert dict(dimensionality) == expected, variable.unit
    assert {"V", "Ohm", "H", "kg.m2", "N.m.s/rad", "N/m3"} <= seen
