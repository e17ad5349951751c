"""Every class of scenario mistake -> one line naming file, key path and line; exit code 2."""

import textwrap
from pathlib import Path

import pydantic
import pytest

from cosim.cli import main
from cosim.scenario.loader import load_built, parse
from cosim.scenario.schema import STANCE_MUSCLES, Scenario

GOOD = """\
name: t
leg: stance
simulation:
  step: 0.001
  stop_time: 0.5
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def cli_error(tmp_path, capsys, text, command="validate"):
    path = write(tmp_path, text)
    code = main([command, str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"cosim {command}: error: {path}:")
    return lines[0]


CASES = [
    # (mistake, yaml, expected line, expected fragment)
    ("unknown key", GOOD + "  algoritm: jacobi\n", 6, "simulation.algoritm: unknown key 'algoritm' (allowed: step,"),
    ("wrong type", GOOD.replace("0.5", "soon"), 5, "simulation.stop_time: 'soon'"),
    ("bad choice", GOOD + "  algorithm: jakobi\n", 6, "simulation.algorithm: 'jakobi' is not one of jacobi, gauss_seidel"),
    ("bad muscle", GOOD + "muscles: [e2, x9]\n", 6, "muscles[1]: 'x9' is not one of e1, f1, e2"),
    ("non-positive step", GOOD.replace("0.001", "0"), 4, "simulation.step: 0 must be > 0"),
    ("negative step", GOOD.replace("0.001", "-0.001"), 4, "simulation.step: -0.001 must be > 0"),
    ("step not dividing", GOOD.replace("0.001", "0.3"), 4, "simulation.step: 0.3 s does not divide"),
    ("event after stop", GOOD + "external_forces:\n  - force: [100, 0]\n    start: 0.7\n", 8,
     "external_forces[0].start: 0.7 s is outside the run [0.0, 0.5] s"),
    ("event end before start", GOOD + "external_forces:\n  - start: 0.3\n    end: 0.2\n", 8,
     "external_forces[0].end: 0.2 s must be after start"),
    ("missing name", "leg: stance\n", 1, "name: is required"),
    ("stance with steps", GOOD + "gait:\n  n_steps: 3\n", 7, "gait.n_steps: 3: a stance scenario has exactly 1 step"),
    ("bad extrapolation", GOOD + "  extrapolation: 3\n", 6, "simulation.extrapolation: 3 is not one of 0, 1, 2"),
    ("negative pretension", GOOD + "co_contraction: [-50, 0, 0, 0]\n", 6, "co_contraction: pretension -50.0 N: a muscle only pulls"),
    ("start time not zero", GOOD + "  start_time: 0.2\n", 6, "simulation.start_time: 0.2 s: the gait plan starts at t = 0"),
    ("adaptive step below time base", GOOD + "  adaptive:\n    max_step: 0.001\n", 7,
     "simulation.adaptive.max_step: 0.001 s must be at least twice simulation.step"),
    ("FMU parameter out of range", GOOD + "muscle:\n  B: -5\n", 7, "muscle.B: -5.0 N.s/m is outside Muscle.B's range [0.0, 10000.0] N.s/m"),
    ("unreachable hip", GOOD + "gait:\n  hip_height: 1.0\n", 7, "gait: stance leg: target (-0.0500, 1.0000) m is at 1.0012 m from the ankle"),
]


@pytest.mark.parametrize("name,text,line,fragment", CASES, ids=[c[0] for c in CASES])
def test_schema_mistakes(tmp_path, capsys, name, text, line, fragment):
    message = cli_error(tmp_path, capsys, text)
    assert f"s.yaml:{line}: " in message
    assert fragment in message


def test_unknown_output_variable(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, GOOD + "outputs:\n  - leg.hip_x\n  - drive_e2.voltage\n")
    assert "s.yaml:8: outputs[1]: 'drive_e2.voltage': component 'drive_e2' has no variable 'voltage'" in message


def test_unknown_output_component(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, GOOD + "outputs: [drive_e1.x]\n")  # e1 not simulated in stance
    assert "s.yaml:6: outputs[0]: 'drive_e1.x': no component 'drive_e1'" in message


def test_unknown_fmu_parameter(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, GOOD + "muscle:\n  K: 4000\n  stiffness: 3\n")
    assert "s.yaml:8: muscle.stiffness: 'stiffness' is not a parameter of Muscle (K [N/m]" in message


def test_unknown_motor_parameter(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, GOOD + "motor:\n  Vmax: 48\n")
    assert "s.yaml:7: motor.Vmax: 'Vmax' is not a parameter of MotorDrive" in message
    assert "V_max [V]" in message


def test_missing_explicit_fmu(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, GOOD + "fmus:\n  drive: nowhere/MotorDrive.fmu\n")
    assert "s.yaml:7: fmus.drive: FMU file" in message and "does not exist" in message


def test_yaml_syntax_error(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, "name: t\nsimulation: [a\n")
    assert "YAML syntax error" in message


def test_run_reports_scenario_errors_too(tmp_path, capsys):
    message = cli_error(tmp_path, capsys, GOOD + "  algorithm: jakobi\n", command="run")
    assert "is not one of jacobi, gauss_seidel" in message


def test_missing_scenario_file(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "none.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_defaults_are_the_papers():
    s = Scenario(name="x")
    assert s.used_muscles == STANCE_MUSCLES
    assert (s.gains_of("e2").Kp, s.gains_of("e2").Kd) == (50, 1)
    assert (s.gains_of("f4").Kp, s.gains_of("f4").Kd) == (5, 0.1)
    assert (s.gains_of("e5").Kp, s.gains_of("e5").Kd) == (60, 1)
    assert Scenario(name="w", leg="walking").used_muscles == ("e1", "f1", "e2", "f2", "e3", "f3", "e4", "f4", "e5")
    assert s.simulation.step == 1e-3 and s.distribution == "qp"


def test_shipped_scenarios_validate(capsys):
    root = Path(__file__).resolve().parents[2] / "scenarios"
    for name in ("stance", "stance_push", "walking_push", "co_contraction"):
        scenario, _, _ = load_built(root / f"{name}.yaml")
        assert scenario.name == name
        assert main(["validate", str(root / f"{name}.yaml")]) == 0


def test_parse_returns_frozen_model():
    scenario, _ = parse(GOOD)
    with pytest.raises(pydantic.ValidationError):
        scenario.name = "y"
