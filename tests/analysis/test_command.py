"""`cosim capacity` and `cosim stiffness` end to end (no co-simulation run: a shipped
results CSV and a scenario's plan)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from pycapacity.algorithms import hspace_to_vertex, hyper_plane_shift_method

from cosim.cli import main

REPO = Path(__file__).resolve().parents[2]


def test_capacity_json_of_a_recorded_run_recomputes_with_pycapacity(tmp_path, capsys):
    out = tmp_path / "cap"
    assert main(["capacity", str(REPO / "results/stance_push.csv"), "--every", "250", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "muscles" in printed and "conventional" in printed
    doc = json.loads((out / "capacity.json").read_text())
    run = pd.read_csv(REPO / "results/stance_push.csv", comment="#").iloc[::250]
    assert len(doc["postures"]) == len(run)
    for entry, (_, row) in zip(doc["postures"], run.iterrows()):
        assert entry["time_s"] == row["time"]
        for joint in ("hip", "knee", "ankle"):
            assert entry["joint_angles_rad"][joint] == pytest.approx(row[f"leg.q_{joint}"], abs=1e-12)
        # hip position relative to the ankle on the ground: the CSV's hip (the foot is at x = 0)
        assert [entry["end_point_m"]["x"], entry["end_point_m"]["z"]] == pytest.approx(
            [row["leg.hip_x"], row["leg.hip_z"]], abs=1e-9)
        bounds = np.array(list(entry["muscle_force_bounds_N"].values()))
        A = np.linalg.inv(np.array(entry["jacobian_m_per_rad"])).T @ np.array(entry["moment_arms_m"])
        H, d = hyper_plane_shift_method(A, bounds[:, 0], bounds[:, 1])
        exact, _ = hspace_to_vertex(H, d)
        ours = np.array(entry["actuations"]["muscles"]["vertices_N"])
        assert entry["actuations"]["muscles"]["n_vertices"] == len(ours) == exact.shape[1] == 6
        assert np.abs(np.sort(ours, axis=0) - np.sort(exact.T, axis=0)).max() <= 1e-9 * np.abs(ours).max()
        assert entry["actuations"]["conventional"]["n_vertices"] == 4
    for name in ("capacity.csv", "stiffness.csv", "capacity.png", "capacity_time.png"):
        assert (out / name).stat().st_size > 0


def test_capacity_of_given_postures_and_a_wrong_posture(tmp_path, capsys):
    out = tmp_path / "cap"
    assert main(["capacity", str(REPO / "scenarios/stance.yaml"), "--posture=-0.5,0.8,1.2707963267948966",
                 "--posture=-0.2,0.4,1.3707963267948966", "-o", str(out)]) == 0
    table = pd.read_csv(out / "capacity.csv")
    assert list(table["vertices"]) == [6, 4, 4, 6, 4, 4]
    assert (out / "capacity_2.png").exists()
    capsys.readouterr()  # the analysis's output and progress lines
    assert main(["capacity", str(REPO / "scenarios/stance.yaml"), "--posture", "0,0,0", "-o", str(out)]) == 2  # an argument mistake
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--posture" in err[0] and "pi/2" in err[0]


def test_stiffness_sweep_command_writes_both_laws(tmp_path):
    out = tmp_path / "stiff"
    assert main(["stiffness", str(REPO / "scenarios/stance.yaml"), "--pretension", "10:100:4", "-o", str(out)]) == 0
    table = pd.read_csv(out / "co_contraction_stiffness.csv")
    linear = table[table["law"] == "linear"]
    progressive = table[table["law"] != "linear"]
    assert np.ptp(linear["k_major_N_per_m"]) <= 1e-9 * linear["k_major_N_per_m"].max()
    assert np.all(np.diff(progressive["k_major_N_per_m"]) > 0)
    assert (out / "co_contraction_stiffness.png").stat().st_size > 0
