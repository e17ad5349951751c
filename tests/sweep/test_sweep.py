"""End-to-end sweeps on real Dask clusters (localhost, 2 worker processes) running real
co-simulations: one row per run with the right parameters, metrics equal to ones recomputed
here from each run's CSV, monotone physics, a failing run reported without losing the
others, and a re-run that reuses completed runs and redoes failed ones."""

import csv
import json
import math
import re
from pathlib import Path

import pandas as pd
import pytest
from distributed import LocalCluster

from cosim.cli import main
from cosim.sweep import METRICS, execute, load

PUSH_START = 0.05   # s, as in conftest.BASE
V_MAX = 48.0        # V, as in conftest.BASE

FORCES = [[50.0, 0.0], [100.0, 0.0], [200.0, 0.0], [1e9, 0.0]]   # 1e9 N: the drives fail at once
SWEEP = "base: ../base.yaml\naxes:\n  external_forces.0.force: [[50, 0], [100, 0], [200, 0], [1e9, 0]]\n"


def recomputed(csv_file: Path) -> dict[str, float]:
    """The metrics, from the CSV rows, written out longhand (not cosim.sweep.metrics)."""
    with open(csv_file, newline="") as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(r for r in f if not r.startswith("#"))]
    names = rows[0].keys()
    muscles = [n[len("muscle_"):-len(".f")] for n in names if n.startswith("muscle_") and n.endswith(".f")]
    drives = [n[len("drive_"):-len(".V")] for n in names if n.startswith("drive_") and n.endswith(".V")]
    assert sorted(muscles) == sorted(drives) == ["e2", "e4", "e5", "f2", "f4"]
    deviation = max(math.hypot(r["leg.hip_x"] - r["leg.hip_x_planned"], r["leg.hip_z"] - r["leg.hip_z_planned"])
                    for r in rows if r["time"] >= PUSH_START - 1e-12)
    force = max(r[f"muscle_{m}.f"] for r in rows for m in muscles)
    energy = slack = saturated = 0.0
    for a, b in zip(rows, rows[1:]):
        dt = b["time"] - a["time"]
        for d in drives:
            pa = max(a[f"drive_{d}.V"] * a[f"drive_{d}.i"], 0.0)
            pb = max(b[f"drive_{d}.V"] * b[f"drive_{d}.i"], 0.0)
            energy += (pa + pb) / 2 * dt
        if any(a[f"muscle_{m}.slack"] == 1.0 for m in muscles):
            slack += dt
        if any(abs(a[f"drive_{d}.V"]) >= V_MAX - 1e-6 or abs(a[f"drive_{d}.V"] - a[f"drive_{d}.V_demand"]) > 1e-6
               for d in drives):
            saturated += dt
    current = max(abs(r[f"drive_{d}.i"]) for r in rows for d in drives if r["time"] >= PUSH_START - 1e-12)
    square = sum((sum(a[f"drive_{d}.i"] ** 2 for d in drives) + sum(b[f"drive_{d}.i"] ** 2 for d in drives)) / 2
                 * (b["time"] - a["time"]) for a, b in zip(rows, rows[1:]))
    rms = math.sqrt(square / (rows[-1]["time"] - rows[0]["time"]))
    torque = max(abs(r[f"leg.tau_{j}_muscles"]) for r in rows for j in ("hip", "knee", "ankle"))
    after = [(r["time"], math.hypot(r["leg.hip_x"] - r["leg.hip_x_planned"], r["leg.hip_z"] - r["leg.hip_z_planned"]))
             for r in rows if r["time"] >= PUSH_START - 1e-12]
    recovery, recovery_20mm = 0.0, 0.0
    for k, (t, d) in enumerate(after):
        back = after[k + 1][0] - PUSH_START if k + 1 < len(after) else math.nan
        if d > 0.01:  # back within 10 (20) mm only after the last sample outside
            recovery = back
        if d > 0.02:
            recovery_20mm = back
    return {"peak_hip_deviation_m": deviation, "peak_muscle_force_N": force, "energy_J": energy,
            "slack_time_s": slack, "saturation_time_s": saturated, "recovery_time_s": recovery,
            "recovery_time_20mm_s": recovery_20mm,
            "peak_current_A": current, "rms_current_A": rms, "peak_joint_torque_Nm": torque}


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as c:
        yield c


@pytest.mark.slow
def test_push_sweep_on_a_local_cluster(write_sweep, tmp_path):
    plan = load(write_sweep(SWEEP), tmp_path / "out")
    result = execute(plan, progress=False)          # default: a new 2-worker LocalCluster

    table = result.table
    assert len(table) == 4 and result.ran == 4 and result.reused == 0
    assert [json.loads(v) for v in table["external_forces.0.force"][:3]] == FORCES[:3]
    assert list(table["status"]) == ["completed"] * 3 + ["failed"]
    assert list(table.columns) == ["run", "external_forces.0.force", "status", *METRICS, "reused", "error", "csv"]
    assert pd.read_csv(result.summary_csv).shape == (4, len(table.columns))

    done = table[table["status"] == "completed"]
    for _, row in done.iterrows():
        csv_file = Path(row["csv"])
        assert csv_file == plan.runs_dir / f"{row['run']}.csv"
        sidecar = json.loads(Path(f"{csv_file}.json").read_text())
        assert sidecar["status"] == "completed" and sidecar["scenario"]["external_forces"][0]["force"] == \
            json.loads(row["external_forces.0.force"])
        for name, value in recomputed(csv_file).items():
            assert row[name] == pytest.approx(value, rel=1e-9, abs=1e-12, nan_ok=True), name
        assert row["error"] == "" or pd.isna(row["error"])

    # A larger push moves the hip further from its plan, asks more muscle force and more energy.
    assert done["peak_hip_deviation_m"].is_monotonic_increasing and done["peak_hip_deviation_m"].nunique() == 3
    assert done["peak_muscle_force_N"].is_monotonic_increasing
    assert done["energy_J"].is_monotonic_increasing
    assert (done["peak_hip_deviation_m"] > 0).all() and (done["slack_time_s"] >= 0).all()


@pytest.mark.slow
def test_a_failing_run_is_reported_and_the_others_complete(write_sweep, tmp_path):
    plan = load(write_sweep(SWEEP), tmp_path / "out")
    result = execute(plan, progress=False)
    failed = result.table[result.table["status"] == "failed"]
    assert len(failed) == 1
    row = failed.iloc[0]
    assert json.loads(row["external_forces.0.force"]) == [1e9, 0.0]   # the 1e9 N push
    assert row["error"].startswith("ComponentError: component 'drive_")
    failed_at = re.search(r"failed in fmi2SetReal at t=(0\.05\d*)", row["error"])  # NaN refused at the set
    assert failed_at and "\n" not in row["error"], row["error"]
    assert all(math.isnan(row[m]) for m in METRICS)
    last = Path(row["csv"]).read_text().splitlines()[-1]  # the partial CSV kept, ended where the run failed
    assert last.startswith("# run ended early at t=") and float(last.split("t=")[1].split()[0]) == pytest.approx(
        float(failed_at.group(1)) - 0.001, abs=1.1e-3), last
    sidecar = json.loads((plan.runs_dir / f"{row['run']}.csv.json").read_text())
    assert sidecar["status"].startswith("ended early")
    assert (result.table["status"] == "completed").sum() == 3


def test_invalid_values_are_reported_serially(write_sweep, tmp_path):
    """A value the scenario rejects is an 'invalid' row; the valid run still runs (in process)."""
    plan = load(write_sweep("base: ../base.yaml\naxes:\n  muscle.K: [0, 30000]\n"
                            "  simulation.stop_time: [0.05]\n"), tmp_path / "out")
    result = execute(plan, serial=True, progress=False)
    table = result.table.set_index("muscle.K")
    assert table.loc[0, "status"] == "invalid" and "MuscleParameters" in table.loc[0, "error"]
    assert table.loc[30000, "status"] == "completed" and table.loc[30000, "energy_J"] > 0
    assert result.ran == 1 and not result.ok
    assert sorted(p.suffix for p in plan.runs_dir.iterdir()) == [".csv", ".json", ".yaml"]


def test_a_leg_sweep_takes_statistics_of_recorded_variables_too(write_sweep, tmp_path):
    plan = load(write_sweep("base: ../base.yaml\naxes:\n  simulation.stop_time: [0.05]\n"
                            "metrics: [energy_J, max:leg.hip_deviation, final:drive_e2.i]\n"), tmp_path / "out")
    row = execute(plan, serial=True, progress=False).table.iloc[0]
    run = pd.read_csv(row["csv"], comment="#")
    assert row["status"] == "completed" and run["time"].iloc[-1] == 0.05
    assert row["max:leg.hip_deviation"] == run["leg.hip_deviation"].max() > 0
    assert row["final:drive_e2.i"] == run["drive_e2.i"].iloc[-1]
    assert row["energy_J"] > 0


@pytest.mark.slow
def test_rerun_reuses_completed_runs_and_redoes_failed_ones(write_sweep, tmp_path, cluster, capsys):
    path = write_sweep(SWEEP + f"scheduler: {cluster.scheduler_address}\n")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "-o", str(out), "-q"]) == 1          # one run failed
    first = capsys.readouterr().out
    assert "4 runs (3 completed, 1 failed; 4 run now, 0 reused)" in first
    runs = out / "runs"
    stamps = {p.name: p.stat().st_mtime_ns for p in runs.iterdir()}
    summary = pd.read_csv(out / "summary.csv", keep_default_na=False)
    failed = summary.loc[summary["status"] == "failed", "run"].item()

    assert main(["sweep", str(path), "-o", str(out), "-q", "--scheduler", cluster.scheduler_address]) == 1
    second = capsys.readouterr().out
    assert "4 runs (3 completed, 1 failed; 1 run now, 3 reused)" in second
    again = {p.name: p.stat().st_mtime_ns for p in runs.iterdir()}
    for name, stamp in stamps.items():
        if name.startswith(failed):
            assert again[name] > stamp, name        # the failed run was redone
        else:
            assert again[name] == stamp, name       # completed runs untouched
    rerun = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert list(rerun["reused"]) == [True, True, True, False]
    metric_columns = list(METRICS)
    assert rerun[metric_columns][:3].equals(summary[metric_columns][:3])
