"""The README's main job on a fresh copy of the repository: FMUs are built on demand, the
first-run compile names the folder its kernels are cached in, and the run writes its CSV and
its summary."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from tests.conftest import ROOT


@pytest.mark.slow
def test_main_job_on_a_fresh_copy_builds_fmus_and_writes_results(tmp_path):
    clone = tmp_path / "clone"
    subprocess.run(["git", "clone", "--quiet", "--depth", "1", f"file://{ROOT}", str(clone)], check=True)
    assert not list((clone / "fmus").glob("*.fmu"))
    env = {**os.environ, "PYTHONPATH": str(clone)}
    env.pop("NUMBA_CACHE_DIR", None)
    result = subprocess.run([sys.executable, "-m", "cosim", "run", "scenarios/stance_push.yaml"],
                            cwd=clone, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    # the kernels of the clone's own leg package compile into the folder the message names
    named = re.search(r"^cosim run: compiling leg kernels \(first run only\) into (\S+)$", result.stderr, re.M)
    assert named, result.stderr
    cache = Path(named.group(1))
    assert cache.parent == clone / "cosim" / "leg" / "__pycache__" and cache.name.startswith("leg-kernels-")
    assert list(cache.rglob("*.nbi")), f"no numba cache index in {cache}"
    assert {p.name for p in (clone / "fmus").glob("*.fmu")} >= {"MotorDrive.fmu", "Muscle.fmu"}
    csv = clone / "out" / "stance_push.csv"
    summary = json.loads((clone / "out" / "stance_push.csv.json").read_text())
    assert summary["status"] == "completed" and summary["real_time_factor"] > 0
    frame = pd.read_csv(csv, comment="#")
    assert frame["time"].iloc[-1] == pytest.approx(1.0) and len(frame) == 1001
