"""The `cosim` command line: one sub-command per job, user mistakes reported in one line."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from cosim import __version__
from cosim.errors import UserError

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
    from cosim.scenario.run import default_output

    scenario, _, _ = load_built(args.scenario)
    output = args.output or default_output(scenario.name + "_monolithic")
    output.parent.mkdir(parents=True, exist_ok=True)
    times = monolithic.grid(scenario, scenario.simulation.step)
    table = monolithic.simulate(scenario, times)
    table.to_csv(output, index=False)
    print(f"{output}  (monolithic reference, scipy Radau, rtol {table.attrs['rtol']:g})")
    return 0


STRICT_EXIT = 3
"""`cosim run --strict`: the run completed with run-health warnings."""


def _run(args: argparse.Namespace) -> int:
    from cosim.scenario.health import report
    from cosim.scenario.run import run_file, sidecar_path

    if args.monolithic:
        return _run_monolithic(args)
    meta = run_file(args.scenario, args.output, progress=False if args.quiet else None,
                    one_thread=args.one_thread)
    print(f"{meta['csv']}  ({meta['status']}, {meta['end_time']:g} s simulated in "
          f"{meta['wall_time_s']:.2f} s wall, real-time factor {meta['real_time_factor']:.2f})")
    print(f"{sidecar_path(Path(meta['csv']))}")
    summary, warnings = report(meta["health"])
    print("\n".join(summary))
    for line in warnings:
        print(f"cosim run: {line}", file=sys.stderr)
    return STRICT_EXIT if args.strict and warnings else 0


def _convergence(args: argparse.Namespace) -> int:
    from cosim.scenario import convergence
    from cosim.scenario.loader import load_built

    scenario, _, _ = load_built(args.scenario)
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
    table, reference = convergence.study(scenario, steps, runs, tolerances)
    args.output.mkdir(parents=True, exist_ok=True)
    table.to_csv(args.output / "convergence.csv", index=False)
    reference.to_csv(args.output / "monolithic.csv", index=False)
    convergence.plot(table, args.output / "convergence.png")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(args.output / "convergence.csv")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from cosim.scenario.loader import load_built

    scenario, built, _ = load_built(args.scenario)
    print(f"{args.scenario}: ok ({scenario.leg}, {len(built.system.components)} components, "
          f"{len(built.system.links)} connections, {len(built.events)} events, "
          f"{len(built.outputs)} outputs)")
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
    run.add_argument("-o", "--output", type=Path, default=None,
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

    convergence = commands.add_parser("convergence", help="co-simulation error against the monolithic reference, per step and algorithm")
    convergence.add_argument("scenario", type=Path, help="scenario YAML file (stance leg)")
    convergence.add_argument("--steps", default="0.004,0.002,0.001,0.0005", help="communication steps in s, comma-separated")
    convergence.add_argument("--algorithms", default="jacobi,gauss_seidel",
                             help="comma-separated ALGORITHM[:EXTRAPOLATION], e.g. jacobi,jacobi:1,gauss_seidel")
    convergence.add_argument("--tolerances", default="",
                             help="also run error-controlled variable steps at these relative tolerances, comma-separated")
    convergence.add_argument("--stop-time", type=float, default=None, help="shorter horizon in s (default: the scenario's)")
    convergence.add_argument("-o", "--output", type=Path, default=Path("out/convergence"), help="folder for the table and plot")
    convergence.set_defaults(handler=_convergence)

    validate = commands.add_parser("validate", help="check a scenario (and its FMU names) without running it")
    validate.add_argument("scenario", type=Path, help="scenario YAML file")
    validate.set_defaults(handler=_validate)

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
    sweep.add_argument("-o", "--output", type=Path, default=None,
                       help="output folder (default: the file's output:, else out/sweeps/<name>)")
    sweep.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="Dask scheduler, e.g. tcp://host:8786 (default: scheduler: key, else a local 2-worker cluster)")
    sweep.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    sweep.set_defaults(handler=_sweep)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except UserError as error:
        if args.debug:
            raise
        print(f"cosim {args.command}: error: {error}", file=sys.stderr)
        return error.exit_code
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"cosim {args.command}: interrupted", file=sys.stderr)
        return 130
