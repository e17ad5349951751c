"""The README's main job on a fresh copy of the repository: FMUs are built on demand and the
run writes its CSV and its summary."""

import json
import os
import subprocess
import sys

import pandas as pd
import pytest

from tests.conftest import ROOT


@pytest.mark.slow
def test_main_job_on_a_fresh_copy_builds_fmus_and_writes_results(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", "--depth", "1", f"file://{ROOT}", str(clone)], check=True)
    assert not list((clone / "fmus").glob("*.fmu"))
    env = {**os.environ, "PYTHONPATH": str(clone)}
    result = subprocess.run([sys.executable, "-m", "cosim", "run", "scenarios/stance_push.yaml", "-q"],
                            cwd=clone, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert {p.name for p in (clone / "fmus").glob("*.fmu")} >= {"MotorDrive.fmu", "Muscle.fmu"}
    csv = clone / "out" / "stance_push.csv"
    summary = json.loads((clone / "out" / "stance_push.csv.json").read_text())
    assert summary["status"] == "completed" and summary["real_time_factor"] > 0
    frame = pd.read_csv(csv, comment="#")
    assert frame["time"].iloc[-1] == pytest.approx(1.0) and len(frame) == 1001
