"""End-to-end: cosim run / plot on the shipped scenarios, reproducibility, failure handling,
and physics sanity. The FMUs come from <repo>/fmus (built on demand)."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.scenario.loader import parse
from cosim.scenario.system import build, push_events
from cosim.engine import Ramp, SetValue
from tests.engine.terminating import terminating_fmu

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def test_push_events_follow_the_summed_force():
    s, _ = parse("name: p\nexternal_forces:\n  - {force: [10, 0], start: 0.2, end: 0.6, ramp: 0.1}\n"
                 "  - {force: [5, 2], start: 0.4}\n")
    events = [e for e in push_events(s) if e.variable == "leg.F_ext_x"]
    assert events[0] == Ramp(0.2, pytest.approx(0.3), "leg.F_ext_x", 10.0, 0.0)
    assert events[1] == SetValue(pytest.approx(0.3), "leg.F_ext_x", 10.0)
    assert events[2] == SetValue(0.4, "leg.F_ext_x", 15.0)
    assert events[3] == Ramp(0.6, pytest.approx(0.7), "leg.F_ext_x", pytest.approx(5.0), 15.0)
    assert events[4] == SetValue(pytest.approx(0.7), "leg.F_ext_x", pytest.approx(5.0))


def test_system_wiring_and_drive_start():
    s, _ = parse("name: w\n")
    built = build(s)
    names = [c.name for c in built.system.components]
    assert names == ["leg"] + [f"{k}_{m}" for m in ("e2", "f2", "e4", "f4", "e5") for k in ("drive", "muscle")]
    assert len(built.system.links) == 8 * 5
    assert [v for v in built.system.unconnected_inputs()] == ["leg.F_ext_x", "leg.F_ext_z"]
    drive = built.system.components[1]
    start = drive.start_values
    assert start["Kp"] == 5e4 and start["Kd"] == 1e3  # paper's 50 V/mm, 1 V.s/mm
    x0 = built.leg.initial_cable_positions()[0, 0]
    assert start["x_start"] == x0 and "motor.phi" not in start  # cable starts at x0, set by a parameter
    walking, _ = parse("name: w\nleg: walking\n")
    names = [c.name for c in build(walking).system.components]
    assert "drive_left_e1" in names and "muscle_right_e5" in names and len(names) == 1 + 36


def run(scenario: Path, csv: Path) -> int:
    return main(["run", "-q", str(scenario), "-o", str(csv)])


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    paths = {}
    for name in ("stance", "stance_push"):
        csv = out / f"{name}.csv"
        assert run(SCENARIOS / f"{name}.yaml", csv) == 0
        paths[name] = csv
    return paths


@pytest.mark.slow
def test_run_writes_csv_and_sidecar(results):
    csv = results["stance_push"]
    df = pd.read_csv(csv)
    assert len(df) == 1001 and df.time.iloc[-1] == 1.0
    meta = json.loads(csv.with_name(csv.name + ".json").read_text())
    assert meta["status"] == "completed"
    assert meta["scenario"]["name"] == "stance_push"
    assert len(meta["scenario_sha256"]) == 64
    assert set(meta["versions"]) >= {"cosim", "fmpy", "numpy", "scipy", "rumoca", "casadi"}
    assert meta["algorithm"] == "jacobi" and meta["step"] == 0.001
    assert meta["units"]["leg.tau_knee"] == "N.m" and meta["units"]["drive_e2.x"] == "m"
    assert set(meta["units"]) == set(df.columns)
    assert meta["wall_time_s"] > 0 and meta["real_time_factor"] > 0


@pytest.mark.slow
def test_same_scenario_twice_is_bit_identical(results, tmp_path):
    again = tmp_path / "again.csv"
    assert run(SCENARIOS / "stance_push.yaml", again) == 0
    assert again.read_bytes() == results["stance_push"].read_bytes()


@pytest.mark.slow
def test_one_thread_gives_the_same_results(results, tmp_path):
    one = tmp_path / "one.csv"
    assert main(["run", str(SCENARIOS / "stance_push.yaml"), "-o", str(one), "-q", "--one-thread"]) == 0
    assert one.read_bytes() == results["stance_push"].read_bytes()
    assert json.loads(one.with_name(one.name + ".json").read_text())["one_thread"] is True


@pytest.mark.slow
def test_physics(results):
    """Without a push the hip stays within 1 mm of its plan; the 100 N push moves it more
    (> 5 cm) but it stays within 0.2 m and is back within 5 mm by the end. T5 >= 0 always,
    zero (< 1e-9 N m) until the biarticular extensor is needed (not before 0.3 s), and the
    muscles deliver the asked torques within 5% of the peak once settled."""
    quiet, push = (pd.read_csv(results[n]) for n in ("stance", "stance_push"))

    def deviation(df):
        return np.hypot(df["leg.hip_x"] - df["leg.hip_x_planned"], df["leg.hip_z"] - df["leg.hip_z_planned"])

    assert deviation(quiet).max() < 1e-3
    assert 0.05 < deviation(push).max() < 0.2
    assert deviation(push).iloc[-1] < 5e-3
    for df in (quiet, push):
        assert (df["leg.T5"] >= 0).all()
    assert (quiet["leg.T5"][quiet.time < 0.3] < 1e-9).all() and quiet["leg.T5"].iloc[-1] > 0.1
    # (the stiff-spring push scenario has a 3 ms start-up transient, hence t > 0.05 s)
    assert (push["leg.T5"][(push.time > 0.05) & (push.time < 0.3)] < 1e-9).all() and push["leg.T5"][push.time > 0.3].max() > 1.0
    settled = quiet[quiet.time > 0.05]
    for j in ("knee", "ankle"):
        err = (settled[f"leg.tau_{j}"] - settled[f"leg.tau_{j}_muscles"]).abs().max()
        assert err < 0.05 * settled[f"leg.tau_{j}"].abs().max()


@pytest.mark.slow
def test_failing_fmu_keeps_partial_csv(tmp_path, capsys):
    scenario = tmp_path / "huge.yaml"  # 1e9 N: the drives fail at once (a NaN push no longer validates)
    scenario.write_text("name: huge\nexternal_forces:\n  - {force: [1e9, 0.0], start: 0.05, compensated: false}\n"
                        "simulation: {stop_time: 0.2}\n")
    csv = tmp_path / "huge.csv"
    assert run(scenario, csv) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("cosim run: error: component '") and "Traceback" not in err[0]
    text = csv.read_text().splitlines()
    assert text[-1].startswith("# run ended early at t=")
    assert len(pd.read_csv(csv, comment="#")) > 10
    meta = json.loads(csv.with_name(csv.name + ".json").read_text())
    assert meta["status"].startswith("ended early: ComponentError")


@pytest.mark.parametrize("version", [2, 3], ids=["fmi2", "fmi3"])
@pytest.mark.slow
def test_an_fmu_asking_to_terminate_ends_the_run_cleanly(fmu_dirs, tmp_path, capsys, version):
    """The Muscle FMU asks to terminate in the step that passes 0.05 s: the run ends at 0.05 s
    with exit 0, every row up to it kept, no end-early marker, the sidecar says who ended it."""
    fmu = terminating_fmu(fmu_dirs[version] / "Muscle.fmu", 0.05, tmp_path / "Muscle.fmu")
    scenario = tmp_path / "t.yaml"
    scenario.write_text(f"name: t\nsimulation: {{stop_time: 0.2}}\nfmus:\n  muscle: {fmu}\n")
    csv = tmp_path / "t.csv"
    assert run(scenario, csv) == 0
    assert "(terminated by muscle_e2 at t=0.05 s, 0.05 s simulated" in capsys.readouterr().out
    assert not csv.read_text().splitlines()[-1].startswith("#")
    times = pd.read_csv(csv)["time"].to_numpy()
    assert times[-1] == pytest.approx(0.05, abs=1e-12) and len(times) == 51
    meta = json.loads(csv.with_name(csv.name + ".json").read_text())
    assert meta["status"] == "terminated by muscle_e2 at t=0.05 s" and meta["end_time"] == pytest.approx(0.05)


@pytest.mark.slow
def test_walking_and_co_contraction_run(tmp_path):
    for name in ("walking_push", "co_contraction"):
        csv = tmp_path / f"{name}.csv"
        assert run(SCENARIOS / f"{name}.yaml", csv) == 0
        df = pd.read_csv(csv)
        dev = np.hypot(df["leg.hip_x"] - df["leg.hip_x_planned"], df["leg.hip_z"] - df["leg.hip_z_planned"])
        assert dev.max() < 0.03, name
