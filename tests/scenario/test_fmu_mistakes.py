"""Broken, wrong and hostile FMUs given to `cosim run`, `validate` and `info`: one line on stderr
naming the file and what is wrong, exit code 2, no traceback, nothing written, nothing loaded
from outside the FMU; a failed set-up names its cause, leaves the working directory and no
temporary folder behind. The FMUs are the project's own (session build) and variants of them."""

import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from cosim.cli import main


def _rezip(source: Path, target: Path, replace: dict[str, bytes | None]) -> Path:
    """A copy of the FMU ``source`` with members replaced (None: left out)."""
    with zipfile.ZipFile(source) as original, zipfile.ZipFile(target, "w") as copy:
        for name in original.namelist():
            data = replace.get(name, original.read(name))
            if data is not None:
                copy.writestr(name, data)
    return target


def _broken(kind: str, fmu: Path, folder: Path) -> Path:
    target = folder / f"{kind}.fmu"
    if kind == "truncated":
        target.write_bytes(fmu.read_bytes()[: fmu.stat().st_size // 2])
    elif kind == "empty":
        target.write_bytes(b"")
    elif kind == "results_csv":
        target = folder / "results.csv"
        target.write_text("time,leg.hip_x\n0.0,0.1\n")
    elif kind == "no_xml":
        _rezip(fmu, target, {"modelDescription.xml": None})
    elif kind == "broken_xml":
        _rezip(fmu, target, {"modelDescription.xml": b"<fmiModelDescription \xff\xfe fmiVersion="})
    return target


BROKEN = {"truncated": "not an FMU (not a zip archive, or a truncated one)",
          "empty": "not an FMU (an empty file)",
          "results_csv": "not an FMU (not a zip archive, or a truncated one)",
          "no_xml": "not an FMU (no modelDescription.xml in the archive)",
          "broken_xml": "broken modelDescription.xml"}


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith(f"cosim {command}: error: ")
    return err


@pytest.mark.parametrize("kind", BROKEN)
@pytest.mark.parametrize("command", ["run", "validate", "info"])
def test_a_broken_fmu_is_one_line_naming_file_and_fault(fmu_dirs, tmp_path, capsys, kind, command):
    fmu = _broken(kind, fmu_dirs[2] / "Muscle.fmu", tmp_path)
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: broken\nfmus:\n  muscle: {fmu}\n")
    out = tmp_path / "out"
    argv = {"run": ["run", "-q", str(scenario), "-o", str(out / "r.csv")],
            "validate": ["validate", str(scenario)], "info": ["info", str(fmu)]}[command]
    assert main(argv) == 2
    err = _one_line_error(capsys, command)
    where = "" if command == "info" else f"{scenario}:3: fmus.muscle: "
    assert f"{where}{fmu}: {BROKEN[kind]}" in err
    assert not out.exists()


DRIVE_NEEDS = ("missing parameter Kp, parameter Kd, parameter x_start, parameter V_max, parameter ratio, "
               "parameter r_drum, parameter motor.J, parameter motor.b, parameter motor.Ke, parameter motor.Kt, "
               "parameter motor.L, parameter motor.R")


@pytest.mark.parametrize("key, given, needs", [
    ("muscle", "MotorDrive", "missing parameter K, parameter K3, parameter K_tendon"),
    ("drive", "Muscle", DRIVE_NEEDS),
    ("drive", "DCMotor", DRIVE_NEEDS),  # its J, b, ... are not the drive's motor.J, motor.b, ...
])
def test_a_valid_fmu_of_another_model_is_named_at_its_key(fmu_dirs, tmp_path, capsys, key, given, needs):
    fmu = fmu_dirs[2] / f"{given}.fmu"
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: wrong\nfmus:\n  {key}: {fmu}\n")
    assert main(["validate", str(scenario)]) == 2
    err = _one_line_error(capsys, "validate")
    model = {"drive": "MotorDrive", "muscle": "Muscle"}[key]
    assert f"{scenario}:3: fmus.{key}: {fmu} is not a {model} FMU: {needs}" in err


def test_a_failed_library_load_names_the_cause_and_leaves_no_trace(fmu_dirs, tmp_path, capsys, monkeypatch):
    """A shared library that cannot be loaded: the cause on one line, no claim of partial
    results that do not exist, the working directory unchanged (a relative -o still works),
    no extraction folder left behind."""
    fmu = _rezip(fmu_dirs[2] / "Muscle.fmu", tmp_path / "garbage_library.fmu",
                 {"binaries/linux64/Muscle.so": b"not a shared library"})
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: unloadable\nsimulation: {{stop_time: 0.01}}\nfmus:\n  muscle: {fmu}\n")
    work, scratch = tmp_path / "work", tmp_path / "scratch"
    work.mkdir()
    scratch.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    assert main(["run", "-q", str(scenario), "-o", "r.csv"]) == 1
    err = _one_line_error(capsys, "run")
    assert "failed in instantiate" in err and "Muscle.so" in err and "file too short" in err
    assert "partial results" not in err and "nothing recorded; the run is described in r.csv.json" in err
    assert Path.cwd() == work and (work / "r.csv.json").is_file() and not (work / "r.csv").exists()
    assert list(scratch.iterdir()) == []


def test_a_model_identifier_naming_a_library_outside_the_fmu_is_refused(fmu_dirs, tmp_path, capsys):
    """modelIdentifier="../../.../evil" would make the loader open evil.so outside the FMU and
    run its constructor; the FMU is refused before anything is loaded."""
    marker = tmp_path / "loaded.marker"
    source = tmp_path / "evil.c"
    source.write_text('#include <stdio.h>\n__attribute__((constructor)) static void planted(void) '
                      f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    evil = tmp_path / "evil.so"
    subprocess.run(["gcc", "-shared", "-fPIC", str(source), "-o", str(evil)], check=True)
    climb = "../" * 32 + str(evil.with_suffix(""))[1:]  # from <extraction>/binaries/linux64 to evil
    original = fmu_dirs[2] / "Muscle.fmu"
    with zipfile.ZipFile(original) as archive:
        description = archive.read("modelDescription.xml").decode()
    assert 'modelIdentifier="Muscle"' in description
    fmu = _rezip(original, tmp_path / "hostile.fmu", {"modelDescription.xml": description.replace(
        'modelIdentifier="Muscle"', f'modelIdentifier="{climb}"').encode()})
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: hostile\nsimulation: {{stop_time: 0.01}}\nfmus:\n  muscle: {fmu}\n")
    for argv in (["run", "-q", str(scenario), "-o", str(tmp_path / "r.csv")], ["info", str(fmu)]):
        assert main(argv) == 2
        err = _one_line_error(capsys, argv[0])
        assert f"{fmu}: modelIdentifier '{climb}' is not a plain C identifier" in err
    assert not marker.exists()
    # the planted library does what the test says when it is loaded
    import ctypes
    ctypes.CDLL(str(evil))
    assert marker.exists()


def test_an_fmu_without_a_binary_for_this_platform_is_named(fmu_dirs, tmp_path, capsys):
    fmu = _rezip(fmu_dirs[2] / "Muscle.fmu", tmp_path / "sources_only.fmu", {"binaries/linux64/Muscle.so": None})
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: no_binary\nfmus:\n  muscle: {fmu}\n")
    assert main(["validate", str(scenario)]) == 2
    err = _one_line_error(capsys, "validate")
    assert f"{scenario}:3: fmus.muscle: {fmu}: no binary for this platform (binaries/linux64/Muscle.so)" in err


@pytest.mark.parametrize("version", [2, 3])
def test_an_fmu_that_fails_fatally_is_not_called_again(test_fmus, tmp_path, version):
    """After a Fatal status the standard allows no call of the FMU; the test FMU aborts the
    process if it is terminated or freed after one, so the run must end with its one line."""
    scenario = tmp_path / "fatal.yaml"
    scenario.write_text(f"name: fatal\nsystem:\n  components:\n    broken: {{fmu: {test_fmus[version] / 'fatal.fmu'}}}\n"
                        "simulation: {step: 0.001, stop_time: 0.01}\n")
    run = subprocess.run([sys.executable, "-m", "cosim", "run", str(scenario), "-o", str(tmp_path / "out.csv")],
                         capture_output=True, text=True, cwd=tmp_path)
    lines = run.stderr.strip().splitlines()
    assert run.returncode == 1, run.stderr
    assert len(lines) == 1 and "broken" in lines[0] and "EnterInitializationMode" in lines[0] and "Fatal" in lines[0]
    assert "the model's memory is corrupted" in lines[0]
