"""Where `cosim run` may write: bad -o paths are one line and exit 2 before anything runs, an
input is never overwritten, and concurrent writers of one output never garble it."""

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from cosim.cli import main
from tests.conftest import ROOT

SHORT = "name: short\nsimulation:\n  step: 0.001\n  stop_time: 0.01\n"


@pytest.fixture
def scenario(tmp_path) -> Path:
    path = tmp_path / "short.yaml"
    path.write_text(SHORT, encoding="utf-8")
    return path


def refused(capsys, scenario, output, fragment):
    before = {p: p.stat().st_mtime_ns for p in scenario.parent.rglob("*")}
    assert main(["run", str(scenario), "-o", str(output), "-q"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert fragment in err, err
    assert {p: p.stat().st_mtime_ns for p in scenario.parent.rglob("*")} == before  # nothing written


def test_bad_output_paths_are_one_line(tmp_path, capsys, scenario):
    (tmp_path / "file").write_text("x")
    refused(capsys, scenario, tmp_path, f"-o '{tmp_path}': is a folder; give a file name")
    with pytest.raises(SystemExit) as empty:  # argparse's usage line and error
        main(["run", str(scenario), "-o", "", "-q"])
    assert empty.value.code == 2 and capsys.readouterr().err.endswith("error: argument -o/--output: an empty path\n")
    refused(capsys, scenario, tmp_path / "file" / "x.csv", f"{tmp_path / 'file'} is a file, not a folder")
    refused(capsys, scenario, tmp_path / "file" / "deeper" / "x.csv", "is a file, not a folder")
    refused(capsys, scenario, "/proc/x.csv", "-o /proc/x.csv: cannot write in /proc:")
    refused(capsys, scenario, "/proc/cosim/x.csv", "cannot create the folder /proc/cosim:")


def test_immutable_folder_is_one_line(tmp_path, capsys, scenario):
    locked = tmp_path / "locked"
    locked.mkdir()
    if shutil.which("chattr") is None or subprocess.run(["chattr", "+i", str(locked)]).returncode:
        pytest.skip("no chattr +i on this file system")
    try:
        refused(capsys, scenario, locked / "x.csv", f"-o {locked / 'x.csv'}: cannot write in {locked}: Operation not permitted")
    finally:
        subprocess.run(["chattr", "-i", str(locked)], check=True)


def test_inputs_are_never_overwritten(tmp_path, capsys, scenario):
    refused(capsys, scenario, scenario, f"would overwrite the input {scenario}")
    fmu = ROOT / "fmus" / "Muscle.fmu"
    refused(capsys, scenario, fmu, f"would overwrite the input {fmu}")
    refused(capsys, scenario, ROOT / "fmus" / "x" / ".." / "MotorDrive.fmu", "would overwrite the input")
    own = tmp_path / "own.fmu"  # an explicit fmus: file, through its sidecar
    shutil.copy(ROOT / "fmus" / "MotorDrive.fmu", own)
    scenario.write_text(SHORT + f"fmus:\n  drive: {own}\n", encoding="utf-8")
    refused(capsys, scenario, own, f"-o {own}: would overwrite the input {own}")
    sidecar_named = tmp_path / "r.csv.json"  # a scenario the sidecar of -o r.csv would replace
    sidecar_named.write_text(SHORT, encoding="utf-8")
    refused(capsys, sidecar_named, tmp_path / "r.csv", f"would overwrite the input {sidecar_named}")


def test_bad_sweep_output_folders_are_one_line(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    sweep = ROOT / "scenarios" / "sweeps" / "stance_push.yaml"
    for output, fragment in ((tmp_path / "file", "cannot create " + str(tmp_path / "file" / "runs") + ": Not a directory"),
                             ("/proc/x", "output folder /proc/x: cannot create /proc/x/runs:")):
        assert main(["sweep", str(sweep), "-o", str(output), "-q"]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and fragment in err, err


def test_a_stale_lock_file_does_not_block(tmp_path, capsys, scenario):
    csv = tmp_path / "out" / "r.csv"
    csv.parent.mkdir()
    csv.with_name("r.csv.lock").write_text("")  # left by a killed run: nobody holds the lock
    assert main(["run", str(scenario), "-o", str(csv), "-q"]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in csv.parent.iterdir()) == ["r.csv", "r.csv.json"]


@pytest.mark.slow
def test_concurrent_writers_of_one_output(tmp_path):
    """A second run of the same output fails at once while the first is writing (held, for
    the test, with SIGSTOP while it holds the lock); the first then completes whole."""
    csv = tmp_path / "walk.csv"
    command = [sys.executable, "-m", "cosim", "run", str(ROOT / "scenarios" / "walking_push.yaml"), "-o", str(csv), "-q"]
    first = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".walk.csv.*.csv.tmp")) and time.monotonic() < deadline:
        time.sleep(0.01)
    first.send_signal(signal.SIGSTOP)
    try:
        second = subprocess.run(command, stderr=subprocess.PIPE, text=True, timeout=120)
    finally:
        first.send_signal(signal.SIGCONT)
    _, first_err = first.communicate(timeout=120)
    assert first.returncode == 0, first_err
    assert second.returncode == 2
    assert second.stderr.strip().splitlines() == [
        f"cosim run: error: {csv}: another cosim run is writing it (it holds {csv}.lock); "
        "wait for it or choose another -o"]
    frame = pd.read_csv(csv, comment="#")
    meta = json.loads(csv.with_name(csv.name + ".json").read_text())
    steps = round((meta["stop_time"] - meta["start_time"]) / meta["step"])
    assert len(frame) == steps + 1 and frame["time"].is_monotonic_increasing and not csv.read_text().count("#")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.csv", "walk.csv.json"]
