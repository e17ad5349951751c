"""Warnings for scenarios that run but cannot be trusted: a step coarse for the drives, a
parameter that leaves the system unable to act. The run still goes; the sidecar keeps them."""

import json
from pathlib import Path

import numpy as np
from fmpy import simulate_fmu

from cosim.cli import main
from cosim.scenario.numerics import drive_time_constant
from cosim.scenario.system import fmu_paths
from cosim.scenario.schema import Scenario

ROOT = Path(__file__).resolve().parents[2]
RE40 = {"motor.J": 1.42e-5, "motor.b": 5.21e-6, "motor.Ke": 0.0302, "motor.Kt": 0.0302, "motor.L": 8.23e-5,
        "motor.R": 0.299, "ratio": 26.0, "r_drum": 0.01, "Kp": 5e4, "Kd": 1e3}


def test_time_constant_is_the_slowest_eigenvalue_of_the_drive_equations():
    """Second method: the state-space matrix of (phi, w, i) under V = -Kp k phi - Kd k w."""
    p = RE40
    k = p["r_drum"] / p["ratio"]
    J, b, Ke, Kt, L, R = (p[f"motor.{n}"] for n in ("J", "b", "Ke", "Kt", "L", "R"))
    A = np.array([[0, 1, 0], [0, -b / J, Kt / J], [-p["Kp"] * k / L, -(Ke + p["Kd"] * k) / L, -R / L]])
    expected = 1 / min(abs(np.linalg.eigvals(A).real))
    assert abs(drive_time_constant(p) - expected) < 1e-9 * expected
    assert drive_time_constant({**p, "Kp": 0.0}) == float("inf")


def test_time_constant_is_what_the_drive_fmu_does():
    """Third: the MotorDrive FMU's cable settles on a small reference step (no saturation)
    with the error decaying as exp(-t / tau) once the fast pole has died out."""
    drive = fmu_paths(Scenario(name="x")).drive
    steps = np.array([(0.0, 1e-4, 0.0, 0.0)], dtype=[("time", float), ("x_ref", float), ("v_ref", float), ("f_load", float)])
    result = simulate_fmu(str(drive), stop_time=0.2, output_interval=1e-3, input=steps, output=["x"],
                          start_values={"solver.rtol": 1e-10, "solver.atol": 1e-10})
    late = (result["time"] > 0.02) & (result["time"] < 0.12)
    slope = np.polyfit(result["time"][late], np.log(1e-4 - result["x"][late]), 1)[0]
    assert abs(-1 / slope - drive_time_constant(RE40)) < 0.01 * drive_time_constant(RE40)


def warnings_of(capsys, tmp_path, text):
    path = tmp_path / "s.yaml"
    path.write_text(text, encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return path, err.strip().splitlines()


def test_coarse_step_and_disabled_drives_warn_and_still_run(tmp_path, capsys):
    path, lines = warnings_of(capsys, tmp_path, "name: t\nmotor: {V_max: 0}\ngains: {e2: {Kp: 0, Kd: 1}}\n"
                              "simulation: {step: 0.05, stop_time: 0.5}\n")
    assert lines == [
        f"cosim validate: warning: {path}:2: motor.V_max: 0 V: the drives can apply no voltage, so no muscle can pull",
        f"cosim validate: warning: {path}:3: gains.e2.Kp: 0: the drive of e2 has no position feedback, its cable "
        "does not follow the reference",
        f"cosim validate: warning: {path}:4: simulation.step: 0.05 s is coarse for the motor drives: the drive of e5 "
        "settles with a time constant of 17.6 ms, and a step above 1/4 of it (4.4 ms) misrepresents the coupling"]
    csv = tmp_path / "r.csv"
    assert main(["run", str(path), "-o", str(csv), "-q"]) == 0
    assert capsys.readouterr().err.count(f"cosim run: warning: {path}:") == 3  # and the run's health warnings
    sidecar = json.loads(csv.with_name("r.csv.json").read_text())
    assert sidecar["status"] == "completed"
    assert [w.split(": ", 2)[1] for w in sidecar["warnings"]] == ["motor.V_max", "gains.e2.Kp", "simulation.step"]


def test_threshold_follows_the_drive_parameters(tmp_path, capsys):
    # 4 ms is below a quarter of muscle 5's 17.6 ms; twice its Kp roughly halves its time constant
    assert warnings_of(capsys, tmp_path, "name: t\nsimulation: {step: 0.004}\n")[1] == []
    _, lines = warnings_of(capsys, tmp_path, "name: t\nsimulation: {step: 0.004}\ngains: {e5: {Kp: 120, Kd: 1}}\n")
    assert len(lines) == 1 and "simulation.step: 0.004 s is coarse for the motor drives: the drive of e5 settles " \
        "with a time constant of 8.65 ms" in lines[0]


def test_shipped_scenarios_draw_no_warning(capsys):
    for path in sorted((ROOT / "scenarios").glob("*.yaml")):
        assert main(["validate", str(path)]) == 0
        assert "warning" not in capsys.readouterr().err


def test_a_force_limit_the_plan_cannot_live_with_warns(tmp_path, capsys):
    """With a force limit of 1e-300 N the muscles deliver nothing: the whole asked torque is missing."""
    path, lines = warnings_of(capsys, tmp_path, "name: t\ncontrol: {force_limit: 1e-300}\n")
    assert len(lines) == 1 and lines[0].startswith(f"cosim validate: warning: {path}:2: control.force_limit: 1e-300 N: "
                                                   "the muscles cannot deliver the joint torques the plan asks")
    missing, asked = lines[0].split("(")[1].split(" N.m")[0].split(" of ")
    assert missing == asked
    assert warnings_of(capsys, tmp_path, "name: t\ncontrol: {force_limit: 50}\n")[1] == []
