"""Running a sweep: one Dask task per run, results gathered into one summary table.

Each task runs one scenario in a worker process (`run_task`): it writes the resolved
scenario to ``runs/<id>.yaml``, runs it with ``cosim.scenario.run.run_file`` into
``runs/<id>.csv`` (+ ``.csv.json`` sidecar), computes the metrics from that CSV and returns
a small dict (status, error, metrics), never the data. The FMUs were built beforehand in
the client and are named explicitly in the YAML, so workers never build.

A run is done when its CSV exists and its sidecar says ``"status": "completed"`` (or
"terminated by ...": an FMU ended it cleanly); a re-run reuses those (metrics recomputed from
the CSV, in the client) and redoes the others. A run's id hashes its scenario, the FMU and
SSP files it reads and cosim's sources (`config.run_id`), so a rebuilt FMU or changed code is
a new run.

Ctrl-C (or SIGTERM) stops a sweep within seconds and quietly: the local cluster's worker
processes are started with SIGINT ignored (a terminal's Ctrl-C reaches its whole process
group), the client cancels what is left, shuts the cluster down with Dask's logging
silenced, and writes the summary of what finished (the rest "not run").
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import os
import signal
import sys
import threading
import time
import uuid
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cosim.compare import read_results
from cosim.errors import Terminated, UserError
from cosim.progress import bar as progress_bar
from cosim.scenario.quantities import magnitude
from cosim.scenario.run import OutputError, RunInterrupted, RunTerminated, lock_path, one_line, sidecar_path
from cosim.scenario.schema import Scenario

from . import metrics as metrics_
from .config import Plan, Run, run_yaml


def csv_path(folder: Path, run: str) -> Path:
    return Path(folder) / f"{run}.csv"


def is_done(folder: Path, run: str) -> bool:
    """True if the run's CSV exists and its sidecar says it completed or an FMU ended it
    ("terminated by <component> at t=... s": a clean end, which a re-run would repeat)."""
    csv = csv_path(folder, run)
    try:
        status = json.loads(sidecar_path(csv).read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError):
        return False
    return csv.exists() and isinstance(status, str) and (status == "completed" or status.startswith("terminated by "))


def push_start(run: Run) -> float:
    """The first push's start (s), for the leg metrics; a system run's start time."""
    s = run.scenario
    pushes = s.external_forces if isinstance(s, Scenario) else ()
    return min((p.start for p in pushes), default=s.simulation.start_time)


def v_max(run: Run, default: float | None) -> float:
    """The drives' supply voltage (V), for the leg metrics; NaN for a system run."""
    return magnitude(run.scenario.motor.get("V_max", default), "V") if isinstance(run.scenario, Scenario) else math.nan


def run_task(task: dict) -> dict:
    """Run one scenario (in a worker process); return status, error and metrics."""
    from cosim.scenario.run import run_file

    folder = Path(task["folder"])
    folder.mkdir(parents=True, exist_ok=True)
    scenario_file = folder / f"{task['id']}.yaml"
    scenario_file.write_text(task["yaml"], encoding="utf-8")
    csv = csv_path(folder, task["id"])
    result = {"id": task["id"], "status": "completed", "error": "", "metrics": {}, "pid": os.getpid()}
    start = time.perf_counter()
    try:
        run_file(scenario_file, csv, progress=False, one_thread=True)
    except (RunInterrupted, RunTerminated):
        raise  # the sweep stops (serial mode: this process got the Ctrl-C)
    except Exception as error:  # noqa: BLE001 - reported with the run's parameters
        result.update(status="failed", error=one_line(error))
    else:
        table = read_results(csv)
        result["metrics"] = metrics_.compute(table, task["push_start"], task["v_max"], task["metrics"])
    result["wall_time_s"] = time.perf_counter() - start
    return result


TRACKER_QUIET = "ignore::UserWarning:multiprocessing.resource_tracker"


class SchedulerError(UserError):
    """A Dask scheduler address that does not answer or is not an address (exit code 2)."""

    exit_code = 2


class SweepInterrupted(UserError):
    """Ctrl-C (exit code 130) or SIGTERM (143) during a sweep; the summary of what finished is written."""

    def __init__(self, message: str, exit_code: int) -> None:
        super().__init__(message)
        self.exit_code = exit_code


@contextmanager
def _signal_ignored(signum: int):
    """`signum` ignored in this block (processes started here inherit that); main thread only."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signum, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signum, previous)


@contextmanager
def _logging_silenced():
    """No log lines (Dask's) while a cluster is torn down mid-work (closed comms, killed workers)."""
    logging.disable(logging.CRITICAL)
    try:
        yield
    finally:
        logging.disable(logging.NOTSET)


def _stop_workers(cluster, timeout: float = 0.5) -> None:
    """Close the local cluster's worker processes now, killing a busy one after `timeout` s
    (Dask's own close waits 4 s for the run in progress)."""
    async def close_all():
        await asyncio.gather(*(worker.close(timeout=timeout) for worker in list(cluster.workers.values())),
                             return_exceptions=True)

    cluster.sync(close_all)


@dataclass
class SweepResult:
    table: pd.DataFrame
    summary_csv: Path
    ran: int
    reused: int

    @property
    def counts(self) -> dict[str, int]:
        return self.table["status"].value_counts().to_dict()

    @property
    def ok(self) -> bool:
        return bool((self.table["status"] == "completed").all())


def _completed(plan: Plan, run: Run) -> dict:
    """The result of a run completed on disk, its metrics computed here from its CSV."""
    table = read_results(csv_path(plan.runs_dir, run.id))
    return {"id": run.id, "status": "completed", "error": "",
            "metrics": metrics_.compute(table, push_start(run), v_max(run, plan.v_max_default), plan.metrics)}


def _tasks(plan: Plan) -> tuple[dict[str, dict], dict[str, dict]]:
    """(to run, reused) by run id; a run id shared by several combinations runs once."""
    todo, reused = {}, {}
    for run in plan.runs:
        if run.status != "pending" or run.id in todo or run.id in reused:
            continue
        if is_done(plan.runs_dir, run.id):
            reused[run.id] = dict(_completed(plan, run), reused=True)
        else:
            todo[run.id] = {"id": run.id, "folder": str(plan.runs_dir), "yaml": run_yaml(run.scenario, plan.fmus),
                            "push_start": push_start(run), "v_max": v_max(run, plan.v_max_default),
                            "metrics": list(plan.metrics)}
    return todo, reused


def execute(plan: Plan, scheduler: str | None = None, progress: bool | None = None, serial: bool = False,
            n_workers: int = 2) -> SweepResult:
    """Run the plan's pending runs: on the Dask scheduler at `scheduler`, else on a new
    local cluster of `n_workers` processes (one thread each); `serial`: in this process,
    one after the other (benchmarks, debugging). Writes and returns the summary."""
    todo, results = _tasks(plan)
    reused = len(results)
    try:
        plan.runs_dir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"output folder {plan.output}: cannot create {plan.runs_dir}: {error.strerror}") from None
    stopped: KeyboardInterrupt | None = None
    with progress_bar(len(todo), "sweep", "run", progress) as bar:
        try:
            if serial:
                for run, task in todo.items():
                    results[run] = run_task(task)
                    bar.update()
            elif todo:
                _on_dask(todo, results, scheduler, n_workers, bar)
        except (KeyboardInterrupt, RunInterrupted, RunTerminated) as error:
            stopped = error
    if stopped is not None:  # runs that completed while the sweep was stopping count too
        for run in plan.runs:
            if run.id in todo and run.id not in results and is_done(plan.runs_dir, run.id):
                results[run.id] = _completed(plan, run)
        _remove_partial_files(plan.runs_dir, todo.keys() - results.keys())
    table = summary_table(plan, results, stopped=stopped is not None)
    summary = plan.output / "summary.csv"
    partial = summary.with_name(f".summary.csv.{os.getpid()}.tmp")  # renamed into place: never half-written
    table.to_csv(partial, index=False)
    os.replace(partial, summary)
    if stopped is not None:
        terminated = isinstance(stopped, (Terminated, RunTerminated))
        finished = sum(1 for r in results.values() if not r.get("reused"))
        raise SweepInterrupted(f"{'terminated' if terminated else 'interrupted'} after {finished} of {len(todo)} "
                               f"runs (summary of what finished in {summary})", 143 if terminated else 130)
    return SweepResult(table, summary, len(todo), reused)


def _on_dask(todo: dict[str, dict], results: dict[str, dict], scheduler: str | None, n_workers: int, bar) -> None:
    """Run the tasks on Dask, results into `results` as they come; on Ctrl-C cancel the rest,
    shut the cluster down quietly and re-raise."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    with ExitStack() as stack:
        if scheduler:
            try:
                client = stack.enter_context(Client(scheduler))
            except (OSError, ValueError) as error:  # unreachable, or not an address
                raise SchedulerError(f"scheduler {scheduler}: {' '.join(str(error).split())}") from None
        else:
            # A worker killed mid-run leaves its semaphores to multiprocessing's resource tracker,
            # which frees them and says so on stderr; the tracker takes this process's -W options.
            if TRACKER_QUIET not in sys.warnoptions:
                sys.warnoptions.append(TRACKER_QUIET)
            with _signal_ignored(signal.SIGINT):  # the worker processes inherit it
                cluster = stack.enter_context(LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                                           dashboard_address=":0", silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
        token = uuid.uuid4().hex[:8]
        futures = {client.submit(run_task, task, key=f"cosim-run-{run}-{token}", pure=False): run
                   for run, task in todo.items()}
        try:
            for future in as_completed(futures):
                run = futures[future]
                try:
                    results[run] = future.result()
                except Exception as error:  # noqa: BLE001 - a lost worker, an unpicklable error...
                    results[run] = {"id": run, "status": "failed", "error": one_line(error), "metrics": {}}
                bar.update()
        except KeyboardInterrupt:
            stack.enter_context(_signal_ignored(signal.SIGINT))  # a second Ctrl-C does not cut the shutdown
            stack.enter_context(_logging_silenced())
            client.cancel(list(futures), force=True)
            if cluster is not None:
                _stop_workers(cluster)
            raise


def _remove_partial_files(folder: Path, runs) -> None:
    """Temporary and lock files of the runs a stopped sweep cut short (their worker was killed)."""
    for run in runs:
        for leftover in (*folder.glob(f".{run}.csv.*.tmp"), lock_path(csv_path(folder, run))):
            leftover.unlink(missing_ok=True)


def _cell(value):
    """A parameter value for the table: numbers as they are, anything else as JSON."""
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    return json.dumps(value)


def summary_table(plan: Plan, results: dict[str, dict], stopped: bool = False) -> pd.DataFrame:
    """One row per run: run id, parameters, status, metrics, reused, error, csv; `stopped`:
    the sweep was interrupted, and the runs without a result are "not run"."""
    rows = []
    for run in plan.runs:
        row = {"run": run.id}
        row.update({key: _cell(value) for key, value in run.params.items()})
        status = "not run" if stopped and run.status == "pending" else run.status
        result = results.get(run.id, {"status": status, "error": run.error, "metrics": {}})
        row["status"] = result["status"]
        for name in plan.metrics:
            row[name] = result["metrics"].get(name, math.nan)
        row["reused"] = bool(result.get("reused", False))
        row["error"] = result["error"]
        csv = csv_path(plan.runs_dir, run.id)
        row["csv"] = str(csv) if run.status == "pending" and csv.exists() else ""
        rows.append(row)
    return pd.DataFrame(rows)


def format_table(table: pd.DataFrame, width: int = 60) -> str:
    """The summary for the terminal (errors cut to `width` characters, no CSV paths)."""
    shown = table.drop(columns=["csv"]).copy()
    shown["error"] = [e if len(e) <= width else e[: width - 3] + "..." for e in shown["error"]]
    return shown.to_string(index=False, float_format=lambda v: f"{v:.4g}")
