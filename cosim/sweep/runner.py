"""Running a sweep: one Dask task per run, results gathered into one summary table.

Each task runs one scenario in a worker process (`run_task`): it writes the resolved
scenario to ``runs/<id>.yaml``, runs it with ``cosim.scenario.run.run_file`` into
``runs/<id>.csv`` (+ ``.csv.json`` sidecar), computes the metrics from that CSV and returns
a small dict (status, error, metrics), never the data. The FMUs were built beforehand in
the client and are named explicitly in the YAML, so workers never build.

A run is done when its CSV exists and its sidecar says ``"status": "completed"``; a re-run
reuses those (metrics recomputed from the CSV, in the client) and redoes the others.
"""

from __future__ import annotations

import json
import math
import os
import time
import uuid
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from cosim.compare import read_results
from cosim.scenario.run import sidecar_path

from . import metrics as metrics_
from .config import Plan, Run, one_line, run_yaml


def csv_path(folder: Path, run: str) -> Path:
    return Path(folder) / f"{run}.csv"


def is_done(folder: Path, run: str) -> bool:
    csv = csv_path(folder, run)
    try:
        return csv.exists() and json.loads(sidecar_path(csv).read_text(encoding="utf-8")).get("status") == "completed"
    except (OSError, ValueError):
        return False


def push_start(run: Run) -> float:
    s = run.scenario
    return min((p.start for p in s.external_forces), default=s.simulation.start_time)


def v_max(run: Run, default: float) -> float:
    return float(run.scenario.motor.get("V_max", default))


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
    except Exception as error:  # noqa: BLE001 - reported with the run's parameters
        result.update(status="failed", error=one_line(error))
    else:
        table = read_results(csv)
        result["metrics"] = metrics_.compute(table, task["push_start"], task["v_max"], task["metrics"])
    result["wall_time_s"] = time.perf_counter() - start
    return result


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


def _tasks(plan: Plan) -> tuple[dict[str, dict], dict[str, dict]]:
    """(to run, reused) by run id; a run id shared by several combinations runs once."""
    todo, reused = {}, {}
    for run in plan.runs:
        if run.status != "pending" or run.id in todo or run.id in reused:
            continue
        if is_done(plan.runs_dir, run.id):
            table = read_results(csv_path(plan.runs_dir, run.id))
            reused[run.id] = {"id": run.id, "status": "completed", "error": "", "reused": True,
                              "metrics": metrics_.compute(table, push_start(run), v_max(run, plan.v_max_default),
                                                          plan.metrics)}
        else:
            todo[run.id] = {"id": run.id, "folder": str(plan.runs_dir), "yaml": run_yaml(run.scenario, plan.fmus),
                            "push_start": push_start(run), "v_max": v_max(run, plan.v_max_default),
                            "metrics": list(plan.metrics)}
    return todo, reused


def _progress(total: int, progress: bool | None):
    from tqdm import tqdm

    return tqdm(total=total, desc="sweep", unit="run", disable=None if progress is None else not progress)


def execute(plan: Plan, scheduler: str | None = None, progress: bool | None = None, serial: bool = False,
            n_workers: int = 2) -> SweepResult:
    """Run the plan's pending runs: on the Dask scheduler at `scheduler`, else on a new
    local cluster of `n_workers` processes (one thread each); `serial`: in this process,
    one after the other (benchmarks, debugging). Writes and returns the summary."""
    todo, results = _tasks(plan)
    reused = len(results)
    plan.runs_dir.mkdir(parents=True, exist_ok=True)
    with _progress(len(todo), progress) as bar:
        if serial:
            for run, task in todo.items():
                results[run] = run_task(task)
                bar.update()
        elif todo:
            from distributed import Client, LocalCluster, as_completed

            with ExitStack() as stack:
                if scheduler:
                    client = stack.enter_context(Client(scheduler))
                else:
                    cluster = stack.enter_context(LocalCluster(n_workers=n_workers, threads_per_worker=1,
                                                               processes=True, dashboard_address=":0"))
                    client = stack.enter_context(Client(cluster))
                token = uuid.uuid4().hex[:8]
                futures = {client.submit(run_task, task, key=f"cosim-run-{run}-{token}", pure=False): run
                           for run, task in todo.items()}
                for future in as_completed(futures):
                    run = futures[future]
                    try:
                        results[run] = future.result()
                    except Exception as error:  # noqa: BLE001 - a lost worker, an unpicklable error...
                        results[run] = {"id": run, "status": "failed", "error": one_line(error), "metrics": {}}
                    bar.update()
    table = summary_table(plan, results)
    summary = plan.output / "summary.csv"
    table.to_csv(summary, index=False)
    return SweepResult(table, summary, len(todo), reused)


def _cell(value):
    """A parameter value for the table: numbers as they are, anything else as JSON."""
    if isinstance(value, (int, float, str, bool)) or value is None:
        return value
    return json.dumps(value)


def summary_table(plan: Plan, results: dict[str, dict]) -> pd.DataFrame:
    """One row per run: run id, parameters, status, metrics, reused, error, csv."""
    rows = []
    for run in plan.runs:
        row = {"run": run.id}
        row.update({key: _cell(value) for key, value in run.params.items()})
        result = results.get(run.id, {"status": run.status, "error": run.error, "metrics": {}})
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
