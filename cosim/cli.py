"""The `cosim` command line: one sub-command per job, user mistakes reported in one line.

Exit codes: 0 ok; 1 the job ran but its outcome failed (compare out of band, a run ended
early by a component failure, a sweep with failed runs); 2 a user mistake (scenario,
file, argument); 3 a strict run-health check failed; 70 an internal error (a bug: please
report it); 130 interrupted (Ctrl-C); 141 the output's reader closed it (`| head`); 143
terminated (SIGTERM).
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import signal
import sys
import traceback
from pathlib import Path

from cosim import __version__
from cosim.errors import Terminated, UserError

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_STRICT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 3, 70, 130, 143
EXIT_BROKEN_PIPE = 141
"""The documented exit codes (EXIT_INTERNAL is sysexits.h's EX_SOFTWARE; EXIT_BROKEN_PIPE is
128 + SIGPIPE, what a shell reports for a writer whose reader left)."""

REPORT_BUG = "this is a bug in cosim: please report it with the command line and the output of --debug"


# -- options every sub-command takes -----------------------------------------------------------


def _global_options(parser: argparse.ArgumentParser, top: bool) -> None:
    """--debug, -q, -v, --fmu-dir: on the top parser with their defaults, and on every
    sub-command without defaults (argparse.SUPPRESS), so that they are accepted before or
    after the sub-command and one given before is not reset after it."""
    default = (lambda value: value) if top else (lambda value: argparse.SUPPRESS)
    group = parser.add_argument_group("global options (before or after the sub-command)")
    group.add_argument("--debug", action="store_true", default=default(False),
                       help="show the Python traceback of an error")
    group.add_argument("-q", "--quiet", action="store_true", default=default(False),
                       help="no progress bars or progress messages (errors still go to stderr)")
    group.add_argument("-v", "--verbose", action="count", default=default(0),
                       help="more messages on stderr (debug logging)")
    group.add_argument("--fmu-dir", type=Path, default=default(None), metavar="DIR",
                       help="where FMUs are built on demand (default: $COSIM_FMU_DIR, else fmus/ of a source "
                            "checkout, else ~/.cache/cosim/fmus/<version>)")


class CommandParser(argparse.ArgumentParser):
    """Parser of a sub-command: it takes the global options as well (any sub-command added
    with ``commands.add_parser`` gets them), and keeps the line breaks of its epilog (examples)."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", argparse.RawDescriptionHelpFormatter)
        super().__init__(*args, **kwargs)
        _global_options(self, top=False)


def _examples(*lines: str) -> str:
    return "examples:\n" + "\n".join(f"  {line}" for line in lines)


def _scenario_overrides(parser: argparse.ArgumentParser) -> None:
    """--set, --stop-time, --step, --outputs: changes of the scenario, validated like its YAML."""
    group = parser.add_argument_group("scenario overrides (typed and validated like the YAML keys)")
    group.add_argument("--set", action="append", default=[], metavar="KEY.PATH=VALUE", dest="overrides",
                       help="set a scenario key, the value as YAML, e.g. --set muscle.K=3000 --set "
                            "'external_forces.0.force=[50, 0]' (repeatable)")
    group.add_argument("--stop-time", default=None, metavar="T", help="simulation.stop_time, s")
    group.add_argument("--step", default=None, metavar="H", help="simulation.step, s")
    group.add_argument("--outputs", default=None, metavar="A,B,...",
                       help="recorded outputs, comma-separated component.variable names")


def _overrides(args: argparse.Namespace) -> tuple:
    """The scenario overrides of the command line, in the order they apply (--set last)."""
    from cosim.scenario.loader import Override

    overrides = []
    if args.stop_time is not None:
        overrides.append(Override.of("simulation.stop_time", args.stop_time, f"--stop-time {args.stop_time}"))
    if args.step is not None:
        overrides.append(Override.of("simulation.step", args.step, f"--step {args.step}"))
    if args.outputs is not None:
        names = [name.strip() for name in args.outputs.split(",") if name.strip()]
        overrides.append(Override(("outputs",), names, f"--outputs {args.outputs}"))
    overrides += [Override.parse(text) for text in args.overrides]
    return tuple(overrides)


# -- sub-commands ------------------------------------------------------------------------------


def _build(args: argparse.Namespace) -> int:
    from cosim.toolchain.builder import FMU_DIR_VARIABLE, build_all, fmu_dir, modelica_dir

    local = args.modelica is None and Path("modelica").is_dir()  # a project folder: modelica/ -> fmus/
    modelica = args.modelica or (Path("modelica") if local else modelica_dir())
    out = args.out or (Path("fmus") if local and not os.environ.get(FMU_DIR_VARIABLE) else fmu_dir())
    results = build_all(modelica, out, fmi_version=args.fmi_version, force=args.force, only=args.models or None)
    for result in results:
        state = "built" if result.rebuilt else "up to date"
        print(f"{result.fmu}  ({state}, FMI {args.fmi_version}.0 Co-Simulation)")
    return EXIT_OK


def _tolerances(items: list[str]) -> dict:
    from cosim.compare import Tolerance

    tolerances = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            tolerances[name] = Tolerance(rtol=float(value))
        except ValueError:
            raise UserError(f"--signal-rtol expects SIGNAL=RTOL, got {item!r}") from None
    return tolerances


def _compare(args: argparse.Namespace) -> int:
    from cosim.compare import Tolerance, compare, format_report, read_results

    reports = compare(read_results(args.results), read_results(args.reference),
                      Tolerance(rtol=args.rtol, atol=args.atol), _tolerances(args.signal_rtol))
    print(format_report(reports))
    return EXIT_OK if all(r.passed for r in reports) else EXIT_FAILED


def _info(args: argparse.Namespace) -> int:
    from cosim.engine import describe_fmu

    print(describe_fmu(args.fmu))
    return EXIT_OK


def _run_monolithic(args: argparse.Namespace) -> int:
    from cosim.scenario import monolithic
    from cosim.scenario.loader import load_built
    from cosim.scenario.run import check_output, default_output, output_folder, run_inputs

    scenario, built, _ = load_built(args.scenario, _overrides(args))
    output = args.output or default_output(scenario.name + "_monolithic")
    check_output(output, run_inputs(args.scenario, built))
    output_folder(output)
    times = monolithic.grid(scenario, scenario.simulation.step)
    table = monolithic.simulate(scenario, times)
    table.to_csv(output, index=False)
    print(f"{output}  (monolithic reference, scipy Radau, rtol {table.attrs['rtol']:g})")
    return EXIT_OK


def _warner(args: argparse.Namespace):
    """Prints one warning line on stderr: 'cosim <command>: warning: ...'."""
    return lambda message: print(f"cosim {args.command}: warning: {message}", file=sys.stderr)


STRICT_EXIT = EXIT_STRICT
"""`cosim run --strict`: the run completed with run-health warnings."""


def _run(args: argparse.Namespace) -> int:
    from cosim.scenario.health import report
    from cosim.scenario.run import RunFailed, run_file, sidecar_path

    if args.monolithic:
        return _run_monolithic(args)
    try:
        meta = run_file(args.scenario, args.output, progress=False if args.quiet else None,
                        one_thread=args.one_thread, warn=_warner(args), overrides=_overrides(args),
                        results_format=args.format)
    except RunFailed:
        if args.report:  # the report of a failed run is the one most worth reading
            _write_report(args.output or _default_csv(args.scenario))
        raise
    compiled = f"; first-run compiles {meta['compile_time_s']:.1f} s apart" if meta["compile_time_s"] else ""
    print(f"{meta['csv']}  ({meta['status']}, {meta['end_time']:g} s simulated in "
          f"{meta['wall_time_s']:.2f} s wall, real-time factor {meta['real_time_factor']:.2f}{compiled})")
    print(f"{sidecar_path(Path(meta['csv']))}")
    summary, warnings = report(meta["health"])
    print("\n".join(summary))
    for line in warnings:
        print(f"cosim run: {line}", file=sys.stderr)
    if args.report:
        _write_report(Path(meta["csv"]))
    return STRICT_EXIT if args.strict and warnings else EXIT_OK


def convergence_runs(text: str, extrapolation: int) -> list[tuple[str, int]]:
    """--algorithms ``jacobi,jacobi:2,gauss_seidel`` -> [(algorithm, extrapolation order)];
    without ``:ORDER`` the scenario's own ``extrapolation``."""
    from cosim.scenario.convergence import ALGORITHMS

    runs = []
    for item in text.split(","):
        name, colon, order = item.strip().partition(":")
        if name not in ALGORITHMS:
            raise UserError(f"--algorithms: {name} is not one of {', '.join(ALGORITHMS)}")
        if colon and order not in ("0", "1", "2"):
            raise UserError(f"--algorithms: {item!r}: the extrapolation order is 0, 1 or 2")
        runs.append((name, int(order) if colon else extrapolation))
    return runs


def _default_csv(scenario_file: Path) -> Path:
    from cosim.scenario.loader import load_built
    from cosim.scenario.run import default_output

    return default_output(load_built(scenario_file)[0].name)


def _write_report(csv: Path, output: Path | None = None) -> None:
    from cosim.report.html import write

    print(f"{write(csv, output)}  (report)")


def _convergence(args: argparse.Namespace) -> int:
    from cosim import figure_style as style
    from cosim.scenario import convergence, systems
    from cosim.scenario.loader import load_built

    figures = _figure_settings(args)
    scenario, built, _ = load_built(args.scenario, _overrides(args))
    signals = None
    if isinstance(scenario, systems.SystemScenario):
        scenario = systems.absolute(scenario, args.scenario.parent)
        signals = convergence.chosen_signals(built, args.signals)
    elif args.signals:
        raise convergence.ConvergenceError("--signals is for system scenarios: a leg scenario's errors are its hip "
                                           "position, joint angles and muscle forces against the monolithic solution")
    try:
        steps = [float(s) for s in args.steps.split(",")]
    except ValueError:
        raise UserError(f"--steps takes comma-separated numbers, got {args.steps!r}") from None
    runs = convergence_runs(args.algorithms, scenario.simulation.extrapolation)
    if args.rtol is not None and not args.rtol > 0:
        raise OptionError(f"--rtol: {args.rtol:g} is not a positive tolerance")
    try:
        tolerances = [float(t) for t in args.tolerances.split(",")] if args.tolerances else []
    except ValueError:
        raise UserError(f"--tolerances takes comma-separated numbers, got {args.tolerances!r}") from None
    table, reference = convergence.study(scenario, steps, runs, tolerances, rtol=args.rtol, signals=signals)
    args.output.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.output / "convergence.csv", index=False)
    reference.table.to_csv(args.output / reference.file_name, index=False)
    files = style.write(lambda: [convergence.figure(table, reference, scenario)], args.output,
                        title=f"Figures of cosim convergence {args.scenario}", **figures)
    print(f"reference: {reference.description}")
    print(table.drop(columns=["reference"]).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    for path in (args.output / "convergence.csv", *files):
        print(path)
    return EXIT_OK


def _validate(args: argparse.Namespace) -> int:
    from cosim.scenario.loader import load_built

    scenario, built, _ = load_built(args.scenario, _overrides(args))
    for warning in built.warnings:
        _warner(args)(warning)
    print(f"{args.scenario}: ok ({getattr(scenario, 'leg', 'system')}, {len(built.system.components)} components, "
          f"{len(built.system.links)} connections, {len(built.events)} events, "
          f"{len(built.outputs)} outputs)")
    return EXIT_OK


def _export(args: argparse.Namespace) -> int:
    from cosim.scenario import systems
    from cosim.scenario.loader import load_built

    scenario, built, _ = load_built(args.scenario)
    if isinstance(scenario, systems.SystemScenario):
        print(systems.export(scenario, built, args.output))
    else:
        from cosim.scenario.export import leg_package

        print(leg_package(scenario, built, args.output))
    return 0


class OptionError(UserError):
    """A command-line option value that does not fit (exit code 2, like argparse's own)."""

    exit_code = 2


def _list_option(text: str, option: str, allowed: tuple[str, ...] | None = None) -> list[str]:
    items = [item.strip() for item in text.split(",") if item.strip()]
    if not items:
        raise OptionError(f"{option} takes a comma-separated list, got {text!r}")
    bad = [item for item in items if allowed is not None and item not in allowed]
    if bad:
        raise OptionError(f"{option}: {', '.join(bad)} is not one of {', '.join(allowed)}")
    return items


def _figure_options(parser: argparse.ArgumentParser) -> None:
    """--format and --dpi of a command that writes figures (`cosim.figure_style`, which loads
    matplotlib: imported when a command draws, not for every command line)."""
    parser.add_argument("--format", default="png", help="comma-separated figure formats among png,pdf,svg "
                                                        "(default: png)")
    parser.add_argument("--dpi", type=int, default=None, help="resolution of PNG figures (default: 200)")


def _figure_settings(args: argparse.Namespace) -> dict:
    """The checked --format and --dpi, as keywords (formats, dpi) of the figure writers."""
    from cosim.figure_style import DEFAULT_DPI, FORMATS

    formats = _list_option(args.format, "--format", FORMATS)
    dpi = DEFAULT_DPI if args.dpi is None else args.dpi
    if dpi <= 0:
        raise OptionError(f"--dpi must be positive, got {dpi}")
    return {"formats": formats, "dpi": dpi}


def _plot(args: argparse.Namespace) -> int:
    from cosim.report import write_figures

    figures = _figure_settings(args)
    names = _list_option(args.signals, "--signals") if args.signals is not None else None
    for path in write_figures(args.results, args.output, signal_names=names, **figures):
        print(path)
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    _write_report(args.results, args.output)
    return 0


def _animate(args: argparse.Namespace) -> int:
    from cosim.report.animation import write

    path, frames = write(args.results, args.output, fps=args.fps, dpi=args.dpi)
    print(f"{path}  ({frames} frames at {args.fps:g} fps)")
    return 0


def _references(args: argparse.Namespace) -> int:
    from cosim.report import write_figures
    from cosim.scenario.references import regenerate

    for csv in regenerate(args.scenarios, args.results):
        figures = args.results / f"{csv.stem}_plots"
        shutil.rmtree(figures, ignore_errors=True)  # generated: no figure of an older layout stays
        write_figures(csv, figures, show_progress=False)  # the bar is the scenarios'
        print(csv)
    return EXIT_OK


def _sweep(args: argparse.Namespace) -> int:
    from cosim.sweep import execute, format_table, load

    plan = load(args.sweep, args.output, overrides=_overrides(args))
    result = execute(plan, scheduler=args.scheduler or plan.scheduler, progress=False if args.quiet else None)
    print(format_table(result.table))
    counts = ", ".join(f"{n} {status}" for status, n in result.counts.items())
    print(f"{len(result.table)} runs ({counts}; {result.ran} run now, {result.reused} reused)")
    print(result.summary_csv)
    return EXIT_OK if result.ok else EXIT_FAILED


EXIT_CODES = f"""exit codes:
  {EXIT_OK}    ok
  {EXIT_FAILED}    the job ran, its outcome failed: compare out of band, a run ended early, a sweep run failed
  {EXIT_USAGE}    a user mistake: scenario, file or argument (one line on stderr)
  {EXIT_STRICT}    a strict run-health check failed
  {EXIT_INTERNAL}   an internal error (a bug in cosim: please report it, with --debug's output)
  {EXIT_INTERRUPTED}  interrupted (Ctrl-C); partial results are kept
  {EXIT_BROKEN_PIPE}  the output's reader closed it (e.g. `| head`): stopped quietly
  {EXIT_TERMINATED}  terminated (SIGTERM); partial results are kept"""


def _output_path(text: str) -> Path:
    """An -o value: a non-empty path (an empty one would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path")
    return Path(text)


def _capacity(args: argparse.Namespace) -> int:
    from cosim.analysis.report import summary, write_capacity
    from cosim.scenario.analysis import load_input

    figures = _figure_settings(args)
    data = load_input(args.input, args.posture, args.force_max, args.every)
    output = args.output or Path("out") / f"{args.input.stem}_capacity"
    report = write_capacity(output, data.leg, data.muscles, data.muscle_law, data.postures, data.tensions,
                            args.budget, args.gravity, args.velocity, source=str(args.input), **figures)
    print(summary(report).to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in report.files:
        print(path)
    return 0


def _stiffness(args: argparse.Namespace) -> int:
    import numpy as np

    from cosim.analysis.report import write_co_contraction
    from cosim.scenario.analysis import load_input

    figures = _figure_settings(args)
    data = load_input(args.input, args.posture)
    try:
        start, stop, num = (float(v) for v in args.pretension.split(":"))
    except ValueError:
        raise UserError(f"--pretension takes START:STOP:NUM in N, got {args.pretension!r}") from None
    table, files = write_co_contraction(args.output, data.leg, data.postures[0], data.muscles, data.muscle_law,
                                        args.K3, np.linspace(start, stop, int(num)), source=str(args.input), **figures)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in files:
        print(path)
    return 0


def _actuations(args: argparse.Namespace) -> int:
    from cosim.sweep import execute, load
    from cosim.sweep.comparison import check_plan, write_comparison

    figures = _figure_settings(args)
    plan = load(args.sweep, args.runs)
    check_plan(plan)
    result = execute(plan, scheduler=args.scheduler or plan.scheduler, progress=False if args.quiet else None)
    table, files = write_comparison(result, args.output, plan, **figures)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in files:
        print(path)
    return 0 if result.ok else 1


def _side_by_side(args: argparse.Namespace) -> int:
    from cosim.sweep.comparison import run_side_by_side

    table, files = run_side_by_side(args.scenarios, args.output, **_figure_settings(args))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in files:
        print(path)
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog=_examples("cosim run scenarios/stance_push.yaml --stop-time 0.5",
                                                      "cosim plot out/stance_push.csv") + "\n\n" + EXIT_CODES)
    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    _global_options(parser, top=True)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=CommandParser)

    build = commands.add_parser("build", help="compile the Modelica models into FMI Co-Simulation FMUs",
                                epilog=_examples("cosim build                      # every model, FMI 2.0, only what changed",
                                                 "cosim build Muscle --fmi-version 3 --out /tmp/fmus"))
    build.add_argument("models", nargs="*", help="model names to build (default: every model in --modelica)")
    build.add_argument("--modelica", type=Path, default=None,
                       help="folder of .mo files (default: ./modelica if there is one, else cosim's own models)")
    build.add_argument("--out", type=Path, default=None,
                       help="folder for the .fmu files (default: ./fmus next to ./modelica, else --fmu-dir's)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version (default: 2)")
    build.add_argument("--force", action="store_true", help="rebuild even when nothing changed")
    build.set_defaults(handler=_build)

    run = commands.add_parser("run", help="run a scenario: CSV of the outputs + <csv>.json sidecar",
                              epilog=_examples("cosim run scenarios/walking_push.yaml",
                                               "cosim run scenarios/stance_push.yaml --set muscle.K=3000 --set motor.V_max=24 "
                                               "-o out/paper.csv",
                                               "cosim run scenarios/walking_push.yaml --format parquet   # out/walking_push.parquet",
                                               "cosim run scenarios/stance.yaml --monolithic --stop-time 0.2",
                                               "cosim run scenarios/walking.yaml --monolithic --stop-time 0.55"))
    run.add_argument("scenario", type=Path, help="scenario YAML file")
    run.add_argument("-o", "--output", type=_output_path, default=None,
                     help="results file, .csv or .parquet (default: out/<scenario name>.csv)")
    run.add_argument("--format", choices=("csv", "parquet"), default=None,
                     help="results format (default: from -o's suffix, else csv; parquet needs pyarrow)")
    run.add_argument("--monolithic", action="store_true",
                     help="integrate the whole coupled system as one stiff ODE instead (stance leg or "
                          "biped; the biped's takes about 20 s per 0.1 s)")
    run.add_argument("--one-thread", action="store_true",
                     help="step the FMUs on the calling thread only (no worker thread: for a machine whose "
                          "other cores are busy; the results are bit-identical)")
    run.add_argument("--report", action="store_true",
                     help="also write the HTML report <csv stem>.html next to the CSV (a failed run's too)")
    run.add_argument("--strict", action="store_true",
                     help=f"exit with code {STRICT_EXIT} when the run completed with run-health warnings")
    _scenario_overrides(run)
    run.set_defaults(handler=_run)

    convergence = commands.add_parser(
        "convergence", help="co-simulation error against a reference (a leg: the monolithic solution; a system: "
                       "a 16x finer step), per step and algorithm",
        epilog=_examples("cosim convergence scenarios/stance_push.yaml --stop-time 0.5",
                         "cosim convergence scenarios/walking.yaml --stop-time 0.55 --steps 0.002,0.001,0.0005 "
                         "--algorithms jacobi:0,jacobi:1,gauss_seidel:1",
                         "cosim convergence scenarios/stance.yaml --algorithms jacobi:0,jacobi:1 --tolerances 1e-3"))
    convergence.add_argument("scenario", type=Path, help="scenario YAML file (a leg scenario, or a system scenario / .ssp)")
    convergence.add_argument("--steps", default="0.004,0.002,0.001,0.0005", help="communication steps in s, comma-separated")
    convergence.add_argument("--algorithms", default="jacobi,gauss_seidel",
                             help="comma-separated ALGORITHM[:EXTRAPOLATION], e.g. jacobi:0,jacobi:2,gauss_seidel "
                                  "(default extrapolation: the scenario's simulation.extrapolation)")
    convergence.add_argument("--tolerances", default="",
                             help="also run error-controlled variable steps at these relative tolerances, comma-separated")
    convergence.add_argument("--signals", default=None, metavar="A.X,B.Y",
                             help="system scenario: the signals whose error is measured (default: every connected output)")
    convergence.add_argument("--rtol", type=float, default=None,
                             help="the monolithic reference's relative tolerance (default 1e-10 stance, 1e-4 walking)")
    convergence.add_argument("-o", "--output", type=_output_path, default=Path("out/convergence"), help="folder for the table and figure")
    _figure_options(convergence)
    _scenario_overrides(convergence)
    convergence.set_defaults(handler=_convergence)

    validate = commands.add_parser("validate", help="check a scenario (and its FMU names) without running it",
                                   epilog=_examples("cosim validate scenarios/stance_push.yaml",
                                                    "cosim validate scenarios/stance.yaml --set simulation.algorithm=gauss_seidel"))
    validate.add_argument("scenario", type=Path, help="scenario YAML file")
    _scenario_overrides(validate)
    validate.set_defaults(handler=_validate)

    export = commands.add_parser("export", help="write a scenario as an SSP package (SystemStructure.ssd + FMUs; "
                                 "a leg scenario's leg becomes an FMU of its own)",
                                 epilog=_examples("cosim export scenarios/stance_push.yaml -o out/stance_push.ssp"))
    export.add_argument("scenario", type=Path, help="scenario YAML file (leg or system)")
    export.add_argument("-o", "--output", type=_output_path, required=True, help="the .ssp file to write")
    export.set_defaults(handler=_export)

    plot = commands.add_parser("plot", help="figures of a results CSV (paper figs. 5-10, muscles, drives, hip path, gait)",
                               epilog=_examples("cosim plot out/stance_push.csv   # into out/stance_push_plots/"))
    plot.add_argument("results", type=Path, help="results CSV written by 'cosim run'")
    plot.add_argument("-o", "--output", type=_output_path, default=None,
                      help="folder for the figures (default: <results stem>_plots next to the CSV)")
    _figure_options(plot)
    plot.add_argument("--signals", default=None, metavar="A,B,...",
                      help="one figure of these columns against time instead (any results CSV)")
    plot.set_defaults(handler=_plot)

    report = commands.add_parser("report", help="one self-contained HTML report of a run (figures, gait animation, health)",
                                 epilog=_examples("cosim report out/stance_push.csv   # out/stance_push.html"))
    report.add_argument("results", type=Path, help="results CSV written by 'cosim run'")
    report.add_argument("-o", "--output", type=_output_path, default=None, help="HTML file (default: <results stem>.html next to the CSV)")
    report.set_defaults(handler=_report)

    animate = commands.add_parser("animate", help="the gait as a GIF or MP4 (one frame per 1/fps s of simulated time)",
                                  epilog=_examples("cosim animate out/walking_push.csv -o out/gait.gif"))
    animate.add_argument("results", type=Path, help="results CSV written by 'cosim run'")
    animate.add_argument("-o", "--output", type=_output_path, required=True, help="gait.gif or gait.mp4")
    animate.add_argument("--fps", type=float, default=25.0, help="frames per simulated second, played in real time (default 25)")
    animate.add_argument("--dpi", type=int, default=100, help="pixels per inch of the 6.4 in wide frames (default 100)")
    animate.set_defaults(handler=_animate)

    comparison = commands.add_parser("compare", help="compare a result CSV with a reference CSV inside tolerance bands",
                                     epilog=_examples("cosim compare out/stance_push.csv results/stance_push.csv",
                                                      "cosim compare out/x.csv results/x.csv --rtol 1e-3 "
                                                      "--signal-rtol leg.hip_x=1e-5"))
    comparison.add_argument("results", type=Path)
    comparison.add_argument("reference", type=Path)
    comparison.add_argument("--rtol", type=float, default=1e-4, help="band relative to each reference signal's range (default 1e-4)")
    comparison.add_argument("--atol", type=float, default=1e-9, help="absolute band in each signal's unit (default 1e-9)")
    comparison.add_argument("--signal-rtol", action="append", default=[], metavar="SIGNAL=RTOL",
                            help="relative band of one signal (repeatable)")
    comparison.set_defaults(handler=_compare)

    references = commands.add_parser("references", help="regenerate the reference results of the shipped scenarios",
                                     epilog=_examples("cosim references   # scenarios/*.yaml -> results/"))
    references.add_argument("--scenarios", type=Path, default=Path("scenarios"), help="folder of scenarios (default: scenarios)")
    references.add_argument("--results", type=Path, default=Path("results"), help="folder for the references (default: results)")
    references.set_defaults(handler=_references)

    info = commands.add_parser("info", help="describe an FMU: variables, causality, units, start values",
                               epilog=_examples("cosim info fmus/MotorDrive.fmu"))
    info.add_argument("fmu", type=Path)
    info.set_defaults(handler=_info)

    sweep = commands.add_parser("sweep", help="run a parameter sweep of a scenario on Dask: runs/<id>.csv + summary.csv",
                                epilog=_examples("cosim sweep scenarios/sweeps/stance_push.yaml -o out/push",
                                                 "cosim sweep scenarios/sweeps/stance_push.yaml --stop-time 0.5   # overrides apply to the base scenario"))
    sweep.add_argument("sweep", type=Path, help="sweep YAML file")
    sweep.add_argument("-o", "--output", type=_output_path, default=None,
                       help="output folder (default: the file's output:, else out/sweeps/<name>)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="Dask scheduler, e.g. tcp://host:8786 (default: scheduler: key, else a local 2-worker cluster)")
    _scenario_overrides(sweep)
    sweep.set_defaults(handler=_sweep)

    actuations = commands.add_parser("actuations", help="the actuations side by side: run a sweep over "
                                     "'actuation' and the push force, write comparison.csv and comparison.png",
        epilog=_examples("cosim actuations scenarios/sweeps/actuation_push.yaml -o out/actuations"))
    actuations.add_argument("sweep", type=Path, help="sweep YAML whose axes are actuation and external_forces.0.force")
    actuations.add_argument("-o", "--output", type=_output_path, default=Path("out/actuations"),
                            help="folder of comparison.csv and the comparison figure")
    actuations.add_argument("--runs", type=Path, default=None,
                            help="folder of the sweep's runs (default: the sweep's output:, else out/sweeps/<name>)")
    actuations.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler (default: local)")
    _figure_options(actuations)
    actuations.set_defaults(handler=_actuations)

    side = commands.add_parser("side-by-side", help="run scenarios and tabulate and plot their metrics side by side "
                               "(e.g. with and without stiffness control)",
        epilog=_examples("cosim side-by-side scenarios/stiffness_control/stance_push_off.yaml scenarios/stiffness_control/stance_push_on.yaml"))
    side.add_argument("scenarios", type=Path, nargs="+", help="scenario YAML files")
    side.add_argument("-o", "--output", type=_output_path, default=Path("out/side_by_side"),
                      help="folder for the runs, side_by_side.csv and the side_by_side figure")
    _figure_options(side)
    side.set_defaults(handler=_side_by_side)

    capacity = commands.add_parser("capacity", help="end-point force polytopes (paper fig. 3) and stiffness of the "
                                   "leg at a posture, the planned stance or every recorded time",
        epilog=_examples("cosim capacity scenarios/stance.yaml", "cosim capacity out/stance_push.csv --every 50"))
    capacity.add_argument("input", type=Path, help="scenario YAML (its planned stance) or results CSV (recorded postures)")
    capacity.add_argument("--posture", action="append", metavar="HIP,KNEE,ANKLE",
                          help="stance posture in rad (hip + knee + ankle = pi/2) instead (repeatable)")
    capacity.add_argument("--budget", choices=("motors", "joints"), default="motors",
                          help="equal actuator budget of the conventional leg (default: motors)")
    capacity.add_argument("--force-max", type=float, default=None, help="largest muscle force, N "
                          "(default: the scenario's control.force_limit)")
    capacity.add_argument("--gravity", action="store_true", help="shift the polygons by the gravity torques")
    capacity.add_argument("--velocity", action="store_true", help="shift them by the velocity torques C qd")
    capacity.add_argument("--every", type=int, default=1, help="analyse every n-th recorded or planned posture")
    capacity.add_argument("-o", "--output", type=_output_path, default=None, help="folder (default: out/<stem>_capacity)")
    _figure_options(capacity)
    capacity.set_defaults(handler=_capacity)

    stiffness = commands.add_parser("stiffness", help="end-point stiffness under co-contraction: a pretension sweep "
                                    "with linear and progressive muscle springs",
        epilog=_examples("cosim stiffness scenarios/co_contraction.yaml"))
    stiffness.add_argument("input", type=Path, help="scenario YAML or results CSV (its first posture)")
    stiffness.add_argument("--posture", action="append", metavar="HIP,KNEE,ANKLE", help="stance posture in rad instead")
    stiffness.add_argument("--pretension", default="0:200:21", help="START:STOP:NUM pretension of every pair, N")
    stiffness.add_argument("--K3", type=float, default=3e7, help="progressive spring term of the second law, N/m^3")
    stiffness.add_argument("-o", "--output", type=_output_path, default=Path("out/stiffness"), help="folder")
    _figure_options(stiffness)
    stiffness.set_defaults(handler=_stiffness)
    return parser


class _Stderr(logging.StreamHandler):
    """Writes to whatever sys.stderr is when a message comes (main() may run more than once in a process)."""

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def _configure(args: argparse.Namespace) -> None:
    """Messages (logging of the cosim package) and progress bars as -q / -v ask; --fmu-dir."""
    from cosim import progress

    progress.set_quiet(args.quiet)
    handler = _Stderr()
    handler.setFormatter(logging.Formatter(f"cosim {args.command}: %(message)s"))
    log = logging.getLogger("cosim")
    log.handlers[:] = [handler]
    log.propagate = False
    log.setLevel(logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO)
    if args.fmu_dir is not None:
        from cosim.toolchain.builder import FMU_DIR_VARIABLE

        os.environ[FMU_DIR_VARIABLE] = str(args.fmu_dir.resolve())  # also seen by sweep workers


def _terminate(signum, frame):
    raise Terminated("SIGTERM")


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (the module's EXIT_*). SIGTERM stops like Ctrl-C."""
    parser = _parser()
    args = parser.parse_args(argv)
    _configure(args)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.handler(args)
    except UserError as error:
        if args.debug:
            traceback.print_exc()
        print(f"cosim {args.command}: error: {error}", file=sys.stderr)
        return error.exit_code
    except BrokenPipeError:  # the reader of stdout left (`cosim ... | head`): stop quietly, as in a pipeline
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the exit's flush would fail again
        return EXIT_BROKEN_PIPE
    except OSError as error:  # a file or folder the system refuses: the environment's, not a bug
        if args.debug:
            traceback.print_exc()
        print(f"cosim {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt as error:
        if args.debug:
            traceback.print_exc()
        terminated = isinstance(error, Terminated)
        print(f"cosim {args.command}: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    except Exception as error:  # noqa: BLE001 - anything else is a bug: one line, the traceback with --debug
        if args.debug:
            traceback.print_exc()
        message = " ".join(f"{type(error).__name__}: {error}".split())
        print(f"cosim {args.command}: internal error: {message} ({REPORT_BUG})", file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        signal.signal(signal.SIGTERM, previous)
