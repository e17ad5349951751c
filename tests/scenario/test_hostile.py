"""Careless and hostile scenario files: each is one line on stderr naming the file (and the key
and line where there is one), exit code 2, no traceback, nothing silently accepted."""

import os
import time
from pathlib import Path

import pytest

from cosim.cli import main

GOOD = "name: t\nsimulation:\n  step: 0.001\n  stop_time: 0.5\n"


def one_line_error(capsys, path, command="validate") -> str:
    code = main([command, str(path)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) < 600, err
    assert lines[0].startswith(f"cosim {command}: error: {path}"), err
    return lines[0]


def write(tmp_path: Path, content: str | bytes) -> Path:
    path = tmp_path / "s.yaml"
    path.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
    return path


CASES = [
    # (case, file content, fragment of the one line)
    ("infinite stop time", GOOD.replace("0.5", ".inf"), "s.yaml:4: simulation.stop_time: inf: input should be a finite number"),
    ("overflowing number", GOOD.replace("0.5", "1e400"), "simulation.stop_time: inf: input should be a finite number"),
    ("minus infinity start", GOOD + "  start_time: -.inf\n", "simulation.start_time: -inf: input should be a finite"),
    ("NaN step", GOOD.replace("0.001", ".nan"), "simulation.step: nan: input should be a finite number"),
    ("absurdly small step", GOOD.replace("0.001", "1e-300"), "simulation.step: 1e-300 s makes 5e+299 steps"),
    ("too many steps", GOOD.replace("0.001", "1e-9"), "more than 1e+08"),
    ("bool as a number", GOOD.replace("0.5", "true"), "simulation.stop_time: True: input should be a valid number"),
    ("bool as an order", GOOD + "  extrapolation: true\n", "simulation.extrapolation: True: a bool is not a number"),
    ("number as a bool", GOOD + "external_forces:\n  - {start: 0.1, compensated: 1}\n", "compensated: 1"),
    ("string as a number", GOOD.replace("0.5", "'0.5'"), "simulation.stop_time: '0.5': input should be a valid number"),
    ("float as a count", GOOD + "  record_every: 2.5\n", "simulation.record_every: 2.5"),
    ("no muscles", GOOD + "muscles: []\n", "s.yaml:5: muscles: "),
    ("NaN push", GOOD + "external_forces:\n  - {force: [.nan, 0], start: 0.1}\n",
     "s.yaml:6: external_forces[0].force[0]: nan: input should be a finite number"),
    ("infinite FMU override", GOOD + "motor:\n  V_max: .inf\n", "s.yaml:6: motor.V_max: inf: input should be a finite"),
    ("NaN muscle override", GOOD + "muscle: {K: .nan}\n", "muscle.K: nan: input should be a finite number"),
    ("NaN pretension", GOOD + "co_contraction: [.nan, 0, 0, 0]\n", "co_contraction[0]: nan: input should be a finite"),
    ("drive gain under motor", GOOD + "motor: {Kp: 50}\n", "s.yaml:5: motor.Kp: the drive's PD gains are set per muscle under gains:"),
    ("duplicate key", GOOD + "  stop_time: 0.2\n",
     "s.yaml:5: simulation.stop_time: key given twice (also on line 4)"),
    ("stance past its plan", GOOD.replace("0.5", "1.5"),
     "s.yaml:4: simulation.stop_time: 1.5 s is past the end of the gait plan at 1 s (gait.n_steps 1 x gait.step_period 1 s)"),
    ("plan out of reach mid-run", "name: t\nleg: walking\nleg_parameters: {l1: 0.25, l2: 0.15}\ngait: {clearance: 0.33}\n"
     "simulation: {stop_time: 2.0}\n", "s.yaml:4: gait: swing leg: target (-0.0382, -0.0912) m is at 0.0988 m from the hip, "
     "outside the reach [0.1000, 0.4000] m at t = 0.195 s"),
    ("overflowing leg", GOOD + "leg_parameters: {l1: 1e300}\n", "s.yaml:5: leg_parameters.l1: 1e+300 must be <= 10"),
    ("gain beyond the drive", GOOD + "gains: {e2: {Kp: 1e300, Kd: 1}}\n",
     "s.yaml:5: gains.e2.Kp: 1e+303 V/m is outside MotorDrive.Kp's range [0.0, 10000000.0] V/m"),
    ("rate step beyond the plan", GOOD + "control: {rate_step: 1e300}\n", "control.rate_step: 1e+300 must be <= 0.01"),
    ("absolute name", GOOD.replace("name: t", "name: /tmp/evil"), "s.yaml:1: name: '/tmp/evil': must be a plain file name"),
    ("climbing name", GOOD.replace("name: t", "name: ../../x"), "name: '../../x': must be a plain file name"),
    ("empty name", GOOD.replace("name: t", "name: ''"), "name: '': must be a plain file name"),
    ("dot name", GOOD.replace("name: t", "name: .."), "name: '..': must be a plain file name"),
    ("separator in name", GOOD.replace("name: t", "name: a/b"), "name: 'a/b': must be a plain file name"),
    ("10,000-character name", GOOD.replace("name: t", "name: " + "n" * 10_000), "name: 'nnnnnnnn"),
    ("10,000-character key", GOOD + "? " + "k" * 10_000 + "\n: 1\n", "unknown key 'kkkkkk"),
    ("mapping as a key", GOOD + "? [a, b]\n: 1\n", "s.yaml:5: (top level): a key must be a plain name"),
    ("deep nesting", "name: t\nx: " + "[" * 5000 + "]" * 5000 + "\n", "s.yaml:2: nesting deeper than 32 levels"),
    ("recursive alias", "name: t\nx: &a [*a]\n", "s.yaml:2: alias *a refers to a mapping or list that contains it"),
    ("latin-1 bytes", "name: caf\xe9\n".encode("latin-1"), "s.yaml:1: not UTF-8 text (byte 0xe9)"),
    ("binary", bytes(range(256)) * 4, "s.yaml:1: a NUL byte: not a text file"),
    ("NUL byte", b"name: t\nleg: st\x00ance\n", "s.yaml:2: a NUL byte: not a text file"),
    ("oversized file", b"# " + b"x" * 300_000 + b"\nname: t\n", "larger than 256 KiB"),
]


@pytest.mark.parametrize("case,content,fragment", CASES, ids=[c[0] for c in CASES])
def test_one_line_for_every_hostile_file(tmp_path, capsys, case, content, fragment):
    assert fragment in one_line_error(capsys, write(tmp_path, content))


def test_alias_bomb_fails_fast_before_building_objects(tmp_path, capsys):
    lines = ["name: t", "a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
    path = write(tmp_path, "\n".join(lines) + "\n")
    assert path.stat().st_size < 600  # ten levels of ten: 1e9 values once expanded
    start = time.perf_counter()
    message = one_line_error(capsys, path)
    assert time.perf_counter() - start < 1.0
    assert "s.yaml:6: more than 20000 values once aliases are expanded" in message  # a4: 10^5


def test_folder_device_and_fifo_are_not_read(tmp_path, capsys):
    assert "is a folder, expected a YAML file" in one_line_error(capsys, tmp_path)
    assert "is not a regular file" in one_line_error(capsys, Path("/dev/zero"))
    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it for reading would wait for a writer for ever
    assert "is not a regular file" in one_line_error(capsys, fifo, command="run")


def test_a_folder_device_or_fifo_as_an_explicit_fmu(tmp_path, capsys):
    fifo = tmp_path / "fifo.fmu"
    os.mkfifo(fifo)
    for given in (tmp_path, "/dev/zero", fifo):
        path = write(tmp_path, GOOD + f"fmus:\n  drive: {given}\n")
        assert f"s.yaml:6: fmus.drive: FMU file '{given}' is a folder or a device, not an .fmu file" in \
            one_line_error(capsys, path)


def test_shipped_scenarios_still_validate(capsys):
    for path in sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.yaml")):
        assert main(["validate", str(path)]) == 0, capsys.readouterr().err
