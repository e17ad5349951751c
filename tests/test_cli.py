"""The command line's conventions: --set and its short forms validated exactly like the YAML,
global options before or after any sub-command, the documented exit codes, an example in
every sub-command's help, convergence's default extrapolation, progress lines off a terminal."""

import argparse
import io
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from cosim import cli, progress
from cosim.cli import CommandParser, convergence_runs, main
from cosim.scenario.loader import Override, ScenarioError, parse, set_key, parse_key

ROOT = Path(__file__).resolve().parents[1]
STANCE = ROOT / "scenarios" / "stance_push.yaml"


def yaml_error(key: str, value: str) -> str:
    """The message of the same change written into the YAML file (after 'file:line: ')."""
    data = yaml.safe_load(STANCE.read_text())
    set_key(data, parse_key(key), yaml.safe_load(value))
    with pytest.raises(ScenarioError) as raised:
        parse(yaml.safe_dump(data, sort_keys=False), "edited.yaml")
    return str(raised.value).split(": ", 1)[1]


@pytest.mark.parametrize("key, value", [
    ("simulation.step", "abc"),                 # type
    ("simulation.algorithm", "jakobi"),         # choices
    ("simulation.stop_time", "-1"),             # bound
    ("simulation.step", "0.0007"),              # semantic: does not divide the run
    ("gains.e2", "{Kp: 40, Kd: -1}"),           # nested flow mapping
    ("muscles", "[e2, x9]"),                    # list items
    ("external_forces.0.start", "5"),           # outside the run
    ("control", "{kp: 1, gain: 2}"),            # unknown key inside a mapping
])
def test_set_is_validated_exactly_like_the_yaml(key, value):
    text = f"{key}={value}"
    with pytest.raises(ScenarioError) as raised:
        parse(STANCE.read_text(), STANCE, (Override.parse(text),))
    message = str(raised.value)
    assert message.startswith(f"--set {text}: ")
    assert message.removeprefix(f"--set {text}: ") == yaml_error(key, value)


def test_overrides_give_the_scenario_of_the_edited_yaml():
    overrides = (Override.of("simulation.stop_time", "0.5", "--stop-time 0.5"), Override.of("simulation.step", "2e-3", "--step 2e-3"),
                 Override(("outputs",), ["leg.hip_x"], "--outputs leg.hip_x"), Override.parse("muscle.K=3000"),
                 Override.parse("external_forces.0.force=[50, 0]"))
    overridden, _ = parse(STANCE.read_text(), STANCE, overrides)
    data = yaml.safe_load(STANCE.read_text())
    for override in overrides:
        set_key(data, override.path, override.value)
    edited, _ = parse(yaml.safe_dump(data), "edited.yaml")
    assert overridden == edited
    assert overridden.simulation.stop_time == 0.5 and overridden.muscle["K"] == 3000.0


@pytest.mark.parametrize("text, message", [
    ("simulation", "expected KEY.PATH=VALUE"),
    ("simulation.stepp=1", "'stepp' is not a key of 'simulation' (allowed: step,"),
    ("external_forces.3.start=0.1", "index 3 is out of range"),
    ("simulation.step=[1", "not a YAML value"),
])
def test_set_key_mistakes_are_one_line_naming_the_option(text, message):
    with pytest.raises(ScenarioError, match=r"^--set .*" + message.replace("(", r"\(").replace("[", r"\[")):
        parse(STANCE.read_text(), STANCE, (Override.parse(text),))


@pytest.mark.parametrize("text, message", [
    ("motor=5", "'motor' is a mapping of names to values, not a single value: set one, --set motor.NAME=VALUE "
                "(a name with dots quoted: --set 'motor[\"NAME.WITH.DOTS\"]=VALUE')"),
    ("simulation=3", "'simulation' is a mapping of keys (step, start_time, stop_time, algorithm, extrapolation, "
                     "iterations, record_every, adaptive), not a single value: set one of them, e.g. --set simulation.step=VALUE"),
    ("gains.e2=5", "'gains.e2' is a mapping of keys (Kp, Kd), not a single value: set one of them, e.g. --set gains.e2.Kp=VALUE"),
    ("simulation.step.a=1", "'simulation.step' is a single value: it has no key 'a'"),
    ("muscle.K.x=1", "'muscle.K' is a single value: it has no key 'x' (a key with dots in its name is quoted: "
                     "'muscle[\"K.x\"]')"),
])
def test_set_on_a_single_value_says_what_is_wrong(text, message, capsys):
    assert main(["validate", str(STANCE), "--set", text]) == cli.EXIT_USAGE
    assert capsys.readouterr().err == f"cosim validate: error: --set {text}: {message}\n"


def test_the_quoted_key_the_message_shows_sets_a_parameter_with_dots(capsys):
    assert main(["validate", str(STANCE), "--set", "motor.solver.rtol=1e-8"]) == cli.EXIT_USAGE
    quoted = capsys.readouterr().err.rstrip().split("quoted: ")[1].strip("')")
    assert quoted == 'motor["solver.rtol"]'
    assert main(["validate", str(STANCE), "--set", f"{quoted}=1e-8"]) == cli.EXIT_OK  # MotorDrive's solver.rtol
    scenario, _ = parse(STANCE.read_text(), STANCE, (Override.parse(f"{quoted}=1e-8"),))
    assert scenario.motor == {"V_max": 48, "solver.rtol": 1e-8}


def test_exit_codes(tmp_path, capsys):
    assert main(["validate", str(STANCE)]) == cli.EXIT_OK
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nsimulation: {algorithm: jakobi}\n")
    assert main(["validate", str(bad)]) == cli.EXIT_USAGE
    assert main(["validate", str(STANCE), "--set", "simulation.step=abc"]) == cli.EXIT_USAGE
    with pytest.raises(SystemExit) as raised:  # argparse's own mistakes
        main(["run"])
    assert raised.value.code == cli.EXIT_USAGE
    reference, shifted, garbage = tmp_path / "ref.csv", tmp_path / "shifted.csv", tmp_path / "garbage.csv"
    reference.write_text("time,a.x\n0.0,0.0\n1.0,1.0\n")
    shifted.write_text("time,a.x\n0.0,0.5\n1.0,1.5\n")
    garbage.write_bytes(b"\xff\xfe\x00not a csv\n\x00\x00")
    assert main(["compare", str(reference), str(reference)]) == cli.EXIT_OK
    assert main(["compare", str(shifted), str(reference)]) == cli.EXIT_FAILED
    assert main(["compare", str(garbage), str(reference)]) == cli.EXIT_USAGE
    assert main(["compare", str(tmp_path / "none.csv"), str(reference)]) == cli.EXIT_USAGE
    assert main(["info", str(reference)]) == cli.EXIT_USAGE  # not an FMU
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if "error" in line]  # the rest is argparse's usage
    assert "Traceback" not in err and len(errors) == 6 and all(line.startswith("cosim ") for line in errors)


def test_a_reader_that_leaves_the_pipe_stops_the_command_quietly():
    """`cosim validate SCENARIO | head -0`: the reader closes the pipe before cosim writes its
    line; cosim stops with 141 (128 + SIGPIPE, as a shell reports it), nothing on stderr."""
    process = subprocess.Popen([sys.executable, "-m", "cosim", "validate", str(STANCE)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE)
    process.stdout.close()  # the reader leaves before cosim writes
    _, err = process.communicate(timeout=60)
    assert process.returncode == cli.EXIT_BROKEN_PIPE and err == b""


def test_an_internal_error_is_one_line_asking_to_report_it(monkeypatch, capsys):
    def broken(args):  # stands for a bug: an exception cosim does not expect
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(cli, "_info", broken)
    assert main(["info", "x.fmu"]) == cli.EXIT_INTERNAL
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error: ZeroDivisionError" in err and "please report it" in err
    assert main(["info", "x.fmu", "--debug"]) == cli.EXIT_INTERNAL
    assert "Traceback" in capsys.readouterr().err


def test_global_options_go_before_or_after_the_sub_command(capsys):
    for argv in (["--debug", "-q", "validate", str(STANCE)], ["validate", str(STANCE), "--debug", "-q"],
                 ["-q", "validate", "--debug", str(STANCE)]):
        args = cli._parser().parse_args(argv)
        assert args.debug and args.quiet and args.verbose == 0
    assert not cli._parser().parse_args(["validate", str(STANCE)]).debug
    # a sub-command added later takes them without code of its own
    parser = argparse.ArgumentParser()
    cli._global_options(parser, top=True)
    parser.add_subparsers(dest="command", parser_class=CommandParser).add_parser("report").add_argument("csv")
    args = parser.parse_args(["report", "x.csv", "-v", "--fmu-dir", "/tmp/f"])
    assert args.verbose == 1 and args.fmu_dir == Path("/tmp/f") and not args.debug
    with pytest.raises(SystemExit) as raised:
        main(["--version"])
    assert raised.value.code == 0 and capsys.readouterr().out.strip() == f"cosim {cli.__version__}"


def test_every_sub_command_shows_an_example():
    parser = cli._parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
    assert len(commands) >= 9
    for name, command in commands.items():
        assert f"examples:\n  cosim {name}" in command.format_help(), name


def test_convergence_defaults_to_the_scenarios_extrapolation():
    assert convergence_runs("jacobi,gauss_seidel:0,jacobi:2", 1) == [("jacobi", 1), ("gauss_seidel", 0), ("jacobi", 2)]
    assert convergence_runs("jacobi", 0) == [("jacobi", 0)]
    for wrong in ("jakobi", "jacobi:3", "jacobi:x"):
        with pytest.raises(cli.UserError, match="--algorithms"):
            convergence_runs(wrong, 1)


def test_progress_off_a_terminal_is_a_line_every_few_seconds(monkeypatch):
    stream = io.StringIO()
    monkeypatch.setattr("sys.stderr", stream)
    with progress.bar(4, "job", "step") as bar:  # not a terminal: lines, not a bar
        assert isinstance(bar, progress.Lines)
        bar.update(2)
    assert stream.getvalue() == ""  # shorter than a line's interval: silent
    lines = progress.Lines(4, "job", "step", interval=0.0)
    lines.update(1)
    lines.update(3)
    lines.close()
    assert stream.getvalue().splitlines() == ["job: 1/4 step (25 %), 0 s", "job: 4/4 step (100 %), 0 s"]


def test_a_command_off_a_terminal_prints_progress_lines_and_none_with_q(monkeypatch, tmp_path, capsys):
    """`cosim capacity` (a stance plan of 5 postures, 2 figures) with a line every update."""
    monkeypatch.setattr(progress, "LINE_INTERVAL", 0.0)
    argv = ["capacity", str(ROOT / "scenarios" / "stance.yaml"), "--every", "250", "-o", str(tmp_path / "cap")]
    assert main(argv) == 0
    lines = capsys.readouterr().err.splitlines()
    expected = [f"capacity: {n}/5 posture ({20 * n} %)" for n in range(1, 6)] + [
        "capacity: 1/2 figure (50 %)", "capacity: 2/2 figure (100 %)"]
    assert [re.sub(r", \d+ s$", "", line) for line in lines] == expected
    assert all(re.search(r", \d+ s$", line) for line in lines)
    assert main([*argv, "-q"]) == 0
    assert capsys.readouterr().err == ""


def test_the_command_line_loads_matplotlib_only_to_draw():
    """Building the parser and a run's options import no plotting (about 1-2 s of start-up)."""
    code = ("import sys; from cosim import cli; cli._parser().parse_args(['run', 'x.yaml']); "
            "print('matplotlib' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


@pytest.mark.parametrize("argv", [
    ["plot", "results/stance.csv"], ["capacity", "scenarios/stance.yaml"], ["stiffness", "scenarios/stance.yaml"],
    ["convergence", "scenarios/stance.yaml"], ["side-by-side", "scenarios/stance.yaml"],
    ["actuations", "scenarios/sweeps/actuation_push.yaml"],
])
@pytest.mark.parametrize("option, message", [(["--format", "png,jpg"], "--format: jpg is not one of png, pdf, svg"),
                                             (["--dpi", "0"], "--dpi must be positive, got 0")])
def test_every_figure_command_checks_its_figure_options_first(argv, option, message, tmp_path, capsys):
    out = tmp_path / "out"
    assert main([argv[0], str(ROOT / argv[1]), "-o", str(out), *option]) == cli.EXIT_USAGE
    assert capsys.readouterr().err == f"cosim {argv[0]}: error: {message}\n"
    assert not out.exists()


@pytest.mark.parametrize("argv", [
    ["plot", "results/stance.csv"], ["report", "results/stance.csv"], ["convergence", "scenarios/stance.yaml"],
    ["capacity", "scenarios/stance.yaml"], ["export", "scenarios/stance.yaml"],
])
def test_an_empty_output_path_is_refused_by_every_command(argv, capsys):
    """-o '' would silently mean the current folder."""
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "-o", ""])
    assert exit_.value.code == 2 and "argument -o/--output: an empty path" in capsys.readouterr().err
