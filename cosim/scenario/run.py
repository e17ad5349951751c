"""Run a scenario: CSV of the recorded outputs plus a JSON sidecar describing the run.

The sidecar ``<csv>.json`` holds the validated scenario, the SHA-256 of the scenario file,
tool and dependency versions, the algorithm, step, units per column, wall time, real-time
factor (simulated s per wall-clock s), ``status``: "completed" or "ended early: ...", and
``health`` (`health.summary`: how physical the run was, its warnings).
It is written whether the run completes or not; the partial CSV stays.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import platform
import time
from pathlib import Path

import cosim
from cosim.engine import ComponentError, CosimError, CsvWriter, Execution, ProgressBar, Recorder
from cosim.errors import UserError

from . import health
from .loader import load_built
from .system import algorithm

PACKAGES = ("cosim", "fmpy", "numpy", "scipy", "rumoca", "casadi", "pydantic")


class RunFailed(UserError):
    """A run stopped by a component error; the CSV and the sidecar keep what was recorded."""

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
             one_thread: bool = False) -> dict:
    """Run the scenario file; return the sidecar's content (``one_thread``: see
    `system.algorithm`). A component error or Ctrl-C
    ends the run with RunFailed / RunInterrupted, after the sidecar (status "ended early: ...")
    and the partial CSV are written."""
    scenario_file = Path(scenario_file)
    scenario, built, text = load_built(scenario_file)
    csv = Path(output) if output is not None else default_output(scenario.name)
    csv.parent.mkdir(parents=True, exist_ok=True)
    recorder = Recorder(built.outputs, [CsvWriter(csv, flush_every=100)], every=scenario.simulation.record_every)
    watched = health.watches(built.system)
    statistics = health.observer(watched)
    sim = scenario.simulation
    execution = Execution(built.system, algorithm(scenario, one_thread), sim.step, sim.start_time, sim.stop_time,
                          events=built.events,
                          observers=[recorder, statistics,
                                     ProgressBar(disable=None if progress is None else not progress)])
    meta = {
        "scenario_file": str(scenario_file),
        "scenario_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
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
    start = time.perf_counter()
    failure: BaseException | None = None
    coupling = None
    try:
        summary = execution.run()
        coupling = summary.coupling
        meta["status"] = "completed"
        meta["coupling"] = {k: v for k, v in vars(summary.coupling).items() if isinstance(v, (int, float))}
        meta["coupling"]["algebraic_loops"] = [vars(loop) for loop in summary.coupling.algebraic_loops]
        end_time = summary.end_time
    except BaseException as error:  # noqa: BLE001 - re-raised below after the sidecar
        failure = error
        end_time = execution.time_reached
        meta["status"] = "ended early: " + " ".join(f"{type(error).__name__}: {error}".split())
    wall = time.perf_counter() - start
    meta["units"] = dict(recorder.units) if recorder.units else {}
    meta["end_time"] = end_time
    meta["wall_time_s"] = wall
    meta["real_time_factor"] = (end_time - sim.start_time) / wall if wall > 0 else None
    if statistics.duration > 0:
        meta["health"] = health.summary(watched, statistics, coupling)
    sidecar_path(csv).write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    if isinstance(failure, KeyboardInterrupt):
        raise RunInterrupted(f"interrupted (partial results kept in {csv})") from None
    if isinstance(failure, CosimError):
        raise RunFailed(f"{failure.summary if isinstance(failure, ComponentError) else failure} "
                        f"(partial results kept in {csv})", failure) from failure
    if failure is not None:
        raise failure
    return meta
