"""`cosim convergence`: how far co-simulation results are from a reference solution.

The scenario is co-simulated at several communication steps h with each algorithm (and,
optionally, with error-controlled variable steps at several tolerances), sampled on the grid
of the largest step, and compared with a reference:

- a leg scenario: the monolithic solution (`monolithic.simulate`, scipy Radau); the error of
  a run is the largest deviation over time of the hip position (m, ``hip_error_m``), of the
  joint angles (rad) and of the muscle forces (N);
- a system scenario, which has no monolithic form: the same scenario co-simulated at a step
  REFERENCE_DIVISOR times finer than the smallest requested, with its own algorithm and
  extrapolation; the error of a run is the largest over the chosen signals (default: every
  connected output) and over time of |result - reference| / (range of the reference signal)
  (``relative_error``, 1; a constant signal: over its magnitude, else over 1).

The observed order between two steps is log(e(h1) / e(h2)) / log(h1 / h2) of that error.
Writes a table (CSV, its ``reference`` column says which reference) and a log-log figure with
its caption (`figure`, in `cosim.figure_style`).
"""

from __future__ import annotations

import math
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cosim import figure_style as style
from cosim import progress
from cosim.engine import ConfigurationError, Execution, Recorder, Table
from cosim.errors import UserError
from cosim.figure_style import Drawn

from . import loader, monolithic, systems
from .schema import AdaptiveSettings, Scenario
from .systems import engine_algorithm

ALGORITHMS = ("jacobi", "gauss_seidel")
ANGLE = re.compile(r"leg\.(\w+_)?q_(hip|knee|ankle)|leg\.pitch")
"""The angle signals (rad): joint angles (the biped's per side) and the trunk's pitch."""
REFERENCE_DIVISOR = 16
"""A system scenario's reference step: the smallest requested step / 16."""


class ConvergenceError(UserError):
    """A `cosim convergence` argument that does not fit the scenario (exit code 2)."""

    exit_code = 2


@dataclass(frozen=True)
class Run:
    algorithm: str
    extrapolation: int
    step: float


def with_simulation(scenario, **changes):
    """A leg or system scenario with some `simulation:` settings changed."""
    return scenario.model_copy(update={"simulation": scenario.simulation.model_copy(update=changes)})


def cosimulate(scenario, signals: list[str], every: int = 1) -> tuple[pd.DataFrame, float, int]:
    """(results of ``signals`` recorded every ``every`` steps, wall time s, communication steps
    of the result: with adaptive steps the two kept half steps of every accepted step). A
    system scenario's files must be absolute (`systems.absolute`)."""
    built = loader.build(scenario, Path.cwd())
    sim = scenario.simulation
    table = Table()
    recorder = Recorder(signals, [table], every=every)
    execution = Execution(built.system, engine_algorithm(sim, watch=built.watch), sim.step, sim.start_time,
                          sim.stop_time, events=built.events, observers=[recorder])
    start = time.perf_counter()
    summary = execution.run()
    wall = time.perf_counter() - start
    return pd.DataFrame(np.column_stack([table.times, table.values]), columns=["time", *signals]), wall, summary.steps


def errors(result: pd.DataFrame, reference: pd.DataFrame) -> dict[str, float]:
    """Largest deviations at the reference's times: hip position (m), angles (`ANGLE`, rad),
    muscle forces (N)."""
    merged = reference.merge(result, on="time", suffixes=("_ref", ""))
    if len(merged) != len(reference):
        raise ValueError(f"the result has {len(merged)} of the reference's {len(reference)} times")
    hip = np.hypot(merged["leg.hip_x"] - merged["leg.hip_x_ref"], merged["leg.hip_z"] - merged["leg.hip_z_ref"])
    common = [c for c in reference.columns if c in result.columns and c != "time"]
    angles = [c for c in common if ANGLE.fullmatch(c)]

    def largest(columns: list[str]) -> float:
        return float(max((np.abs(merged[c] - merged[c + "_ref"]).max() for c in columns), default=math.nan))

    return {
        "hip_error_m": float(hip.max()),
        "angle_error_rad": largest(angles),
        "force_error_N": largest([c for c in common if c.endswith(".f")]),
    }


def relative_errors(result: pd.DataFrame, reference: pd.DataFrame, step: float) -> dict:
    """Largest |result - reference| / range of the reference signal (1) over the result's
    signals and times, and the signal it is reached on; `reference` is recorded at every
    step of `step` (s), on which each result time must lie."""
    ticks = (result["time"].to_numpy() - reference["time"].iloc[0]) / step
    index = np.rint(ticks).astype(int)
    if np.any(np.abs(ticks - index) > 1e-6) or index.max() >= len(reference):
        raise ValueError(f"the result's times are not on the reference's grid of {step:g} s")
    worst, where = -math.inf, ""
    for signal in (c for c in result.columns if c != "time"):
        truth = reference[signal].to_numpy()
        scale = np.ptp(truth) or np.abs(truth).max() or 1.0
        error = float(np.max(np.abs(result[signal].to_numpy() - truth[index]))) / scale
        if not error <= worst:  # a NaN result is the worst
            worst, where = error, signal
    return {"relative_error": worst, "worst_signal": where}


class LegReference:
    """The monolithic solution of a leg scenario on the grid of the `coarse` step (s)."""

    measure, label, file_name = "hip_error_m", "max hip position error vs monolithic [m]", "monolithic.csv"

    def __init__(self, scenario: Scenario, coarse: float, rtol: float | None) -> None:
        self.scenario, self.rtol = scenario, rtol
        self.table = self._solve(monolithic.grid(scenario, coarse))
        self.signals = [c for c in self.table.columns if c != "time"]
        self.description = f"monolithic, scipy Radau rtol {self.table.attrs['rtol']:g}"

    def _solve(self, times: np.ndarray) -> pd.DataFrame:
        return monolithic.simulate(self.scenario, times, rtol=self.rtol)

    def errors(self, result: pd.DataFrame, own_times: bool = False) -> dict:
        """`errors` against the reference, or (own_times) a monolithic solve at the result's times."""
        return errors(result, self._solve(result["time"].to_numpy()) if own_times else self.table)


class SystemReference:
    """A system scenario co-simulated at `step` (s) with its own algorithm and extrapolation."""

    measure, file_name = "relative_error", "reference.csv"

    def __init__(self, scenario, step: float, signals: list[str]) -> None:
        self.step, self.signals = step, list(signals)
        self.table, _, _ = cosimulate(with_simulation(scenario, step=step, adaptive=None), self.signals)
        sim = scenario.simulation
        self.description = f"co-simulation, {sim.algorithm} extrapolation {sim.extrapolation}, step {step:g} s"
        self.label = f"max error / signal range vs {self.description} [1]"

    def errors(self, result: pd.DataFrame, own_times: bool = False) -> dict:
        return relative_errors(result, self.table, self.step)


def chosen_signals(built: systems.BuiltSystem, names: str | None = None) -> list[str]:
    """The signals a system's error is measured on: `names` ("a.y,b.z"; each checked), else
    every connected output (every recorded one if nothing is connected)."""
    if names:
        chosen = [n.strip() for n in names.split(",")]
        for name in chosen:
            try:
                built.system.variable(name)
            except (ConfigurationError, ValueError) as error:
                raise ConvergenceError(f"--signals: {name!r}: {error}") from None
        return chosen
    connected = dict.fromkeys(source for source, _ in systems.connection_pairs(built.system))
    return list(connected) or list(built.outputs)


def _check_steps(steps: list[float]) -> None:
    """Every step divides the largest, whose grid the runs are compared on."""
    coarse = max(steps)
    for h in steps:
        if not h > 0:
            raise ConvergenceError(f"--steps: {h:g} s is not a positive step")
        if abs(coarse / h - round(coarse / h)) > 1e-6 * coarse / h:
            raise ConvergenceError(f"--steps: the largest step {coarse:g} s is not a whole number of {h:g} s")


def _fixed_steps_for(error: float, fixed: pd.DataFrame, measure: str) -> float:
    """Steps a fixed-step run needs for ``error``, interpolated log-log along measured runs."""
    ordered = fixed.sort_values("steps")
    e, n = np.log(ordered[measure].to_numpy()), np.log(ordered["steps"].to_numpy())
    if len(e) < 2 or not np.all(np.diff(e) < 0):
        return math.nan
    return float(np.exp(np.interp(np.log(error), e[::-1], n[::-1], left=math.nan, right=math.nan)))


def study(scenario, steps: list[float], runs: list[tuple[str, int]], tolerances: list[float] = (),
          rtol: float | None = None, signals: list[str] | None = None) -> tuple[pd.DataFrame, LegReference | SystemReference]:
    """(table with one row per algorithm and step, and per adaptive tolerance; the reference:
    a leg scenario's monolithic solution, tolerance `rtol` (None: the system's default), on the grid of the largest step, or
    a system scenario's co-simulation at the smallest step / REFERENCE_DIVISOR, recording
    `signals`). Adaptive runs use the smallest step as their time base and are compared with
    the reference at their own accepted times."""
    _check_steps(steps)
    coarse = max(steps)
    if isinstance(scenario, Scenario):
        reference = LegReference(scenario, coarse, rtol)
    else:
        reference = SystemReference(scenario, min(steps) / REFERENCE_DIVISOR, signals)
    measure = reference.measure
    rows = []
    done = progress.bar(len(runs) * (len(steps) + len(tolerances)), "convergence", "run")
    for name, extrapolation in runs:
        previous = None
        for h in sorted(steps, reverse=True):
            variant = with_simulation(scenario, step=h, algorithm=name, extrapolation=extrapolation, adaptive=None)
            result, wall, n_steps = cosimulate(variant, reference.signals, every=round(coarse / h))
            row = {"algorithm": name, "extrapolation": extrapolation, "tolerance": math.nan, "step_s": h,
                   "steps": n_steps, **reference.errors(result), "wall_s": wall}
            if previous is not None and row[measure] > 0 and previous[measure] > 0:
                row["observed_order"] = math.log(previous[measure] / row[measure]) / math.log(previous["step_s"] / h)
            rows.append(row)
            previous = row
            done.update()
        fixed = pd.DataFrame(rows[-len(steps):])
        for tolerance in tolerances:
            settings = AdaptiveSettings(relative_tolerance=tolerance, max_step=coarse)
            variant = with_simulation(scenario, step=min(steps), algorithm=name, extrapolation=extrapolation,
                                       adaptive=settings)
            result, wall, n_steps = cosimulate(variant, reference.signals)
            row = {"algorithm": f"{name} adaptive", "extrapolation": extrapolation, "tolerance": tolerance,
                   "step_s": math.nan, "steps": n_steps, **reference.errors(result, own_times=True), "wall_s": wall}
            row["fixed_steps_same_error"] = _fixed_steps_for(row[measure], fixed, measure)
            rows.append(row)
            done.update()
    done.close()
    table = pd.DataFrame(rows)
    table["reference"] = reference.description
    return table, reference


def figure(table: pd.DataFrame, reference: LegReference | SystemReference, scenario) -> Drawn:
    """Log-log plot of the reference's error measure against the number of communication
    steps, one line per algorithm (and per adaptive tolerance series), with its caption."""
    fig, axes = style.panels(1, height=3.6, width=style.WIDTH * 0.8, sharex=False)
    ax = axes[0, 0]
    for (name, extrapolation), group in table.groupby(["algorithm", "extrapolation"], sort=False):
        adaptive = "adaptive" in name
        order = group["observed_order"].dropna() if "observed_order" in group else []
        label = f"{name}, extrapolation {extrapolation}"
        if len(order):
            label += f" (observed order {order.iloc[-1]:.2f})"
        ax.loglog(group["steps"], group[reference.measure], "s--" if adaptive else "o-", label=label, ms=4)
    ax.set_xlabel("communication steps over the run [1]")
    ax.set_ylabel(reference.label.replace(" vs ", "\nvs ", 1))
    ax.grid(True, which="both")
    ax.legend(loc="best")
    sim = scenario.simulation
    fixed = table[table["tolerance"].isna()]
    runs = ", ".join(f"{a} with extrapolation {e}" for a, e in
                     fixed[["algorithm", "extrapolation"]].drop_duplicates().itertuples(index=False))
    steps = ", ".join(f"{h:g}" for h in sorted(fixed["step_s"].unique(), reverse=True))
    tolerances = sorted(table["tolerance"].dropna().unique(), reverse=True)
    adaptive = (f"; squares, dashed: error-controlled steps at relative tolerances "
                f"{', '.join(f'{t:g}' for t in tolerances)} (time base {min(fixed['step_s']):g} s)" if tolerances else "")
    caption = (f"Co-simulation error of scenario '{scenario.name}' ({sim.start_time:g} to {sim.stop_time:g} s) "
               f"against the reference, {reference.description}: {reference.label} against the number of "
               f"communication steps (fixed step: run length / h), log-log. Circles, solid: fixed steps h = {steps} "
               f"s{adaptive}; {runs}. The legend gives the observed order between the two smallest steps, "
               f"log(e(h1) / e(h2)) / log(h1 / h2).")
    return Drawn("convergence", fig, caption)
