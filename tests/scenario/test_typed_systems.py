"""System scenarios take values of every FMI type in the YAML, checked against each FMU
variable's type at validation: the engine's test FMU `typed` (tests/engine/fmus, every FMI 2
and FMI 3 type as input, output and parameter) given start values and set events of each
type produces its outputs by the model's formulas (typed.c), its SSP export carries them
(typed parameters, an enumeration by item name) and runs to the same CSV byte for byte, and
a value of the wrong type is one line naming file:line, key, FMU variable and its type."""

import numpy as np
import pandas as pd
import pytest
from fmpy.ssp.ssd import read_ssd

from cosim.cli import main

STEP, STOP = 0.1, 1.0
STARTS = {2: ('real_in: 0.5, real_gain: 3, int_in: 40, bool_in: true, enum_in: high, str_in: "ab c", '
              'str_prefix: "p-"'),
          3: ('real_in: 0.5, real_gain: 3, int_in: 40, bool_in: true, enum_in: high, str_in: "ab c", '
              'str_prefix: "p-", i8_in: -7, u8_in: 9, i16_in: 1000, u16_in: 2000, u32_in: 3000, i64_in: -5, '
              'u64_in: 6, bin_in: "0a0b0c"')}
EVENTS = {2: ["{time: 0.3, variable: typed.int_in, value: -4}", "{time: 0.3, variable: typed.bool_in, value: false}",
              "{time: 0.5, variable: typed.enum_in, value: low}", "{time: 0.5, variable: typed.str_in, value: xyz}",
              "{start: 0.6, end: 0.8, variable: typed.real_in, to: 1.5}"]}
EVENTS[3] = EVENTS[2] + ["{time: 0.4, variable: typed.bin_in, value: ff00}",
                         "{time: 0.2, variable: typed.u8_in, value: 200}"]


def scenario(fmu, version, starts=None, events=None) -> str:
    """The typed FMU alone, 10 steps of 0.1 s; int_offset through system.parameters."""
    listed = "".join(f"\n  - {e}" for e in (EVENTS[version] if events is None else events)) or " []"
    return (f"name: typed\nsystem:\n  components:\n    typed:\n      fmu: {fmu}\n"
            f"      parameters: {{{STARTS[version] if starts is None else starts}}}\n"
            f"  parameters: {{typed.int_offset: 5}}\nevents:{listed}\nsimulation: {{step: {STEP}, stop_time: {STOP}}}\n")


def held(t: float, start, changes) -> object:
    """The value an input holds over the step that starts at t: the last change at or before t."""
    value = start
    for time, changed in changes:
        if time <= t + 1e-9:
            value = changed
    return value


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
def test_values_of_every_type_reach_the_fmu_and_its_package(test_fmus, tmp_path, version):
    fmu = test_fmus[version] / "typed.fmu"
    (tmp_path / "typed.yaml").write_text(scenario(fmu, version))
    assert main(["run", str(tmp_path / "typed.yaml"), "-o", str(tmp_path / "typed.csv"), "-q"]) == 0
    objects = {"typed.str_out": str, "typed.bin_out": str}
    frame = pd.read_csv(tmp_path / "typed.csv", comment="#", dtype=objects, keep_default_na=False)
    assert len(frame) == 11
    for k, row in frame.iterrows():
        t, before = k * STEP, (k - 1) * STEP  # the outputs at t_k come from the inputs held over the last step
        if k == 0:
            before = 0.0
        ramp = 0.5 + (1.5 - 0.5) * ((before - 0.6) / 0.2) if 0.6 - 1e-9 <= before < 0.8 - 1e-9 else held(
            before, 0.5, [(0.8, 1.5)])
        assert row["typed.real_out"] == pytest.approx(3 * ramp + t, abs=1e-12)
        assert row["typed.int_out"] == held(before, 40, [(0.3, -4)]) + 5 * k
        if abs(t - 0.5) > 1e-9:
            assert row["typed.bool_out"] == int(held(before, True, [(0.3, False)]) != (t >= 0.5))
        assert row["typed.enum_out"] == held(before, 3, [(0.5, 1)]) % 3 + 1   # high = 3, low = 1
        assert row["typed.str_out"] == f"p-{held(before, 'ab c', [(0.5, 'xyz')])}{k}"
        if version == 3:
            assert (row["typed.i8_out"], row["typed.i16_out"], row["typed.u16_out"]) == (-7 - k, 1000 - 3 * k, 2000 + 3 * k)
            assert (row["typed.u32_out"], row["typed.i64_out"], row["typed.u64_out"]) == (
                3000 + 1000 * k, -5 - 1000003 * k, 6 + k)
            assert row["typed.u8_out"] == held(before, 9, [(0.2, 200)]) + k
            assert row["typed.bin_out"] == bytes(reversed(bytes.fromhex(held(before, "0a0b0c", [(0.4, "ff00")])))).hex()
    assert (frame["typed.str_out"].iloc[0], frame["typed.str_out"].iloc[-1]) == ("p-ab c0", "p-xyz10")

    assert main(["export", str(tmp_path / "typed.yaml"), "-o", str(tmp_path / "typed.ssp")]) == 0
    ssd = read_ssd(str(tmp_path / "typed.ssp"), validate=True)  # SSP 1.0 schema, checked by FMPy
    bound = {p.name: (p.type, p.value) for b in ssd.system.elements[0].parameterBindings
             for s in b.parameterValues for p in s.parameters}
    assert bound["enum_in"] == ("Enumeration", "high") and bound["bool_in"] == ("Boolean", "true")
    assert bound["int_in"] == ("Integer", "40") and bound["str_in"] == ("String", "ab c")
    assert bound["real_gain"] == ("Real", "3.0")
    listed = "".join(f"  - {e}\n" for e in EVENTS[version])
    (tmp_path / "package.yaml").write_text(f"name: package\nsystem: {{ssp: typed.ssp}}\nevents:\n{listed}"
                                           f"simulation: {{step: {STEP}, stop_time: {STOP}}}\n")
    assert main(["run", str(tmp_path / "package.yaml"), "-o", str(tmp_path / "package.csv"), "-q"]) == 0
    assert (tmp_path / "package.csv").read_bytes() == (tmp_path / "typed.csv").read_bytes()


MISTAKES = [  # (FMI version, start values or None, events or None, line, key, message)
    (3, "int_in: 2.5", None, 6, "system.components.typed.parameters.int_in",
     "2.5: typed.int_in is Int32 (input): needs a whole number"),
    (2, "int_in: 2.5", None, 6, "system.components.typed.parameters.int_in",
     "2.5: typed.int_in is Integer (input): needs a whole number"),
    (3, "bool_in: 1", None, 6, "system.components.typed.parameters.bool_in",
     "1: typed.bool_in is Boolean (input): needs true or false"),
    (3, "real_in: true", None, 6, "system.components.typed.parameters.real_in",
     "True: typed.real_in is Float64 (input): needs a number (or a string with a unit)"),
    (3, "str_prefix: 7", None, 6, "system.components.typed.parameters.str_prefix",
     "7: typed.str_prefix is String (parameter): needs a string"),
    (2, "enum_in: medium", None, 6, "system.components.typed.parameters.enum_in",
     "'medium': typed.enum_in is Enumeration (input): needs one of its items low (1), middle (2), high (3), "
     "or its number"),
    (3, "u8_in: 256", None, 6, "system.components.typed.parameters.u8_in",
     "256: typed.u8_in is UInt8 (input): uint8 variable 'u8_in' needs a whole number in [0, 255]"),
    (3, "bin_in: xyz", None, 6, "system.components.typed.parameters.bin_in",
     "'xyz': typed.bin_in is Binary (input): needs a string of hexadecimal digits, two per byte"),
    (3, "real_in: [1, 2]", None, 6, "system.components.typed.parameters.real_in",
     "input should be a number, true/false or a string"),
    (3, "", ["{time: 0.2, variable: typed.int_in, value: a}"], 9, "events[0].value",
     "'a': typed.int_in is Int32 (input): needs a whole number"),
    (3, "", ["{start: 0.2, end: 0.4, variable: typed.int_in, to: 3}"], 9, "events[0].variable",
     "typed.int_in is Int32: a ramp moves float variables only (set it with {time, value})"),
    (3, "", ["{time: 0.2, variable: typed.real_gain, value: 2.0}"], 9, "events[0].variable",
     "event target 'typed.real_gain' is a fixed parameter: it cannot change after initialisation"),
    (3, "", ["{time: 0.2, variable: typed.real_out, value: 2.0}"], 9, "events[0].variable",
     "event target 'typed.real_out' is output; only inputs and parameters can be set"),
]


@pytest.mark.parametrize("version, starts, events, line, key, message", MISTAKES, ids=[m[5][:30] for m in MISTAKES])
def test_a_value_of_the_wrong_type_is_one_line_naming_variable_and_type(test_fmus, tmp_path, capsys, version, starts,
                                                                        events, line, key, message):
    path = tmp_path / "typed.yaml"
    path.write_text(scenario(test_fmus[version] / "typed.fmu", version, starts, events or []))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cosim validate: error: {path}:{line}: {key}: ") and message in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_an_integer_beyond_ssp_1_0s_32_bits_is_one_line_on_export(test_fmus, tmp_path, capsys):
    path = tmp_path / "typed.yaml"
    path.write_text(scenario(test_fmus[3] / "typed.fmu", 3, "u32_in: 4000000000", []))
    assert main(["run", str(path), "-o", str(tmp_path / "typed.csv"), "-q"]) == 0  # the engine takes it
    assert main(["export", str(path), "-o", str(tmp_path / "typed.ssp")]) == 2
    err = capsys.readouterr().err
    assert err == (f"cosim export: error: {tmp_path / 'typed.ssp'}: parameter typed.u32_in: 4000000000: SSP 1.0 "
                   "Integer parameters are 32-bit (-2147483648..2147483647)\n")
    assert not (tmp_path / "typed.ssp").exists()
