"""The sweep file: expansion of axes into runs, and every mistake as one line with the file,
the key path and the line, exit code 2, before anything runs."""

from pathlib import Path

import pytest

from cosim.cli import main
from cosim.scenario.loader import ScenarioError
from cosim.sweep import load
from cosim.sweep.config import Range, parse_key

HEAD = "base: ../base.yaml\n"


def test_ranges_expand_to_linspace_and_steps():
    assert Range(start=1, stop=2, num=3).values() == [1.0, 1.5, 2.0]
    assert Range(start=0.1, stop=0.5, step=0.1).values() == [0.1, 0.2, 0.3, 0.4, 0.5]
    assert Range(start=0, stop=1, step=0.4).values() == [0.0, 0.4, 0.8]
    assert Range(start=0, stop=1).values() is None
    assert parse_key("external_forces.0.force") == parse_key("external_forces[0].force") == ("external_forces", 0, "force")
    assert parse_key('system.parameters["drive.V_max"]') == parse_key("system.parameters['drive.V_max']") == \
        ("system", "parameters", "drive.V_max")
    assert parse_key("a..b") is parse_key("a[0]b") is parse_key('a["b"') is None


def test_grid_is_every_combination_in_axis_order(write_sweep, tmp_path):
    plan = load(write_sweep(HEAD + "axes:\n  muscle.K: [20000, 30000]\n"
                            "  external_forces.0.start: {start: 0.02, stop: 0.06, step: 0.02}\n"))
    assert [r.params for r in plan.runs] == [
        {"muscle.K": k, "external_forces.0.start": t} for k in (20000, 30000) for t in (0.02, 0.04, 0.06)]
    assert all(r.status == "pending" for r in plan.runs)
    assert [r.scenario.muscle["K"] for r in plan.runs] == [20000] * 3 + [30000] * 3
    assert [r.scenario.external_forces[0].start for r in plan.runs] == [0.02, 0.04, 0.06] * 2
    assert len({r.id for r in plan.runs}) == 6                     # identity = the resolved scenario
    assert plan.output == (Path("out") / "sweeps" / "sweep").resolve()     # default: out/sweeps/<name>
    assert plan.name == "sweep"


def test_identity_is_the_resolved_scenario(write_sweep):
    # Writing a default value explicitly gives the same scenario, hence the same run id.
    a = load(write_sweep(HEAD + "axes:\n  control.kp: [400.0]\n", "a.yaml")).runs[0]
    b = load(write_sweep(HEAD + "axes:\n  muscle.K: [30000]\n", "b.yaml")).runs[0]
    c = load(write_sweep(HEAD + "axes:\n  muscle.K: [30001]\n", "c.yaml")).runs[0]
    assert a.id == b.id != c.id


def test_random_mode_draws_reproducibly_within_the_axes(write_sweep):
    text = HEAD + ("axes:\n  muscle.K: {start: 20000, stop: 40000}\n  motor.V_max: [36, 48]\n"
                   "mode: random\nsamples: 6\nseed: {seed}\n")
    one = load(write_sweep(text.replace("{seed}", "1"), "r1.yaml"))
    again = load(write_sweep(text.replace("{seed}", "1"), "r2.yaml"))
    other = load(write_sweep(text.replace("{seed}", "2"), "r3.yaml"))
    assert len(one.runs) == 6
    assert [r.params for r in one.runs] == [r.params for r in again.runs]
    assert [r.params for r in one.runs] != [r.params for r in other.runs]
    assert all(20000 <= r.params["muscle.K"] <= 40000 and r.params["motor.V_max"] in (36, 48) for r in one.runs)


def test_a_value_the_scenario_rejects_makes_only_that_run_invalid(write_sweep):
    plan = load(write_sweep(HEAD + "axes:\n  simulation.stop_time: [0.15, 0.1234]\n  muscle.K: [30000, 0]\n"))
    status = {(r.params["simulation.stop_time"], r.params["muscle.K"]): (r.status, r.error) for r in plan.runs}
    assert status[(0.15, 30000)] == ("pending", "")
    assert status[(0.1234, 30000)][0] == "invalid"
    assert "simulation.step" in status[(0.1234, 30000)][1] and "whole steps" in status[(0.1234, 30000)][1]
    assert status[(0.15, 0)][0] == "invalid" and "MuscleParameters" in status[(0.15, 0)][1]


MISTAKES = [
    # (sweep file text, line, key path and message fragments)
    (HEAD + "axis:\n  muscle.K: [1]\n", 2, "axis: unknown key 'axis' (allowed: name, description, base, axes"),
    (HEAD + "axes:\n  muscle.K: [1]\n  simulation.stop_tme: [0.1]\n", 4,
     "axes.simulation.stop_tme: 'stop_tme' is not a key of 'simulation' (allowed: step, start_time, stop_time"),
    (HEAD + "axes:\n  muscle.Kx: [1, 2]\n", 3, "axes.muscle.Kx: 'Kx' is not a parameter of Muscle"),
    (HEAD + "axes:\n  external_forces.3.force: [[1, 0]]\n", 3,
     "index 3 is out of range: 'external_forces' has 1 item(s)"),
    (HEAD + "axes:\n  gains.x7.Kp: [1]\n", 3, "'x7' is not a key of 'gains' (allowed: e1, f1"),
    (HEAD + "axes:\n  leg.x: [1]\n", 3, "'leg' is a single value: it has no key 'x'"),
    (HEAD + "axes:\n  muscle.K: 3000\n", 3, "axes.muscle.K: 3000: expected a list of values or {start, stop, num}"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2}\n", 3, "axes.muscle.K: a grid range needs num or step"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2, nun: 3}\n", 3,
     "axes.muscle.K.nun: unknown key 'nun' (allowed: start, stop, num, step)"),
    (HEAD + "axes:\n  muscle.K: [1]\nmode: random\n", 4, "mode: random needs samples: N"),
    (HEAD + "axes:\n  muscle.K: [1]\nmode: grd\n", 4, "mode: 'grd' is not one of grid, random"),
    (HEAD + "axes:\n  muscle.K: [1]\nmetrics: [energy_J, power]\n", 4, "metrics[1]: 'power' is not one of peak_hip"),
    (HEAD + "axes: {}\n", 2, "axes: "),
    ("base: ../nothere.yaml\naxes:\n  muscle.K: [1]\n", 1, "base: no such scenario file"),
    (HEAD + "axes:\n  muscle.K: [1\n", 4, "YAML syntax error"),
    # hostile and careless files (issue 10)
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2, step: 0}\n", 3,
     "axes.muscle.K.step: step 0.0 never goes from start 1.0 to stop 2.0"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2, step: -1}\n", 3, "step -1.0 never goes from start 1.0"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2, step: 1e-9}\n", 3, "axes.muscle.K: the grid has more than 10000 runs"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2, num: 1000000}\n", 3,
     "axes.muscle.K.num: 1000000 must be <= 10000"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2, num: 100}\n  control.kp: {start: 1, stop: 2, num: 101}\n", 4,
     "axes.control.kp: the grid has more than 10000 runs up to this axis (100 x 101)"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: 2}\nmode: random\nsamples: 1000000\n", 5,
     "samples: 1000000 must be <= 10000"),
    (HEAD + "axes:\n  muscle.K: {start: 1, stop: .inf, num: 3}\n", 3, "axes.muscle.K.stop: inf: input should be a finite"),
    (HEAD + "axes:\n  muscle.K: {start: true, stop: 2, num: 3}\n", 3, "axes.muscle.K.start: True: input should be a valid number"),
    (HEAD + "axes:\n  muscle.K: [1]\n  muscle.K: [2]\n", 4, "axes.muscle.K: key given twice (also on line 3)"),
    (HEAD + "name: ../../elsewhere\naxes:\n  muscle.K: [1]\n", 2, "name: '../../elsewhere': must be a plain file name"),
    ("base: ..\naxes:\n  muscle.K: [1]\n", 1, "base: "),
    (HEAD + "axes:\n  muscle.K: {start: 2, stop: 1}\nmode: random\nsamples: 2\n", 3,
     "axes.muscle.K.stop: 1.0 is below start 2.0: a random draw needs start <= stop"),
    (HEAD + "axes:\n  a: &a [x, x, x, x, x, x, x, x, x, x]\n  b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
     "  c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\n  d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
     "  e: [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\n", 7, "more than 20000 values once aliases are expanded"),
]


@pytest.mark.parametrize("text, line, message", MISTAKES, ids=[m[2].split(":")[0] for m in MISTAKES])
def test_mistakes_are_one_line_with_file_key_and_line(write_sweep, tmp_path, capsys, text, line, message):
    path = write_sweep(text)
    with pytest.raises(ScenarioError) as caught:
        load(path)
    assert str(caught.value).startswith(f"{path}:{line}: ")
    assert message in str(caught.value)
    assert main(["sweep", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"cosim sweep: error: {path}:{line}: ")
    assert not (tmp_path / "out").exists()          # nothing ran


def test_a_mistake_in_the_base_scenario_names_the_base_file(write_sweep, tmp_path):
    (tmp_path / "bad.yaml").write_text("name: b\nsimulation:\n  algorithm: jakobi\n", encoding="utf-8")
    path = write_sweep("base: ../bad.yaml\naxes:\n  muscle.K: [1]\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml:3: simulation\.algorithm: 'jakobi' is not one of"):
        load(path)


def test_a_scheduler_that_is_not_an_address_is_one_line(write_sweep, tmp_path, capsys):
    path = write_sweep(HEAD + "axes:\n  muscle.K: [30000]\n")
    assert main(["sweep", str(path), "-o", str(tmp_path / "out"), "-q", "--scheduler", "nonsense"]) == 2
    err = capsys.readouterr().err
    assert err == "cosim sweep: error: scheduler nonsense: missing port number in address 'nonsense'\n"


def test_command_line_overrides_change_the_base_scenario(write_sweep):
    from cosim.scenario.loader import Override

    plan = load(write_sweep(HEAD + "axes:\n  muscle.K: [20000, 30000]\n"),
                overrides=(Override.of("simulation.stop_time", "0.05", "--stop-time 0.05"),))
    assert [r.scenario.simulation.stop_time for r in plan.runs] == [0.05, 0.05]
    with pytest.raises(ScenarioError, match=r"^--set simulation.step=x: simulation.step: 'x'"):
        load(write_sweep(HEAD + "axes:\n  muscle.K: [20000]\n", "b.yaml"), overrides=(Override.parse("simulation.step=x"),))
