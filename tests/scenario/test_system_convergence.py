"""`cosim convergence` on a system scenario: no monolithic form, so the reference is the same
system co-simulated at a 16x finer step than the smallest requested. On a smooth system (the
drive pulling a pretensioned muscle, linear: neither the drive's limits nor the muscle's slack
are reached) held inputs (extrapolation 0) converge at first order, as non-iterative coupling
with zero-order hold does (the leg's own test in test_convergence.py)."""

import pandas as pd
import pytest

from cosim.cli import main
from cosim.scenario import systems
from cosim.scenario.convergence import REFERENCE_DIVISOR, study
from cosim.scenario.loader import load_built


def smooth_yaml(fmus) -> str:
    """The cable starts at 1 mm with the muscle stretched in equilibrium and is pulled 0.3 mm
    further (a 15 V demand, under the 24 V supply; the muscle stays taut). Linear: a 0.15 mm
    pull gives the same relative errors to 3 digits (measured)."""
    return (f"name: smooth\nsystem:\n  components:\n"
            f"    drive: {{fmu: {fmus / 'MotorDrive.fmu'}, parameters: {{x_start: 0.001, x_ref: 0.0013}}}}\n"
            f"    muscle: {{fmu: {fmus / 'Muscle.fmu'}, parameters: {{K: 10000}}}}\n"
            "  connections:\n    - [drive.x, muscle.x_motor]\n    - [drive.v, muscle.v_motor]\n"
            "    - [muscle.f_motor, drive.f_load]\n"
            "simulation: {step: 0.001, stop_time: 0.2}\n")


@pytest.fixture
def scenario_file(fmu_dirs, tmp_path):
    path = tmp_path / "smooth.yaml"
    path.write_text(smooth_yaml(fmu_dirs[2]))
    return path


@pytest.mark.slow
def test_held_inputs_converge_at_first_order_against_a_finer_cosimulation(scenario_file):
    scenario, built, _ = load_built(scenario_file)
    signals = ["drive.x", "drive.v", "muscle.f_motor"]       # every connected output
    table, reference = study(systems.absolute(scenario, scenario_file.parent), [0.004, 0.002, 0.001, 0.0005],
                             [("jacobi", 0)], signals=signals)
    assert reference.step == 0.0005 / REFERENCE_DIVISOR and list(reference.table.columns) == ["time", *signals]
    assert len(reference.table) == round(0.2 / reference.step) + 1
    assert (table["reference"] == "co-simulation, jacobi extrapolation 1, step 3.125e-05 s").all()
    errors = table["relative_error"].to_list()
    assert errors[0] > errors[1] > errors[2] > errors[3] > 0          # measured 0.23, 0.077, 0.038, 0.019
    # From 2 ms down the asymptotic order (from 4 to 2 ms: 1.6, the first step's transient):
    orders = table["observed_order"].to_list()[2:]
    assert all(0.8 < order < 1.3 for order in orders), table           # measured 1.02, 1.01


def test_the_command_writes_the_table_and_its_reference(scenario_file, tmp_path, capsys):
    out = tmp_path / "conv"
    assert main(["convergence", str(scenario_file), "--steps", "0.004,0.002", "--algorithms", "jacobi:0",
                 "--stop-time", "0.02", "--signals", "drive.x,muscle.f", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "reference: co-simulation, jacobi extrapolation 1, step 0.000125 s" in printed
    reference = pd.read_csv(out / "reference.csv")
    assert list(reference.columns) == ["time", "drive.x", "muscle.f"] and reference["time"].iloc[-1] == 0.02
    table = pd.read_csv(out / "convergence.csv")
    assert list(table["worst_signal"].unique()) in (["drive.x"], ["muscle.f"], ["drive.x", "muscle.f"])
    assert (out / "convergence.png").exists()


@pytest.mark.parametrize("arguments, message", [
    (["--signals", "drive.nope"], "--signals: 'drive.nope': component 'drive' has no variable 'nope'"),
    (["--steps", "0.003,0.002"], "--steps: the largest step 0.003 s is not a whole number of 0.002 s"),
])
def test_mistakes_are_one_line(scenario_file, tmp_path, capsys, arguments, message):
    assert main(["convergence", str(scenario_file), "-o", str(tmp_path / "conv"), *arguments]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "conv").exists()


def test_signals_are_for_system_scenarios(tmp_path, capsys):
    (tmp_path / "leg.yaml").write_text("name: leg\nsimulation: {stop_time: 0.01}\n")
    assert main(["convergence", str(tmp_path / "leg.yaml"), "--signals", "leg.hip_x"]) == 2
    assert "--signals is for system scenarios" in capsys.readouterr().err
