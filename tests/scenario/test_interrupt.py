"""Ctrl-C during `cosim run` keeps everything recorded so far and says the run ended early."""

import json
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from tests.conftest import ROOT


@pytest.mark.slow
def test_interrupted_run_keeps_partial_results(tmp_path):
    csv = tmp_path / "walk.csv"
    process = subprocess.Popen([sys.executable, "-m", "cosim", "run", str(ROOT / "scenarios" / "walking_push.yaml"),
                                "-o", str(csv), "-q"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (csv.exists() and csv.stat().st_size > 50_000) and time.monotonic() < deadline:
        time.sleep(0.05)  # until the run has written some rows
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130
    assert stderr.strip().splitlines()[-1] == f"cosim run: error: interrupted (partial results kept in {csv})"
    assert "Traceback" not in stderr
    lines = csv.read_text().splitlines()
    assert lines[-1].startswith("# run ended early at t=") and "KeyboardInterrupt" in lines[-1]
    frame = pd.read_csv(csv, comment="#")
    assert 10 < len(frame) < 2001 and frame["time"].is_monotonic_increasing
    assert json.loads(csv.with_name(csv.name + ".json").read_text())["status"].startswith("ended early: KeyboardInterrupt")
