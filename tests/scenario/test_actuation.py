"""The `actuation:` key: muscles, monoarticular, conventional (one JointDrive per joint)."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

from cosim.cli import main
from cosim.leg import forward_dynamics
from cosim.scenario.loader import parse
from cosim.scenario.system import JointDriveLeg
from cosim.sweep.metrics import METRICS, compute
from tests.conftest import ROOT
from tests.scenario.test_loader import GOOD, cli_error

ACTUATIONS = ("muscles", "monoarticular", "conventional")


def test_muscle_sets_of_each_actuation():
    used = {a: parse(GOOD + f"actuation: {a}\n")[0].used_muscles for a in ACTUATIONS}
    assert used == {"muscles": ("e2", "f2", "e4", "f4", "e5"), "monoarticular": ("e2", "f2", "e4", "f4"),
                    "conventional": ()}
    walking = parse(GOOD.replace("stance", "walking") + "actuation: monoarticular\n")[0]
    assert walking.used_muscles == ("e1", "f1", "e2", "f2", "e4", "f4")


@pytest.mark.parametrize("text, message", [
    ("actuation: conventional\nleg: walking\n", "actuation: conventional: one joint drive per driven joint is for leg: stance"),
    ("actuation: monoarticular\nmuscles: [e2, f2, e5]\n", "muscles: e5: not part of actuation monoarticular"),
    ("joint_drive: {k_gear: 10}\n", "joint_drive: joint drives exist only for actuation: conventional"),
    ("actuation: robot\n", "actuation: 'robot' is not one of muscles, monoarticular, conventional"),
])
def test_actuation_mistakes_are_one_line(tmp_path, capsys, text, message):
    assert message in cli_error(tmp_path, capsys, GOOD.replace("leg: stance\n", "") + text)


def test_a_joint_drive_torque_reaches_the_leg_dynamics_unchanged():
    """The conventional leg turns each drive's torque into its pair's force, which the
    simulator's tau = M f must give back: a step with constant drive torques equals the
    integral of the chain's forward dynamics under those torques (scipy, tight)."""
    scenario = parse(GOOD + "actuation: conventional\n")[0]
    leg = JointDriveLeg(scenario, {"K": 3000.0, "K3": 0.0, "K_tendon": 1e5}, k_gear=1000.0)
    ch = leg.simulator.chain
    joints = list(ch.joints)  # (ankle, knee)
    q0, qd0 = leg.simulator.observe()[0][0, :3][joints], leg.simulator.observe()[0][0, 3:6][joints]
    tau = np.array([3.0, -2.0])  # N m on (ankle, knee)
    leg.values[leg.index("tau_drive_ankle")], leg.values[leg.index("tau_drive_knee")] = tau
    h = 1e-3
    leg.step(0.0, h)
    q1 = leg.simulator.observe()[0][0, :3][joints]

    def rhs(_, y):
        return np.r_[y[2:], forward_dynamics(ch, y[:2], y[2:], tau)]
    exact = solve_ivp(rhs, (0, h), np.r_[q0, qd0], rtol=1e-12, atol=1e-14).y[:2, -1]
    assert q1 == pytest.approx(exact, abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("actuation", ACTUATIONS)
def test_the_three_actuations_run_the_same_push_and_match_their_references(tmp_path, actuation, capsys):
    scenario = ROOT / "scenarios" / "actuation" / f"stance_push_{actuation}.yaml"
    result = tmp_path / f"{actuation}.csv"
    assert main(["run", str(scenario), "-o", str(result), "-q"]) == 0
    reference = ROOT / "results" / "actuation" / f"stance_push_{actuation}.csv"
    assert main(["compare", str(result), str(reference), "--rtol", "1e-6"]) == 0, capsys.readouterr().out
    # the comparison table's 100 N row holds this run's metrics
    table = pd.read_csv(ROOT / "results" / "actuation" / "comparison.csv")
    row = table[(table["actuation"] == actuation) & (table["push_N"] == 100.0)].iloc[0]
    run = pd.read_csv(result, comment="#")
    v_max = json.loads((ROOT / "results" / "actuation" / f"stance_push_{actuation}.csv.json").read_text())[
        "scenario"]["motor"]["V_max"]
    for name, value in compute(run, 0.3, v_max).items():
        assert row[name] == pytest.approx(value, rel=1e-6, nan_ok=True), name
    assert set(METRICS) <= set(table.columns)
