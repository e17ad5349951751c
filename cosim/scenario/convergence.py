"""`cosim convergence`: how far co-simulation results are from the monolithic reference.

The scenario is co-simulated at several communication steps h with each algorithm (and,
optionally, with error-controlled variable steps at several tolerances), and compared with
the monolithic solution (`monolithic.simulate`):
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

from cosim import progress
from cosim.engine import Execution, Recorder, Table

from . import monolithic
from .schema import AdaptiveSettings, Scenario
from .system import algorithm, build

ALGORITHMS = ("jacobi", "gauss_seidel")


@dataclass(frozen=True)
class Run:
    algorithm: str
    extrapolation: int
    step: float


def with_simulation(scenario: Scenario, **changes) -> Scenario:
    return scenario.model_copy(update={"simulation": scenario.simulation.model_copy(update=changes)})


def cosimulate(scenario: Scenario, signals: list[str], every: int = 1) -> tuple[pd.DataFrame, float, int]:
    """(results of ``signals`` recorded every ``every`` steps, wall time s, communication steps
    of the result: with adaptive steps the two kept half steps of every accepted step)."""
    built = build(scenario)
    sim = scenario.simulation
    table = Table()
    recorder = Recorder(signals, [table], every=every)
    execution = Execution(built.system, algorithm(scenario), sim.step, sim.start_time, sim.stop_time,
                          events=built.events, observers=[recorder])
    start = time.perf_counter()
    summary = execution.run()
    wall = time.perf_counter() - start
    return pd.DataFrame(np.column_stack([table.times, table.values]), columns=["time", *signals]), wall, summary.steps


def errors(result: pd.DataFrame, reference: pd.DataFrame) -> dict[str, float]:
    """Largest deviations at the reference's times: hip position (m), joint angles (rad), forces (N)."""
    merged = reference.merge(result, on="time", suffixes=("_ref", ""))
    if len(merged) != len(reference):
        raise ValueError(f"the result has {len(merged)} of the reference's {len(reference)} times")
    hip = np.hypot(merged["leg.hip_x"] - merged["leg.hip_x_ref"], merged["leg.hip_z"] - merged["leg.hip_z_ref"])
    common = [c for c in reference.columns if c in result.columns and c != "time"]

    def largest(columns: list[str]) -> float:
        return float(max((np.abs(merged[c] - merged[c + "_ref"]).max() for c in columns), default=math.nan))

    return {
        "hip_error_m": float(hip.max()),
        "angle_error_rad": largest([c for c in common if c.startswith("leg.q_")]),
        "force_error_N": largest([c for c in common if c.endswith(".f")]),
    }


def _fixed_steps_for(error: float, fixed: pd.DataFrame) -> float:
    """Steps a fixed-step run needs for ``error``, interpolated log-log along measured runs."""
    ordered = fixed.sort_values("steps")
    e, n = np.log(ordered["hip_error_m"].to_numpy()), np.log(ordered["steps"].to_numpy())
    if len(e) < 2 or not np.all(np.diff(e) < 0):
        return math.nan
    return float(np.exp(np.interp(np.log(error), e[::-1], n[::-1], left=math.nan, right=math.nan)))


def study(scenario: Scenario, steps: list[float], runs: list[tuple[str, int]], tolerances: list[float] = (),
          rtol: float = 1e-10) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(table with one row per algorithm and step, and per adaptive tolerance; the monolithic
    reference on the grid of the largest step). Adaptive runs use the smallest step as their
    time base and are compared with the reference at their own accepted times."""
    coarse = max(steps)
    reference = monolithic.simulate(scenario, monolithic.grid(scenario, coarse), rtol=rtol, atol=rtol * 1e-2)
    signals = [c for c in reference.columns if c != "time"]
    rows = []
    done = progress.bar(len(runs) * (len(steps) + len(tolerances)), "convergence", "run")
    for name, extrapolation in runs:
        previous = None
        for h in sorted(steps, reverse=True):
            variant = with_simulation(scenario, step=h, algorithm=name, extrapolation=extrapolation, adaptive=None)
            result, wall, n_steps = cosimulate(variant, signals, every=round(coarse / h))
            row = {"algorithm": name, "extrapolation": extrapolation, "tolerance": math.nan, "step_s": h,
                   "steps": n_steps, **errors(result, reference), "wall_s": wall}
            if previous is not None and row["hip_error_m"] > 0 and previous["hip_error_m"] > 0:
                row["observed_order"] = math.log(previous["hip_error_m"] / row["hip_error_m"]) / math.log(previous["step_s"] / h)
            rows.append(row)
            previous = row
            done.update()
        fixed = pd.DataFrame(rows[-len(steps):])
        for tolerance in tolerances:
            settings = AdaptiveSettings(relative_tolerance=tolerance, max_step=coarse)
            variant = with_simulation(scenario, step=min(steps), algorithm=name, extrapolation=extrapolation,
                                       adaptive=settings)
            result, wall, n_steps = cosimulate(variant, signals)
            own = monolithic.simulate(scenario, result["time"].to_numpy(), rtol=rtol, atol=rtol * 1e-2)
            row = {"algorithm": f"{name} adaptive", "extrapolation": extrapolation, "tolerance": tolerance,
                   "step_s": math.nan, "steps": n_steps, **errors(result, own), "wall_s": wall}
            row["fixed_steps_same_error"] = _fixed_steps_for(row["hip_error_m"], fixed)
            rows.append(row)
            done.update()
    done.close()
    return pd.DataFrame(rows), reference


def plot(table: pd.DataFrame, path: Path) -> Path:
    """Log-log plot of the hip error against the number of communication steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    for (name, extrapolation), group in table.groupby(["algorithm", "extrapolation"], sort=False):
        adaptive = "adaptive" in name
        order = group["observed_order"].dropna() if "observed_order" in group else []
        label = f"{name}, extrapolation {extrapolation}"
        if len(order):
            label += f" (observed order {order.iloc[-1]:.2f})"
        ax.loglog(group["steps"], group["hip_error_m"], "s--" if adaptive else "o-", label=label)
    ax.set_xlabel("communication steps over the run [1]  (fixed step: run length / h)")
    ax.set_ylabel("max hip position error vs monolithic [m]")
    ax.set_title("Co-simulation error against the monolithic reference")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
