"""Sweeps over a system scenario (any FMUs, `system:` key): axes are key paths into it, the
metrics STATISTIC:component.variable of its recorded variables. A grid sweep on a real local
Dask cluster against the same runs done directly with `cosim run` (metrics recomputed
longhand from their CSVs) and against the drive's closed-form steady state; every mistake
one line, exit code 2, before anything runs."""

import csv
import math
from pathlib import Path

import pandas as pd
import pytest
from fmpy import read_model_description

from cosim.cli import main
from cosim.scenario.loader import ScenarioError
from cosim.sweep import execute, load

METRICS = ["final:drive.x", "final:muscle.f", "max:muscle.f", "min:drive.x", "mean:drive.V", "rms:drive.i",
           "integral:drive.i"]


def system_yaml(fmus: Path, kp: float = 20000.0, k: float = 30000.0, x_ref: float = 0.004) -> str:
    """The drive pulls the muscle to 2 mm, then at 0.2 s to `x_ref`; 1 s: settled by then."""
    return (f"name: pull\nsystem:\n  components:\n"
            f"    drive: {{fmu: {fmus / 'MotorDrive.fmu'}, parameters: {{x_ref: 0.002, Kp: {kp}}}}}\n"
            f"    muscle: {{fmu: {fmus / 'Muscle.fmu'}, parameters: {{K: {k}}}}}\n"
            "  connections:\n    - [drive.x, muscle.x_motor]\n    - [drive.v, muscle.v_motor]\n"
            "    - [muscle.f_motor, drive.f_load]\n"
            f"events:\n  - {{time: 0.2, variable: drive.x_ref, value: {x_ref}}}\n"
            "simulation: {step: 0.001, stop_time: 1.0}\noutputs: [drive.x, drive.i, drive.V, muscle.f]\n")


SWEEP = """base: ../system.yaml
axes:
  system.components.drive.parameters.Kp: [20000, 50000]
  system.parameters["muscle.K"]: [10000]
  events[0].value: [0.003, 0.006]
metrics: [final:drive.x, final:muscle.f, max:muscle.f, min:drive.x, mean:drive.V, rms:drive.i, integral:drive.i]
"""


@pytest.fixture
def fmus(fmu_dirs):
    return fmu_dirs[2]


@pytest.fixture
def write(tmp_path, fmus):
    """write(sweep text) -> sweeps/sweep.yaml next to ../system.yaml."""
    (tmp_path / "system.yaml").write_text(system_yaml(fmus))
    (tmp_path / "sweeps").mkdir()

    def write_sweep(text: str) -> Path:
        (tmp_path / "sweeps" / "sweep.yaml").write_text(text)
        return tmp_path / "sweeps" / "sweep.yaml"

    return write_sweep


def longhand(csv_file: Path) -> dict[str, float]:
    """The metrics from the CSV rows, written out (not cosim.sweep.metrics)."""
    with open(csv_file, newline="") as f:
        rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(r for r in f if not r.startswith("#"))]
    span = rows[-1]["time"] - rows[0]["time"]

    def integral(name, power=1):
        return sum((a[name] ** power + b[name] ** power) / 2 * (b["time"] - a["time"]) for a, b in zip(rows, rows[1:]))

    return {"final:drive.x": rows[-1]["drive.x"], "final:muscle.f": rows[-1]["muscle.f"],
            "max:muscle.f": max(r["muscle.f"] for r in rows), "min:drive.x": min(r["drive.x"] for r in rows),
            "mean:drive.V": integral("drive.V") / span, "rms:drive.i": math.sqrt(integral("drive.i", 2) / span),
            "integral:drive.i": integral("drive.i")}


def steady_state(fmus: Path, kp: float, k: float, x_ref: float) -> tuple[float, float]:
    """(cable take-up x (m), muscle force f (N)) at rest: the PD drive's voltage Kp (x_ref - x)
    drives the stalled motor's current V / R, whose torque Kt i through the gear and drum
    (ratio, r_drum) holds the muscle's series springs K and K_tendon stretched by x."""
    def start(fmu, name):
        return float(next(v.start for v in read_model_description(str(fmus / fmu)).modelVariables if v.name == name))

    kt, r = start("MotorDrive.fmu", "motor.Kt"), start("MotorDrive.fmu", "motor.R")
    ratio, drum = start("MotorDrive.fmu", "ratio"), start("MotorDrive.fmu", "r_drum")
    springs = 1 / (1 / k + 1 / start("Muscle.fmu", "K_tendon"))
    gain = kt * kp / r                      # N m of motor torque per m of position error
    x = x_ref * gain / (gain + springs * drum / ratio)
    return x, springs * x


@pytest.mark.slow
def test_a_grid_sweep_over_a_system_equals_direct_runs_and_the_steady_state(write, fmus, tmp_path):
    plan = load(write(SWEEP), tmp_path / "out")
    result = execute(plan, progress=False)           # a new local cluster of 2 worker processes
    table = result.table
    assert result.ok and len(table) == 4 and result.ran == 4
    assert list(table.columns) == ["run", "system.components.drive.parameters.Kp", 'system.parameters["muscle.K"]',
                                   "events[0].value", "status", *METRICS, "reused", "error", "csv"]
    for _, row in table.iterrows():
        kp, k, x_ref = row["system.components.drive.parameters.Kp"], row['system.parameters["muscle.K"]'], \
            row["events[0].value"]
        direct = tmp_path / f"direct_{kp:g}_{x_ref:g}"
        direct.mkdir()
        (direct / "system.yaml").write_text(system_yaml(fmus, kp, k, x_ref))
        assert main(["run", str(direct / "system.yaml"), "-o", str(direct / "run.csv"), "-q"]) == 0
        ours, theirs = pd.read_csv(row["csv"], comment="#"), pd.read_csv(direct / "run.csv", comment="#")
        pd.testing.assert_frame_equal(ours, theirs, check_exact=True)      # the same run
        for name, value in longhand(direct / "run.csv").items():
            assert row[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
        x, f = steady_state(fmus, kp, k, x_ref)
        assert row["final:drive.x"] == pytest.approx(x, rel=1e-4) and row["final:muscle.f"] == pytest.approx(f, rel=1e-4)
        assert row["min:drive.x"] == 0.0 and row["max:muscle.f"] >= row["final:muscle.f"]
    # A stiffer position loop leaves less error against the spring's pull: x closer to x_ref.
    lag = table["events[0].value"] - table["final:drive.x"]
    stiff = table["system.components.drive.parameters.Kp"] == 50000
    assert (lag[stiff].to_numpy() < lag[~stiff].to_numpy()).all()


MISTAKES = [
    ("axes:\n  system.components.drive.parameters.Kpp: [1]\nmetrics: [max:muscle.f]\n", 3,
     "axes.system.components.drive.parameters.Kpp: component 'drive' has no variable 'Kpp'"),
    ('axes:\n  system.parameters["drive.Kpp"]: [1]\nmetrics: [max:muscle.f]\n', 3, "has no variable 'Kpp'"),
    ("axes:\n  system.components.nope.parameters.Kp: [1]\nmetrics: [max:muscle.f]\n", 3,
     "'nope' is not in 'system.components' of the base scenario (it has: drive, muscle)"),
    ("axes:\n  system.parametrs.x: [1]\nmetrics: [max:muscle.f]\n", 3, "'parametrs' is not a key of 'system'"),
    ("axes:\n  events[3].value: [1]\nmetrics: [max:muscle.f]\n", 3, "index 3 is out of range: 'events' has 1 item"),
    ('axes:\n  system.parameters["drive.Kp: [1]\nmetrics: [max:muscle.f]\n', 3, "is not a key path"),
    ("axes:\n  simulation.step: [0.001]\nmetrics: [max:muscle.f, maxx:muscle.f]\n", 4,
     "metrics[1]: 'maxx:muscle.f': unknown statistic 'maxx' (one of max, min, final, mean, rms, integral)"),
    ("axes:\n  simulation.step: [0.001]\nmetrics: [max:muscle.nope]\n", 4,
     "metrics[0]: 'max:muscle.nope': the base scenario does not record 'muscle.nope'"),
    ("axes:\n  simulation.step: [0.001]\nmetrics: [energy_J]\n", 4, "metrics[0]: 'energy_J' is a leg metric"),
    ("axes:\n  simulation.step: [0.001]\n", 1, "metrics: a system sweep names its metrics"),
]


@pytest.mark.parametrize("text, line, message", MISTAKES, ids=[m[2][:40] for m in MISTAKES])
def test_mistakes_are_one_line_with_file_key_and_line(write, tmp_path, capsys, text, line, message):
    path = write("base: ../system.yaml\n" + text)
    with pytest.raises(ScenarioError) as caught:
        load(path)
    assert str(caught.value).startswith(f"{path}:{line}: ") and message in str(caught.value), str(caught.value)
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"cosim sweep: error: {path}:{line}: ") and "Traceback" not in err
    assert not (tmp_path / "out").exists()          # nothing ran


def without_events(text: str) -> str:
    return text[:text.index("events:")] + text[text.index("simulation:"):]


@pytest.mark.parametrize("base", ["pull.ssp", "via.yaml"], ids=["package", "yaml-naming-package"])
def test_a_sweep_over_a_package_runs_as_the_system_it_was_exported_from(fmus, tmp_path, base):
    """A package has no events: the drive holds x_ref = 2 mm; axes over its parameters."""
    (tmp_path / "pull.yaml").write_text(without_events(system_yaml(fmus)))
    assert main(["export", str(tmp_path / "pull.yaml"), "-o", str(tmp_path / "pull.ssp")]) == 0
    (tmp_path / "via.yaml").write_text("name: via\nsystem: {ssp: pull.ssp}\nsimulation: {step: 0.001, stop_time: 1.0}\n")
    (tmp_path / "sweep.yaml").write_text(
        f'base: {base}\naxes:\n  system.parameters["drive.Kp"]: [20000, 50000]\n  system.parameters["muscle.K"]: [10000]\n'
        "metrics: [final:drive.x, final:muscle.f]\n")
    result = execute(load(tmp_path / "sweep.yaml", tmp_path / "out"), progress=False, serial=True)
    table = result.table
    assert len(table) == 2 and result.ok
    for _, row in table.iterrows():
        kp, k = row['system.parameters["drive.Kp"]'], row['system.parameters["muscle.K"]']
        (tmp_path / "direct.yaml").write_text(without_events(system_yaml(fmus, kp, k)))
        assert main(["run", str(tmp_path / "direct.yaml"), "-o", str(tmp_path / "direct.csv"), "-q"]) == 0
        ours, direct = pd.read_csv(row["csv"], comment="#"), pd.read_csv(tmp_path / "direct.csv", comment="#")
        pd.testing.assert_frame_equal(ours[direct.columns], direct, check_exact=True)  # the package records every output
        x, f = steady_state(fmus, kp, k, 0.002)
        assert row["final:drive.x"] == pytest.approx(x, rel=1e-4) and row["final:muscle.f"] == pytest.approx(f, rel=1e-4)


@pytest.mark.parametrize("axis, message", [
    ('system.parameters["drive.Kpp"]: [1]', 'axes.system.parameters["drive.Kpp"]: component \'drive\' has no variable'),
    ('system.parameters["nope.Kp"]: [1]', "no component 'nope' (components: drive, muscle)"),
])
def test_an_axis_the_package_does_not_have_is_one_line(fmus, tmp_path, capsys, axis, message):
    (tmp_path / "pull.yaml").write_text(without_events(system_yaml(fmus)))
    assert main(["export", str(tmp_path / "pull.yaml"), "-o", str(tmp_path / "pull.ssp")]) == 0
    (tmp_path / "sweep.yaml").write_text(f"base: pull.ssp\naxes:\n  {axis}\nmetrics: [max:muscle.f]\n")
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cosim sweep: error: {tmp_path / 'sweep.yaml'}:3: ") and message in err, err
    assert err.count("\n") == 1 and not (tmp_path / "out").exists()


def test_a_base_package_that_is_not_a_zip_is_one_line(tmp_path, capsys):
    (tmp_path / "bad.ssp").write_text("not a zip")
    (tmp_path / "sweep.yaml").write_text("base: bad.ssp\naxes:\n  simulation.step: [0.001]\nmetrics: [max:a.b]\n")
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == (f"cosim sweep: error: {tmp_path / 'sweep.yaml'}:1: base: "
                   f"'{tmp_path / 'bad.ssp'}' is not a usable SSP package: not a zip archive\n")


def test_overrides_of_a_base_package_are_refused(fmus, tmp_path, capsys):
    (tmp_path / "pull.yaml").write_text(without_events(system_yaml(fmus)))
    assert main(["export", str(tmp_path / "pull.yaml"), "-o", str(tmp_path / "pull.ssp")]) == 0
    (tmp_path / "sweep.yaml").write_text("base: pull.ssp\naxes:\n  simulation.step: [0.001]\nmetrics: [max:muscle.f]\n")
    assert main(["sweep", str(tmp_path / "sweep.yaml"), "--stop-time", "0.5", "-o", str(tmp_path / "out")]) == 2
    assert capsys.readouterr().err == ("cosim sweep: error: --stop-time 0.5: an SSP package (.ssp) runs as it is, "
                                       "without overrides\n")
