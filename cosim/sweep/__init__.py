"""cosim.sweep: parameter sweeps over a scenario, each run an independent co-simulation
executed on Dask (a local 2-process cluster by default, or an existing scheduler).

    plan = load("scenarios/sweeps/push.yaml")     # every run generated and validated
    result = execute(plan)                        # runs/<id>.csv (+ sidecar), summary.csv
    print(format_table(result.table))

``config`` reads the sweep file, ``metrics`` computes a run's summary metrics from its
CSV, ``runner`` runs the tasks and gathers the summary.
"""

from .config import Plan, Range, Run, Sweep, load
from .metrics import METRICS
from .runner import SweepResult, execute, format_table

__all__ = ["METRICS", "Plan", "Range", "Run", "Sweep", "SweepResult", "execute", "format_table", "load"]
