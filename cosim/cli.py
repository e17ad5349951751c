"""The `cosim` command line: one sub-command per job, user mistakes reported in one line."""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from cosim import __version__
from cosim.errors import Terminated, UserError

DEFAULT_MODELICA = Path("modelica")
DEFAULT_FMUS = Path("fmus")


def _build(args: argparse.Namespace) -> int:
    from cosim.toolchain.builder import build_all

    results = build_all(args.modelica, args.out, fmi_version=args.fmi_version, force=args.force, only=args.models or None)
    for result in results:
        state = "built" if result.rebuilt else "up to date"
        print(f"{result.fmu}  ({state}, FMI {args.fmi_version}.0 Co-Simulation)")
    return 0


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
    return 0 if all(r.passed for r in reports) else 1


def _info(args: argparse.Namespace) -> int:
    from cosim.engine import describe_fmu

    print(describe_fmu(args.fmu))
    return 0


def _run_monolithic(args: argparse.Namespace) -> int:
    from cosim.scenario import monolithic
    from cosim.scenario.loader import load_built
    from cosim.scenario.run import check_output, default_output, output_folder, run_inputs

    scenario, built, _ = load_built(args.scenario)
    output = args.output or default_output(scenario.name + "_monolithic")
    check_output(output, run_inputs(args.scenario, built))
    output_folder(output)
    times = monolithic.grid(scenario, scenario.simulation.step)
    table = monolithic.simulate(scenario, times)
    table.to_csv(output, index=False)
    print(f"{output}  (monolithic reference, scipy Radau, rtol {table.attrs['rtol']:g})")
    return 0


def _warner(args: argparse.Namespace):
    """Prints one warning line on stderr: 'cosim <command>: warning: ...'."""
    return lambda message: print(f"cosim {args.command}: warning: {message}", file=sys.stderr)


STRICT_EXIT = 3
"""`cosim run --strict`: the run completed with run-health warnings."""


def _run(args: argparse.Namespace) -> int:
    from cosim.scenario.health import report
    from cosim.scenario.run import run_file, sidecar_path

    if args.monolithic:
        return _run_monolithic(args)
    meta = run_file(args.scenario, args.output, progress=False if args.quiet else None,
                    one_thread=args.one_thread, warn=_warner(args))
    print(f"{meta['csv']}  ({meta['status']}, {meta['end_time']:g} s simulated in "
          f"{meta['wall_time_s']:.2f} s wall, real-time factor {meta['real_time_factor']:.2f})")
    print(f"{sidecar_path(Path(meta['csv']))}")
    summary, warnings = report(meta["health"])
    print("\n".join(summary))
    for line in warnings:
        print(f"cosim run: {line}", file=sys.stderr)
    return STRICT_EXIT if args.strict and warnings else 0


def _convergence(args: argparse.Namespace) -> int:
    from cosim.scenario import convergence, systems
    from cosim.scenario.loader import load_built

    scenario, built, _ = load_built(args.scenario)
    signals = None
    if isinstance(scenario, systems.SystemScenario):
        scenario = systems.absolute(scenario, args.scenario.parent)
        signals = convergence.chosen_signals(built, args.signals)
    elif args.signals:
        raise convergence.ConvergenceError("--signals is for system scenarios: a leg scenario's errors are its hip "
                                           "position, joint angles and muscle forces against the monolithic solution")
    if args.stop_time is not None:
        scenario = convergence.with_simulation(scenario, stop_time=args.stop_time)
    try:
        steps = [float(s) for s in args.steps.split(",")]
        runs = [(a.split(":")[0], int(a.split(":")[1]) if ":" in a else 0) for a in args.algorithms.split(",")]
    except ValueError:
        raise UserError(f"--steps takes numbers and --algorithms NAME[:ORDER] lists, got {args.steps!r}, {args.algorithms!r}") from None
    unknown = [name for name, _ in runs if name not in convergence.ALGORITHMS]
    if unknown:
        raise UserError(f"--algorithms: {', '.join(unknown)} is not one of {', '.join(convergence.ALGORITHMS)}")
    try:
        tolerances = [float(t) for t in args.tolerances.split(",")] if args.tolerances else []
    except ValueError:
        raise UserError(f"--tolerances takes comma-separated numbers, got {args.tolerances!r}") from None
    table, reference = convergence.study(scenario, steps, runs, tolerances, signals=signals)
    args.output.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.output / "convergence.csv", index=False)
    reference.table.to_csv(args.output / reference.file_name, index=False)
    convergence.plot(table, args.output / "convergence.png", reference)
    print(f"reference: {reference.description}")
    print(table.drop(columns=["reference"]).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(args.output / "convergence.csv")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from cosim.scenario.loader import load_built

    scenario, built, _ = load_built(args.scenario)
    for warning in built.warnings:
        _warner(args)(warning)
    print(f"{args.scenario}: ok ({getattr(scenario, 'leg', 'system')}, {len(built.system.components)} components, "
          f"{len(built.system.links)} connections, {len(built.events)} events, "
          f"{len(built.outputs)} outputs)")
    return 0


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


def _plot(args: argparse.Namespace) -> int:
    from cosim.scenario.plots import plot_results

    for path in plot_results(args.results, args.output):
        print(path)
    return 0


def _references(args: argparse.Namespace) -> int:
    from cosim.scenario.references import regenerate

    for csv in regenerate(args.scenarios, args.results):
        print(csv)
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from cosim.sweep import execute, format_table, load

    plan = load(args.sweep, args.output)
    result = execute(plan, scheduler=args.scheduler or plan.scheduler, progress=False if args.quiet else None)
    print(format_table(result.table))
    counts = ", ".join(f"{n} {status}" for status, n in result.counts.items())
    print(f"{len(result.table)} runs ({counts}; {result.ran} run now, {result.reused} reused)")
    print(result.summary_csv)
    return 0 if result.ok else 1


def _output_path(text: str) -> Path:
    """An -o value: a non-empty path (an empty one would silently mean the current folder)."""
    if not text.strip():
        raise argparse.ArgumentTypeError("an empty path")
    return Path(text)


def _capacity(args: argparse.Namespace) -> int:
    from cosim.analysis.report import summary, write_capacity
    from cosim.scenario.analysis import load_input

    data = load_input(args.input, args.posture, args.force_max, args.every)
    output = args.output or Path("out") / f"{args.input.stem}_capacity"
    report = write_capacity(output, data.leg, data.muscles, data.muscle_law, data.postures, data.tensions,
                            args.budget, args.gravity, args.velocity, source=str(args.input))
    print(summary(report).to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in report.files:
        print(path)
    return 0


def _stiffness(args: argparse.Namespace) -> int:
    import numpy as np

    from cosim.analysis.report import write_co_contraction
    from cosim.scenario.analysis import load_input

    data = load_input(args.input, args.posture)
    try:
        start, stop, num = (float(v) for v in args.pretension.split(":"))
    except ValueError:
        raise UserError(f"--pretension takes START:STOP:NUM in N, got {args.pretension!r}") from None
    table, files = write_co_contraction(args.output, data.leg, data.postures[0], data.muscles, data.muscle_law,
                                        args.K3, np.linspace(start, stop, int(num)))
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in files:
        print(path)
    return 0


def _actuations(args: argparse.Namespace) -> int:
    from cosim.sweep import execute, load
    from cosim.sweep.comparison import check_plan, write_comparison

    plan = load(args.sweep, args.runs)
    check_plan(plan)
    result = execute(plan, scheduler=args.scheduler or plan.scheduler, progress=False if args.quiet else None)
    table, files = write_comparison(result, args.output)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in files:
        print(path)
    return 0 if result.ok else 1


def _side_by_side(args: argparse.Namespace) -> int:
    from cosim.sweep.comparison import run_side_by_side

    table, files = run_side_by_side(args.scenarios, args.output)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for path in files:
        print(path)
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="cosim", description=__doc__)
    parser.add_argument("--version", action="version", version=f"cosim {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the Python traceback of an error")
    commands = parser.add_subparsers(dest="command", required=True)

    build = commands.add_parser("build", help="compile the Modelica models into FMI Co-Simulation FMUs")
    build.add_argument("models", nargs="*", help="model names to build (default: every model in --modelica)")
    build.add_argument("--modelica", type=Path, default=DEFAULT_MODELICA, help="folder of .mo files (default: modelica)")
    build.add_argument("--out", type=Path, default=DEFAULT_FMUS, help="folder for the .fmu files (default: fmus)")
    build.add_argument("--fmi-version", type=int, choices=(2, 3), default=2, help="FMI version (default: 2)")
    build.add_argument("--force", action="store_true", help="rebuild even when nothing changed")
    build.set_defaults(handler=_build)

    run = commands.add_parser("run", help="run a scenario: CSV of the outputs + <csv>.json sidecar")
    run.add_argument("scenario", type=Path, help="scenario YAML file")
    run.add_argument("-o", "--output", type=_output_path, default=None,
                     help="results CSV (default: out/<scenario name>.csv)")
    run.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    run.add_argument("--monolithic", action="store_true",
                     help="integrate the whole coupled system as one stiff ODE instead (stance leg only)")
    run.add_argument("--one-thread", action="store_true",
                     help="step the FMUs on the calling thread only (no worker thread: for a machine whose "
                          "other cores are busy; the results are bit-identical)")
    run.add_argument("--strict", action="store_true",
                     help=f"exit with code {STRICT_EXIT} when the run completed with run-health warnings")
    run.set_defaults(handler=_run)

    convergence = commands.add_parser("convergence", help="co-simulation error against a reference (a leg: the "
                                      "monolithic solution; a system: a 16x finer step), per step and algorithm")
    convergence.add_argument("scenario", type=Path, help="scenario YAML file (stance leg, or a system scenario / .ssp)")
    convergence.add_argument("--steps", default="0.004,0.002,0.001,0.0005", help="communication steps in s, comma-separated")
    convergence.add_argument("--algorithms", default="jacobi,gauss_seidel",
                             help="comma-separated ALGORITHM[:EXTRAPOLATION], e.g. jacobi,jacobi:1,gauss_seidel")
    convergence.add_argument("--tolerances", default="",
                             help="also run error-controlled variable steps at these relative tolerances, comma-separated")
    convergence.add_argument("--stop-time", type=float, default=None, help="shorter horizon in s (default: the scenario's)")
    convergence.add_argument("--signals", default=None, metavar="A.X,B.Y",
                             help="system scenario: the signals whose error is measured (default: every connected output)")
    convergence.add_argument("-o", "--output", type=Path, default=Path("out/convergence"), help="folder for the table and plot")
    convergence.set_defaults(handler=_convergence)

    validate = commands.add_parser("validate", help="check a scenario (and its FMU names) without running it")
    validate.add_argument("scenario", type=Path, help="scenario YAML file")
    validate.set_defaults(handler=_validate)

    export = commands.add_parser("export", help="write a scenario as an SSP package (SystemStructure.ssd + FMUs; "
                                 "a leg scenario's leg becomes an FMU of its own)")
    export.add_argument("scenario", type=Path, help="scenario YAML file (leg or system)")
    export.add_argument("-o", "--output", type=Path, required=True, help="the .ssp file to write")
    export.set_defaults(handler=_export)

    plot = commands.add_parser("plot", help="PNG figures (paper figs. 5-10, hip path, stick figure) of a results CSV")
    plot.add_argument("results", type=Path, help="results CSV written by 'cosim run'")
    plot.add_argument("-o", "--output", type=Path, default=None,
                      help="folder for the PNGs (default: <results stem>_plots next to the CSV)")
    plot.set_defaults(handler=_plot)

    comparison = commands.add_parser("compare", help="compare a result CSV with a reference CSV inside tolerance bands")
    comparison.add_argument("results", type=Path)
    comparison.add_argument("reference", type=Path)
    comparison.add_argument("--rtol", type=float, default=1e-4, help="band relative to each reference signal's range (default 1e-4)")
    comparison.add_argument("--atol", type=float, default=1e-9, help="absolute band in each signal's unit (default 1e-9)")
    comparison.add_argument("--signal-rtol", action="append", default=[], metavar="SIGNAL=RTOL",
                            help="relative band of one signal (repeatable)")
    comparison.set_defaults(handler=_compare)

    references = commands.add_parser("references", help="regenerate the reference results of the shipped scenarios")
    references.add_argument("--scenarios", type=Path, default=Path("scenarios"), help="folder of scenarios (default: scenarios)")
    references.add_argument("--results", type=Path, default=Path("results"), help="folder for the references (default: results)")
    references.set_defaults(handler=_references)

    info = commands.add_parser("info", help="describe an FMU: variables, causality, units, start values")
    info.add_argument("fmu", type=Path)
    info.set_defaults(handler=_info)

    sweep = commands.add_parser("sweep", help="run a parameter sweep of a scenario on Dask: runs/<id>.csv + summary.csv")
    sweep.add_argument("sweep", type=Path, help="sweep YAML file")
    sweep.add_argument("-o", "--output", type=_output_path, default=None,
                       help="output folder (default: the file's output:, else out/sweeps/<name>)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="Dask scheduler, e.g. tcp://host:8786 (default: scheduler: key, else a local 2-worker cluster)")
    sweep.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(handler=_sweep)

    actuations = commands.add_parser("actuations", help="the actuations side by side: run a sweep over "
                                     "'actuation' and the push force, write comparison.csv and comparison.png")
    actuations.add_argument("sweep", type=Path, help="sweep YAML whose axes are actuation and external_forces.0.force")
    actuations.add_argument("-o", "--output", type=Path, default=Path("out/actuations"),
                            help="folder of comparison.csv and comparison.png")
    actuations.add_argument("--runs", type=Path, default=None,
                            help="folder of the sweep's runs (default: the sweep's output:, else out/sweeps/<name>)")
    actuations.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler (default: local)")
    actuations.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    actuations.set_defaults(handler=_actuations)

    side = commands.add_parser("side-by-side", help="run scenarios and tabulate and plot their metrics side by side "
                               "(e.g. with and without stiffness control)")
    side.add_argument("scenarios", type=Path, nargs="+", help="scenario YAML files")
    side.add_argument("-o", "--output", type=Path, default=Path("out/side_by_side"),
                      help="folder for the runs, side_by_side.csv and side_by_side.png")
    side.set_defaults(handler=_side_by_side)

    capacity = commands.add_parser("capacity", help="end-point force polytopes (paper fig. 3) and stiffness of the "
                                   "leg at a posture, the planned stance or every recorded time")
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
    capacity.add_argument("-o", "--output", type=Path, default=None, help="folder (default: out/<stem>_capacity)")
    capacity.set_defaults(handler=_capacity)

    stiffness = commands.add_parser("stiffness", help="end-point stiffness under co-contraction: a pretension sweep "
                                    "with linear and progressive muscle springs")
    stiffness.add_argument("input", type=Path, help="scenario YAML or results CSV (its first posture)")
    stiffness.add_argument("--posture", action="append", metavar="HIP,KNEE,ANKLE", help="stance posture in rad instead")
    stiffness.add_argument("--pretension", default="0:200:21", help="START:STOP:NUM pretension of every pair, N")
    stiffness.add_argument("--K3", type=float, default=3e7, help="progressive spring term of the second law, N/m^3")
    stiffness.add_argument("-o", "--output", type=Path, default=Path("out/stiffness"), help="folder")
    stiffness.set_defaults(handler=_stiffness)
    return parser


def _terminate(signum, frame):
    raise Terminated("SIGTERM")


def main(argv: list[str] | None = None) -> int:
    """Exit codes: 0 ok, 1 a compare out of band or a failed sweep run, 2 a user mistake,
    130 interrupted (Ctrl-C), 143 terminated (SIGTERM); SIGTERM stops like Ctrl-C."""
    parser = _parser()
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        return args.handler(args)
    except UserError as error:
        if args.debug:
            raise
        print(f"cosim {args.command}: error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt as error:
        if args.debug:
            raise
        terminated = isinstance(error, Terminated)
        print(f"cosim {args.command}: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return 143 if terminated else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
