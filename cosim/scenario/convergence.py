"""`cosim convergence`: how far co-simulation results are from the monolithic reference.

The scenario is co-simulated at several communication steps h with each algorithm, and
compared on the grid of the largest h with the monolithic solution (`monolithic.simulate`):
the error of a run is the largest deviation over time of the hip position (m), of the joint
angles (rad) and of the muscle forces (N). The observed order between two steps is
log(e(h1) / e(h2)) / log(h1 / h2). Writes a table (CSV) and a log-log plot.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.engine import Execution, Recorder, Table

from . import monolithic
from .schema import Scenario
from .system import algorithm, build

ALGORITHMS = ("jacobi", "gauss_seidel")


@dataclass(frozen=True)
class Run:
    algorithm: str
    extrapolation: int
    step: float


def _with_simulation(scenario: Scenario, **changes) -> Scenario:
    return scenario.model_copy(update={"simulation": scenario.simulation.model_copy(update=changes)})


def cosimulate(scenario: Scenario, signals: list[str], grid_step: float) -> tuple[pd.DataFrame, float]:
    """(results of ``signals`` on the grid start + k * grid_step, wall time s)."""
    built = build(scenario)
    sim = scenario.simulation
    every = round(grid_step / sim.step)
    table = Table()
    recorder = Recorder(signals, [table], every=every)
    execution = Execution(built.system, algorithm(scenario), sim.step, sim.start_time, sim.stop_time,
                          events=built.events, observers=[recorder])
    start = time.perf_counter()
    execution.run()
    wall = time.perf_counter() - start
    return pd.DataFrame(np.column_stack([table.times, table.values]), columns=["time", *signals]), wall


def errors(result: pd.DataFrame, reference: pd.DataFrame) -> dict[str, float]:
    """Largest deviations over the common grid: hip position (m), joint angles (rad), forces (N)."""
    merged = reference.merge(result, on="time", suffixes=("_ref", ""))
    if len(merged) != len(reference):
        raise ValueError(f"the result has {len(merged)} of the reference's {len(reference)} times")
    hip = np.hypot(merged["leg.hip_x"] - merged["leg.hip_x_ref"], merged["leg.hip_z"] - merged["leg.hip_z_ref"])
    angles = [c for c in reference.columns if c.startswith("leg.q_")]
    forces = [c for c in reference.columns if c.endswith(".f")]
    return {
        "hip_error_m": float(hip.max()),
        "angle_error_rad": float(max(np.abs(merged[c] - merged[c + "_ref"]).max() for c in angles)),
        "force_error_N": float(max(np.abs(merged[c] - merged[c + "_ref"]).max() for c in forces)),
    }


def study(scenario: Scenario, steps: list[float], runs: list[tuple[str, int]],
          rtol: float = 1e-10) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(table with one row per algorithm and step, the monolithic reference)."""
    grid = max(steps)
    reference = monolithic.simulate(scenario, grid, rtol=rtol, atol=rtol * 1e-2)
    signals = [c for c in reference.columns if c != "time"]
    rows = []
    for name, extrapolation in runs:
        previous = None
        for h in sorted(steps, reverse=True):
            variant = _with_simulation(scenario, step=h, algorithm=name, extrapolation=extrapolation, record_every=1)
            result, wall = cosimulate(variant, signals, grid)
            row = {"algorithm": name, "extrapolation": extrapolation, "step_s": h,
                   "steps": round((scenario.simulation.stop_time - scenario.simulation.start_time) / h),
                   **errors(result, reference), "wall_s": wall}
            if previous is not None and row["hip_error_m"] > 0 and previous["hip_error_m"] > 0:
                row["observed_order"] = math.log(previous["hip_error_m"] / row["hip_error_m"]) / math.log(previous["step_s"] / h)
            rows.append(row)
            previous = row
    return pd.DataFrame(rows), reference


def plot(table: pd.DataFrame, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 5))
    for (name, extrapolation), group in table.groupby(["algorithm", "extrapolation"], sort=False):
        order = group["observed_order"].dropna()
        label = f"{name}, extrapolation {extrapolation}" + (f" (order {order.iloc[-1]:.2f})" if len(order) else "")
        ax.loglog(group["step_s"], group["hip_error_m"], "o-", label=label)
    ax.set_xlabel("communication step h [s]")
    ax.set_ylabel("max hip position error vs monolithic [m]")
    ax.set_title("Co-simulation error against the monolithic reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
