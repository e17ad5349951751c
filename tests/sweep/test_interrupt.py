"""Ctrl-C on `cosim sweep` with a real local Dask cluster: it stops within seconds, prints one
line (no Dask warnings, no traceback) and writes the summary of the runs that finished."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from cosim.scenario.run import sidecar_path
from tests.processes import popen

SWEEP = "base: ../base.yaml\naxes:\n  muscle.K: {start: 20000, stop: 40000, num: 12}\n"


@pytest.mark.slow
def test_ctrl_c_stops_a_sweep_promptly_and_quietly_with_its_summary(write_sweep, tmp_path):
    out = tmp_path / "out"
    # A terminal's Ctrl-C reaches the whole process group: the CLI and Dask's worker processes.
    process = popen([sys.executable, "-m", "cosim", "sweep", str(write_sweep(SWEEP)), "-o", str(out), "-q"],
                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((out / "runs").glob("*.csv.json")) and time.monotonic() < deadline:
        time.sleep(0.05)  # until a first run has completed
    assert process.poll() is None, "the sweep ended before it could be interrupted"
    os.killpg(process.pid, signal.SIGINT)
    interrupted = time.monotonic()
    _, stderr = process.communicate(timeout=60)
    stopping = time.monotonic() - interrupted
    assert process.returncode == 130, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("cosim sweep: error: interrupted after ") and f"{out / 'summary.csv'})" in lines[0]
    assert stopping < 8.0, f"{stopping:.1f} s to stop"
    summary = pd.read_csv(out / "summary.csv", keep_default_na=False)
    assert len(summary) == 12 and set(summary["status"]) <= {"completed", "not run"}
    done = summary[summary["status"] == "completed"]
    assert 1 <= len(done) < 12
    assert all(sidecar_path(out / "runs" / f"{run}.csv").exists() for run in done["run"])
    assert all(not (out / "runs" / f"{run}.csv").exists() for run in summary[summary["status"] == "not run"]["run"])
    assert (done["peak_muscle_force_N"].astype(float) > 0).all()
    leftovers = [p.name for p in (out / "runs").iterdir() if p.name.startswith(".") or p.name.endswith(".lock")]
    assert leftovers == []
