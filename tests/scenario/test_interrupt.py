"""Ctrl-C or SIGTERM during `cosim run` keeps everything recorded so far and says the run ended early."""

import json
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from tests.conftest import ROOT
from tests.processes import popen

SIGNALS = [  # (signal, exit code, what stderr says, the exception the CSV and the sidecar name)
    (signal.SIGINT, 130, "interrupted", "KeyboardInterrupt"),
    (signal.SIGTERM, 143, "terminated", "Terminated: SIGTERM"),
]


@pytest.mark.slow
@pytest.mark.parametrize("signum,code,said,cause", SIGNALS, ids=["SIGINT", "SIGTERM"])
def test_stopped_run_keeps_partial_results(tmp_path, signum, code, said, cause):
    csv = tmp_path / "walk.csv"
    process = popen([sys.executable, "-m", "cosim", "run", str(ROOT / "scenarios" / "walking_push.yaml"),
                     "-o", str(csv), "-q"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while sum(p.stat().st_size for p in tmp_path.glob(".walk.csv.*.csv.tmp")) < 50_000 and time.monotonic() < deadline:
        time.sleep(0.05)  # until the run has written some rows (into its temporary file)
    assert not csv.exists()  # the CSV appears only when the run ends, whole
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr
    assert stderr.strip().splitlines()[-1] == f"cosim run: error: {said} (partial results kept in {csv})"
    assert "Traceback" not in stderr
    lines = csv.read_text().splitlines()
    assert lines[-1].startswith("# run ended early at t=") and cause in lines[-1]
    frame = pd.read_csv(csv, comment="#")
    assert 10 < len(frame) < 2001 and frame["time"].is_monotonic_increasing
    assert json.loads(csv.with_name(csv.name + ".json").read_text())["status"].startswith(f"ended early: {cause}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.csv", "walk.csv.json"]  # no temporary or lock file left
