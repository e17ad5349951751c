"""System scenarios: any FMUs and connections from YAML or an SSP package, run by `cosim run`;
the SSP export round-trips, and libcosim runs the exported package as cosim does."""

import numpy as np
import pandas as pd
import pytest
from fmpy.ssp.ssd import read_ssd

from cosim.cli import main

CONNECTIONS = """  connections:
    - [drive.x, muscle.x_motor]
    - [drive.v, muscle.v_motor]
    - [muscle.f_motor, drive.f_load]
"""
EVENTS = """events:
  - {time: 0.1, variable: drive.x_ref, value: 0.005}
  - {start: 0.3, end: 0.4, variable: drive.x_ref, to: 0.0}
"""


def system_yaml(fmus, extra="", parameters="V_max: 48", simulation="{step: 0.001, stop_time: 0.5}"):
    return (f"name: drive_muscle\nsystem:\n  components:\n"
            f"    drive: {{fmu: {fmus / 'MotorDrive.fmu'}, parameters: {{{parameters}}}}}\n"
            f"    muscle: {{fmu: {fmus / 'Muscle.fmu'}, parameters: {{K: 30000}}}}\n"
            f"{CONNECTIONS}{extra}simulation: {simulation}\n")


@pytest.fixture
def fmus(fmu_dirs):
    return fmu_dirs[2]


def read(csv):
    return pd.read_csv(csv, comment="#")


def test_the_exported_package_reproduces_the_yaml_system_bit_for_bit(fmus, tmp_path):
    (tmp_path / "system.yaml").write_text(system_yaml(fmus, EVENTS))
    assert main(["run", str(tmp_path / "system.yaml"), "-o", str(tmp_path / "yaml.csv"), "-q"]) == 0
    assert main(["export", str(tmp_path / "system.yaml"), "-o", str(tmp_path / "system.ssp")]) == 0
    read_ssd(str(tmp_path / "system.ssp"), validate=True)  # the SSP 1.0 schema, checked by FMPy
    (tmp_path / "round.yaml").write_text(f"name: round\nsystem: {{ssp: system.ssp}}\n{EVENTS}"
                                         "simulation: {step: 0.001, stop_time: 0.5}\n")
    assert main(["run", str(tmp_path / "round.yaml"), "-o", str(tmp_path / "round.csv"), "-q"]) == 0
    yaml_run = read(tmp_path / "yaml.csv")
    assert yaml_run["muscle.f"].max() > 10.0  # the drive pulled the muscle
    assert (tmp_path / "round.csv").read_bytes() == (tmp_path / "yaml.csv").read_bytes()


def test_cosim_run_takes_a_package_with_its_default_experiment(fmus, tmp_path):
    (tmp_path / "system.yaml").write_text(system_yaml(fmus, simulation="{step: 0.001, stop_time: 0.25}"))
    main(["export", str(tmp_path / "system.yaml"), "-o", str(tmp_path / "system.ssp")])
    assert main(["run", str(tmp_path / "system.ssp"), "-o", str(tmp_path / "ssp.csv"), "-q"]) == 0
    assert read(tmp_path / "ssp.csv")["time"].iloc[-1] == 0.25


def test_libcosim_runs_the_exported_package_as_cosim_does_with_held_inputs(fmus, tmp_path):
    """Held inputs (extrapolation 0) are libcosim's fixed-step algorithm; the drive's reference
    is a start value bound in the package, so both masters see the same system."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    (tmp_path / "system.yaml").write_text(system_yaml(
        fmus, parameters="V_max: 48, x_ref: 0.005", simulation="{step: 0.001, stop_time: 0.2, extrapolation: 0}"))
    main(["export", str(tmp_path / "system.yaml"), "-o", str(tmp_path / "system.ssp")])
    assert main(["run", str(tmp_path / "system.yaml"), "-o", str(tmp_path / "cosim.csv"), "-q"]) == 0
    ours = read(tmp_path / "cosim.csv")
    execution = CosimExecution.from_ssp_file(str(tmp_path / "system.ssp"), step_size=1_000_000)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for n, i in index.items()}
    signals = [("drive", "x"), ("drive", "i"), ("muscle", "f"), ("muscle", "stretch")]
    rows = []
    for _ in range(200):
        assert execution.step()
        rows.append([observer.last_real_values(index[c], [refs[c][v]])[0] for c, v in signals])
    theirs = np.array(rows)
    for j, (component, variable) in enumerate(signals):
        reference = ours[f"{component}.{variable}"].to_numpy()[1:]
        span = np.ptp(reference)
        assert span > 0
        assert np.max(np.abs(theirs[:, j] - reference)) <= 1e-9 * span, (component, variable)


@pytest.mark.parametrize("change, message", [
    (("MotorDrive.fmu", "NoSuch.fmu"), "system.components.drive.fmu: FMU file"),
    (("[drive.x, muscle.x_motor]", "[drive.nope, muscle.x_motor]"), "has no variable 'nope'"),
    (("[drive.x, muscle.x_motor]", "[drive.x, drive.x]"), "is output, expected input"),
    (("stop_time: 0.5}", "stop_time: 0.5}\noutputs: [muscle.nope]"), "outputs[0]: component 'muscle' has no variable"),
    (("K: 30000", "K: .nan"), "system.components.muscle.parameters.K"),
])
def test_mistakes_are_one_line_errors_at_their_key(fmus, tmp_path, capsys, change, message):
    text = system_yaml(fmus, EVENTS).replace(*change)
    (tmp_path / "s.yaml").write_text(text)
    assert main(["validate", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_an_event_on_an_unknown_variable_names_its_key(fmus, tmp_path, capsys):
    (tmp_path / "s.yaml").write_text(system_yaml(fmus, EVENTS.replace("drive.x_ref, value", "drive.nope, value")))
    assert main(["validate", str(tmp_path / "s.yaml")]) == 2
    assert "events[0].variable" in capsys.readouterr().err


def test_a_package_that_is_not_a_zip_is_one_line(tmp_path, capsys):
    (tmp_path / "bad.ssp").write_text("not a zip")
    assert main(["run", str(tmp_path / "bad.ssp"), "-o", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert "not a usable SSP package: not a zip archive" in err and err.count("\n") == 1


def test_a_float_value_may_carry_a_unit_converted_to_the_fmus(fmus, tmp_path, capsys):
    (tmp_path / "plain.yaml").write_text(system_yaml(fmus, EVENTS, parameters="V_max: 48"))
    (tmp_path / "unit.yaml").write_text(system_yaml(fmus, EVENTS, parameters='V_max: "48000 mV"'))
    for name in ("plain", "unit"):
        assert main(["run", str(tmp_path / f"{name}.yaml"), "-o", str(tmp_path / f"{name}.csv"), "-q"]) == 0
    assert (tmp_path / "unit.csv").read_bytes() == (tmp_path / "plain.csv").read_bytes()
    (tmp_path / "wrong.yaml").write_text(system_yaml(fmus, EVENTS, parameters='V_max: "48 A"'))
    assert main(["validate", str(tmp_path / "wrong.yaml")]) == 2
    err = capsys.readouterr().err
    assert f"wrong.yaml:4: system.components.drive.parameters.V_max: '48 A': drive.V_max is Real (parameter): " \
           "in A, not in a unit of V" in err and err.count("\n") == 1, err
