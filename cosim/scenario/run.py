"""Run a scenario: CSV of the recorded outputs plus a JSON sidecar describing the run.

The sidecar ``<csv>.json`` holds the validated scenario, the SHA-256 of the scenario file,
tool and dependency versions, the algorithm, step, units per column, wall time (of the
run, set-up of the components included, first-run compiles excluded), the compile time
apart, real-time factor (simulated s per wall-clock s) and ``status``: "completed" or
"ended early: ...". It is written whether the run completes or not; the partial results stay.
A ``.parquet`` output is written as Parquet instead of CSV (needs pyarrow).
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import logging
import platform
import time
from pathlib import Path

import cosim
from cosim.engine import ComponentError, CosimError, CsvWriter, Execution, ParquetWriter, ProgressBar, Recorder
from cosim.engine.group import library as native_stepper
from cosim.errors import UserError
from cosim.leg.jit import compiling

from .loader import Override, load_built
from .system import algorithm

PACKAGES = ("cosim", "fmpy", "numpy", "scipy", "rumoca", "casadi", "pydantic")


_log = logging.getLogger(__name__)


class RunFailed(UserError):
    """A run stopped by a component error; the CSV and the sidecar keep what was recorded
    (exit code 1: the scenario was valid, its run failed)."""

    exit_code = 1

    def __init__(self, message: str, cause: CosimError):
        super().__init__(message)
        self.cause = cause


class RunInterrupted(UserError):
    """Ctrl-C during a run; the results so far are kept."""

    exit_code = 130


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["cosim"] = cosim.__version__
    return out


def default_output(scenario_name: str) -> Path:
    return Path("out") / f"{scenario_name}.csv"


def sidecar_path(csv: Path) -> Path:
    return csv.with_name(csv.name + ".json")


def run_file(scenario_file: str | Path, output: str | Path | None = None, progress: bool | None = None,
             one_thread: bool = False, overrides: tuple[Override, ...] = (), results_format: str | None = None) -> dict:
    """Run the scenario file (with ``overrides``, see `loader.Override`); return the sidecar's
    content (``one_thread``: see `system.algorithm`). The first run on a machine compiles the
    leg's kernels and the native stepper (and builds the FMUs): that is logged and timed apart
    (``compile_time_s``), not in ``wall_time_s``. ``results_format`` "csv" | "parquet" (default:
    from the output's suffix) sets the suffix of ``output``. A component error or Ctrl-C ends the run with
    RunFailed / RunInterrupted, after the sidecar (status "ended early: ...") and the partial
    results are written."""
    scenario_file = Path(scenario_file)
    with compiling(on_first=lambda: _log.info("compiling leg kernels (first run only, cached next to cosim/leg)")) as clock:
        scenario, built, text = load_built(scenario_file, overrides)
        native_stepper()
        csv = Path(output) if output is not None else default_output(scenario.name)
        if results_format is not None:
            csv = csv.with_suffix(f".{results_format}")
        return _run(scenario_file, scenario, built, text, overrides, csv, progress, one_thread, clock)


def _run(scenario_file, scenario, built, text, overrides, csv, progress, one_thread, clock) -> dict:
    csv.parent.mkdir(parents=True, exist_ok=True)
    sink = ParquetWriter(csv) if csv.suffix == ".parquet" else CsvWriter(csv)
    recorder = Recorder(built.outputs, [sink], every=scenario.simulation.record_every)
    sim = scenario.simulation
    execution = Execution(built.system, algorithm(scenario, one_thread), sim.step, sim.start_time, sim.stop_time,
                          events=built.events,
                          observers=[recorder, ProgressBar(disable=None if progress is None else not progress)])
    meta = {
        "scenario_file": str(scenario_file),
        "scenario_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
        "overrides": [override.option for override in overrides],
        "scenario": scenario.model_dump(mode="json"),
        "versions": versions(),
        "fmus": {"drive": str(built.models.drive), "muscle": str(built.models.muscle)},
        "algorithm": sim.algorithm,
        "extrapolation": sim.extrapolation,
        "iterations": sim.iterations.model_dump() if sim.iterations else None,
        "one_thread": one_thread,
        "step": sim.step,
        "start_time": sim.start_time,
        "stop_time": sim.stop_time,
        "csv": str(csv),
        "components": [c.name for c in built.system.components],
    }
    compiled_before = clock.seconds
    start = time.perf_counter()
    failure: BaseException | None = None
    try:
        summary = execution.run()
        meta["status"] = "completed"
        meta["coupling"] = {k: v for k, v in vars(summary.coupling).items() if isinstance(v, (int, float))}
        meta["coupling"]["algebraic_loops"] = [vars(loop) for loop in summary.coupling.algebraic_loops]
        end_time = summary.end_time
    except BaseException as error:  # noqa: BLE001 - re-raised below after the sidecar
        failure = error
        end_time = execution.time_reached
        meta["status"] = "ended early: " + " ".join(f"{type(error).__name__}: {error}".split())
    compiled_during = clock.seconds - compiled_before
    wall = time.perf_counter() - start - compiled_during
    if clock.seconds:
        _log.info("compiled leg kernels in %.1f s (not in the run's wall time)", clock.seconds)
    meta["compile_time_s"] = clock.seconds
    meta["units"] = dict(recorder.units) if recorder.units else {}
    meta["end_time"] = end_time
    meta["wall_time_s"] = wall
    meta["real_time_factor"] = (end_time - sim.start_time) / wall if wall > 0 else None
    sidecar_path(csv).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    if isinstance(failure, KeyboardInterrupt):
        raise RunInterrupted(f"interrupted (partial results kept in {csv})") from None
    if isinstance(failure, CosimError):
        raise RunFailed(f"{failure.summary if isinstance(failure, ComponentError) else failure} "
                        f"(partial results kept in {csv})", failure) from failure
    if failure is not None:
        raise failure
    return meta
