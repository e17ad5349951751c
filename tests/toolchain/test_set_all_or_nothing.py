"""The generic runtime's set (fmi2SetReal / fmi3SetFloat64) checks every value before it
applies any: a call whose last value is bad (not finite, outside the declared range, an
unknown value reference, a computed variable while stepping) fails and leaves the first
value unchanged. Through FMPy on the project's Muscle FMU."""

import math

import pytest
from fmpy.fmi1 import FMICallException

from tests.toolchain.stepping import get_values, initialise, open_fmu, set_values

BAD = {  # the last value of a two-value set: (variable or value reference, value, expected log)
    "not finite": ("B", math.nan, "set: B = nan is not finite at t = 0 s"),
    "out of range": ("K_tendon", 0.5, "set: K_tendon = 0.5 is outside its range [1, 1e+08] at t = 0 s"),
    "unknown reference": (10_000, 1.0, "set: unknown value reference 10000"),
    "computed while stepping": ("f", 1.0, "set: f is computed by the model and cannot be set while stepping"),
}


@pytest.mark.parametrize("case", BAD)
def test_a_failing_set_applies_none_of_its_values(fmu_dir, case, capsys):
    slave, vrs = open_fmu(fmu_dir / "Muscle.fmu")
    try:
        initialise(slave, vrs, {})
        before = get_values(slave, vrs, ["K"])[0]
        assert before == 3000.0  # the declared start value
        name, value, message = BAD[case]
        reference = vrs[name] if isinstance(name, str) else name
        setter = slave.setFloat64 if hasattr(slave, "setFloat64") else slave.setReal
        capsys.readouterr()
        with pytest.raises(FMICallException):
            setter([vrs["K"], reference], [5000.0, value])
        assert message in capsys.readouterr().out  # the FMU's log, printed by FMPy's logger
        assert get_values(slave, vrs, ["K"])[0] == before
        set_values(slave, vrs, {"K": 5000.0})  # a good call still applies
        assert get_values(slave, vrs, ["K"])[0] == 5000.0
    finally:
        slave.terminate()
        slave.freeInstance()
