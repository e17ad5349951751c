"""Run a scenario: CSV of the recorded outputs plus a JSON sidecar describing the run.

The sidecar ``<csv>.json`` holds the validated scenario, the SHA-256 of the scenario file,
tool and dependency versions, the algorithm, step, units per column, the parameters in
effect of a leg scenario (``parameters``: every MotorDrive and Muscle FMU parameter, each
muscle's gains), wall time (of the run, set-up of the components included, first-run
compiles excluded), the compile time apart (``compile_time_s``), the command-line
``overrides``, real-time factor (simulated s per wall-clock s), ``status``:
"completed", "terminated by <component> at t=... s" (an FMU ended the run, see `Execution`)
or "ended early: ...", and ``health`` (`health.summary`: how physical the run
was, its warnings).
It is written whether the run completes or not; the partial CSV stays. A ``.parquet``
output is written as Parquet instead of CSV (needs pyarrow).

Both files are written under temporary names in the output's folder and renamed into place
when the run ends (completed, failed or interrupted), so a reader never sees a half-written
file; while a run writes, it holds an exclusive lock on ``<csv>.lock`` and a second run
writing the same output fails at once. An output that is a folder, lies under a file,
cannot be written, or would overwrite an input (the scenario, an FMU) is refused up front.
"""

from __future__ import annotations

import fcntl
import hashlib
import importlib.metadata
import json
import logging
import os
import platform
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import cosim
from cosim.engine import ComponentError, CosimError, CsvWriter, Execution, FmuComponent, ParquetWriter, ProgressBar, Recorder
from cosim.engine.group import library as native_stepper
from cosim.engine.variables import Causality
from cosim.errors import Terminated, UserError
from cosim.leg.jit import compiling
from cosim.toolchain.builder import fmu_dir

from . import health
from .loader import Override, load_built
from .system import Built
from .systems import engine_algorithm

PACKAGES = ("cosim", "fmpy", "numpy", "scipy", "rumoca", "casadi", "pydantic")


_log = logging.getLogger(__name__)


def kernel_cache() -> str:
    """The folder the leg's numba kernels are cached in (`cosim.leg.jit` sets it as numba's
    process-wide ``CACHE_DIR``: ``cosim/leg/__pycache__/leg-kernels-<hash>``, or under
    ``$NUMBA_CACHE_DIR``)."""
    import numba

    return numba.config.CACHE_DIR


class RunFailed(UserError):
    """A run stopped by a component error; the CSV and the sidecar keep what was recorded
    (exit code 1: the scenario was valid, its run failed)."""

    exit_code = 1

    def __init__(self, message: str, cause: CosimError):
        super().__init__(message)
        self.cause = cause


def one_line(error: BaseException) -> str:
    """'Type: message' on one line (a failed run: its cause); an FMU's captured log is left out."""
    if isinstance(error, RunFailed):
        error = error.cause
    text = error.summary if isinstance(error, ComponentError) else str(error)
    return " ".join(f"{type(error).__name__}: {text}".split())


class RunInterrupted(UserError):
    """Ctrl-C during a run; the results so far are kept."""

    exit_code = 130


class RunTerminated(UserError):
    """SIGTERM during a run; the results so far are kept, as for Ctrl-C."""

    exit_code = 143


class OutputError(UserError):
    """An output path that cannot or must not be written (exit code 2)."""

    exit_code = 2


def versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["cosim"] = cosim.__version__
    return out


def parameters_in_effect(scenario, built) -> dict:
    """What the run used, for captions and reports: every MotorDrive and Muscle parameter
    (the FMU's default under the scenario's override, in the FMU's unit) and each simulated
    muscle's PD gains in the paper's units (V/mm, V.s/mm)."""
    found = {}
    for component in built.system.components:
        if isinstance(component, FmuComponent):
            for key, path, overrides in (("motor", built.models.drive, scenario.motor),
                                         ("muscle", built.models.muscle, scenario.muscle)):
                if component.path == path and key not in found:
                    found[key] = {name: overrides.get(name, v.start) for name, v in component.variables.items()
                                  if v.causality is Causality.PARAMETER and name not in ("Kp", "Kd")}
    found["gains"] = {m: scenario.gains_of(m).model_dump() for m in scenario.used_muscles}
    return found


def default_output(scenario_name: str) -> Path:
    return Path("out") / f"{scenario_name}.csv"


def sidecar_path(csv: Path) -> Path:
    return csv.with_name(csv.name + ".json")


def _same(a: Path, b: Path) -> bool:
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_output(csv: Path, inputs: Iterable[Path]) -> None:
    """Refuse an output path that is a folder or would overwrite one of `inputs`, through
    the CSV, its sidecar or its lock file."""
    if csv.is_dir():
        raise OutputError(f"-o {str(csv)!r}: is a folder; give a file name such as {csv / 'results.csv'}")
    for written in (csv, sidecar_path(csv), lock_path(csv)):
        for given in inputs:
            if _same(written, Path(given)):
                raise OutputError(f"-o {csv}: would overwrite the input {given}")


def run_inputs(scenario_file: Path, built) -> list[Path]:
    """Files a run reads and must never overwrite: the scenario, its FMUs and every
    project FMU in fmus/."""
    return [scenario_file, *map(Path, built.fmu_files.values()), *sorted(fmu_dir().glob("*.fmu"))]


def lock_path(csv: Path) -> Path:
    return csv.with_name(csv.name + ".lock")


@contextmanager
def output_lock(csv: Path) -> Iterator[None]:
    """Hold an exclusive lock on <csv>.lock (fcntl.flock) while writing `csv`; another
    holder is an OutputError. The lock file is removed on release."""
    path = lock_path(csv)
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as error:
            raise OutputError(f"-o {csv}: cannot write in {csv.parent}: {error.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputError(f"{csv}: another cosim run is writing it (it holds {path}); "
                              "wait for it or choose another -o") from None
        try:
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                break  # not removed by a holder that released it meanwhile
        except FileNotFoundError:
            pass
        os.close(fd)
    try:
        yield
    finally:
        os.unlink(path)
        os.close(fd)


def output_folder(csv: Path) -> None:
    """Create the output's folder; a path under a file, or one that cannot be created, is an OutputError."""
    above = next((p for p in (csv.parent, *csv.parent.parents) if p.exists()), None)
    if above is not None and not above.is_dir():
        raise OutputError(f"-o {csv}: {above} is a file, not a folder")
    try:
        csv.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"-o {csv}: cannot create the folder {csv.parent}: {error.strerror}") from None


def _temporary(csv: Path, suffix: str) -> Path:
    """A new empty file next to `csv` (same file system, so that it can be renamed onto it)."""
    try:
        fd, name = tempfile.mkstemp(prefix=f".{csv.name}.", suffix=suffix, dir=csv.parent)
    except OSError as error:
        raise OutputError(f"-o {csv}: cannot write in {csv.parent}: {error.strerror}") from None
    os.close(fd)
    os.chmod(name, 0o644)  # mkstemp's 0600 would hide the results from other users
    return Path(name)


def failure_line(error: CosimError) -> str:
    """The cause of a failed run on one line: a component's error with the last message
    its FMU logged (often the only place the cause is named, e.g. a failed instantiation)."""
    if not isinstance(error, ComponentError):
        return " ".join(str(error).split())
    last = f"; FMU log: {' '.join(error.log[-1].split())}" if error.log else ""
    return error.summary + last


def run_file(scenario_file: str | Path, output: str | Path | None = None, progress: bool | None = None,
             one_thread: bool = False, warn: Callable[[str], None] | None = None,
             overrides: tuple[Override, ...] = (), results_format: str | None = None) -> dict:
    """Run the scenario file (with ``overrides``, see `loader.Override`); return the sidecar's
    content (``one_thread``: see `system.algorithm`; ``warn`` is called with each of the
    scenario's numerical warnings before the run, which the sidecar records too). The first
    run on a machine compiles the leg's kernels and the native stepper (and builds the FMUs):
    that is logged and timed apart (``compile_time_s``), not in ``wall_time_s``.
    ``results_format`` "csv" | "parquet" (default: from the output's suffix) sets the suffix of
    ``output``. A component error, Ctrl-C or SIGTERM ends the run with RunFailed /
    RunInterrupted / RunTerminated, after the sidecar (status "ended early: ...") and the
    partial results are written. A bad output path is an OutputError."""
    scenario_file = Path(scenario_file)
    with compiling(on_first=lambda: _log.info("compiling leg kernels (first run only) into %s", kernel_cache())) as clock:
        scenario, built, text = load_built(scenario_file, overrides)
        native_stepper()
        return _run_to(scenario_file, scenario, built, text, output, progress, one_thread, warn, overrides,
                       results_format, clock)


def _run_to(scenario_file, scenario, built, text, output, progress, one_thread, warn, overrides, results_format,
            clock) -> dict:
    for warning in built.warnings if warn else ():
        warn(warning)
    csv = Path(output) if output is not None else default_output(scenario.name)
    if results_format is not None:
        csv = csv.with_suffix(f".{results_format}")
    check_output(csv, run_inputs(scenario_file, built))
    output_folder(csv)
    with output_lock(csv):
        partial, sidecar = _temporary(csv, ".csv.tmp"), _temporary(csv, ".json.tmp")
        try:
            meta, failure = _run(scenario_file, scenario, built, text, csv, partial, progress, one_thread, clock)
            meta["overrides"] = [override.option for override in overrides]
            sidecar.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
            recorded = partial.stat().st_size > 0
            if recorded:  # the recorder began: keep what it wrote, end marker included
                os.replace(partial, csv)
            os.replace(sidecar, sidecar_path(csv))
        finally:
            for leftover in (partial, sidecar):
                leftover.unlink(missing_ok=True)
    kept = (f" (partial results kept in {csv})" if recorded
            else f" (nothing recorded; the run is described in {sidecar_path(csv)})")
    if isinstance(failure, Terminated):
        raise RunTerminated(f"terminated{kept}") from None
    if isinstance(failure, KeyboardInterrupt):
        raise RunInterrupted(f"interrupted{kept}") from None
    if isinstance(failure, CosimError):
        raise RunFailed(f"{failure_line(failure)}{kept}", failure) from failure
    if failure is not None:
        raise failure
    return meta


def _run(scenario_file: Path, scenario, built, text: str, csv: Path, partial: Path, progress: bool | None,
         one_thread: bool, clock) -> tuple[dict, BaseException | None]:
    """Run the built scenario recording into `partial` (Parquet if `csv` ends in .parquet):
    (sidecar content, the error that ended it early or None); ``clock``: `jit.compiling`'s."""
    sink = ParquetWriter(partial) if csv.suffix == ".parquet" else CsvWriter(partial)
    recorder = Recorder(built.outputs, [sink], every=scenario.simulation.record_every)
    watched = health.watches(built.system)
    statistics = health.observer(watched)
    sim = scenario.simulation
    execution = Execution(built.system, engine_algorithm(sim, one_thread, built.watch), sim.step, sim.start_time,
                          sim.stop_time,
                          events=built.events,
                          observers=[recorder, statistics,
                                     ProgressBar(disable=None if progress is None else not progress)])
    meta = {
        "scenario_file": str(scenario_file),
        "scenario_sha256": hashlib.sha256(text.encode("utf-8")).hexdigest(),
        "scenario": scenario.model_dump(mode="json"),
        "versions": versions(),
        "fmus": {name: str(path) for name, path in built.fmu_files.items()},
        "algorithm": sim.algorithm,
        "extrapolation": sim.extrapolation,
        "iterations": sim.iterations.model_dump() if sim.iterations else None,
        "one_thread": one_thread,
        "step": sim.step,
        "start_time": sim.start_time,
        "stop_time": sim.stop_time,
        "csv": str(csv),
        "components": [c.name for c in built.system.components],
        "warnings": list(built.warnings),
        "parameters": parameters_in_effect(scenario, built) if isinstance(built, Built) else None,
    }
    compiled_before = clock.seconds
    start = time.perf_counter()
    failure: BaseException | None = None
    coupling = None
    try:
        summary = execution.run()
        coupling = summary.coupling
        meta["status"] = summary.terminated or "completed"
        meta["coupling"] = {k: v for k, v in vars(summary.coupling).items() if isinstance(v, (int, float))}
        meta["coupling"]["algebraic_loops"] = [vars(loop) for loop in summary.coupling.algebraic_loops]
        end_time = summary.end_time
    except BaseException as error:  # noqa: BLE001 - re-raised by run_file after the sidecar
        failure = error
        end_time = execution.time_reached
        meta["status"] = "ended early: " + " ".join(f"{type(error).__name__}: {error}".split())
    wall = time.perf_counter() - start - (clock.seconds - compiled_before)
    if clock.seconds:
        _log.info("compiled leg kernels in %.1f s (not in the run's wall time)", clock.seconds)
    meta["compile_time_s"] = clock.seconds
    meta["units"] = dict(recorder.units) if recorder.units else {}
    meta["end_time"] = end_time
    meta["wall_time_s"] = wall
    meta["real_time_factor"] = (end_time - sim.start_time) / wall if wall > 0 else None
    if statistics.duration > 0:
        meta["health"] = health.summary(watched, statistics, coupling)
    return meta, failure
