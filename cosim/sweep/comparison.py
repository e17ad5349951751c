"""The actuations side by side (`cosim actuations`): a sweep whose axes are `actuation` and
one push magnitude, tabulated per actuation and push (comparison.csv) and drawn (the figure
comparison: each metric against the push, one line per actuation); and scenarios side by side
(`cosim side-by-side`). Figures in `cosim.figure_style`, with captions (captions.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from cosim import figure_style as style
from cosim import progress
from cosim.errors import UserError
from cosim.figure_style import Drawn

from .config import Plan
from .metrics import METRICS
from .runner import SweepResult

PUSH_AXIS = "external_forces.0.force"
SHOWN = ("peak_hip_deviation_m", "recovery_time_s", "peak_current_A", "rms_current_A", "energy_J",
         "saturation_time_s", "peak_joint_torque_Nm")


def check_plan(plan: Plan) -> None:
    """The sweep must vary exactly `actuation` and the first push's force."""
    axes = set(plan.sweep.axes)
    if axes != {"actuation", PUSH_AXIS}:
        raise UserError(f"{plan.file}: axes: an actuation comparison varies exactly 'actuation' and "
                        f"'{PUSH_AXIS}', got {', '.join(sorted(axes))}")


def comparison_table(result: SweepResult) -> pd.DataFrame:
    """One row per actuation and push: actuation, push (N, the force's magnitude), status,
    the metrics."""
    t = result.table
    push = [float(np.hypot(*json.loads(v))) for v in t[PUSH_AXIS]]
    table = pd.DataFrame({"actuation": t["actuation"].map(lambda v: json.loads(v) if v.startswith('"') else v),
                          "push_N": push, "status": t["status"]})
    for name in METRICS:
        table[name] = t[name].to_numpy()
    return table


UNITS = {"m": "m", "s": "s", "A": "A", "J": "J", "Nm": "N m", "N": "N"}


def metric_label(name: str) -> str:
    """'peak_joint_torque_Nm' -> 'peak joint torque [N m]'."""
    words, _, unit = name.rpartition("_")
    return f"{words.replace('_', ' ')} [{UNITS[unit]}]" if unit in UNITS else name.replace("_", " ")


def scenario_text(scenario) -> str:
    """A leg scenario's values for a caption: pushes, muscle spring, supply, stiffness control, step."""
    parts = []
    for p in scenario.external_forces:
        until = f" to {p.end:g} s" if p.end is not None else ""
        parts.append(f"push ({p.force[0]:g}, {p.force[1]:g}) N on the hip from {p.start:g} s{until}, "
                     f"{'compensated' if p.compensated else 'unknown to the controller'}")
    def value(v, unit: str) -> str:  # a number in the FMU's unit, or a string with its own
        return v if isinstance(v, str) else f"{v:g} {unit}"

    for key, unit in (("K", "N/m"), ("K3", "N/m^3")):
        if key in scenario.muscle:
            parts.append(f"muscle {key} = {value(scenario.muscle[key], unit)}")
    parts.append(f"V_max = {value(scenario.motor['V_max'], 'V') if 'V_max' in scenario.motor else 'FMU default'}")
    control = scenario.stiffness_control
    if control is not None:
        parts.append(f"stiffness control gain {control.gain:g} (up to {control.max_pretension:g} N, "
                     f"{control.reference} references)")
    sim = scenario.simulation
    parts.append(f"{sim.algorithm} coupling, step {sim.step * 1e3:g} ms, {sim.start_time:g} to {sim.stop_time:g} s")
    return "; ".join(parts)


def comparison_figure(table: pd.DataFrame, plan: Plan) -> Drawn:
    """Each metric against the push magnitude, one line per actuation."""
    fig, axes = style.panels(4, 2, height=1.8)
    for ax, name in zip(axes.ravel(), SHOWN):
        for k, (actuation, rows) in enumerate(table.groupby("actuation", sort=False)):
            ax.plot(rows["push_N"], rows[name], marker="o", ms=3, label=actuation, color=style.SERIES[k])
        ax.set_ylabel(metric_label(name))
    for ax in axes[-1]:
        ax.set_xlabel("push [N]")
    axes.ravel()[-1].set_visible(False)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside upper center", ncol=3)
    from cosim.scenario.loader import load

    base, _ = load(plan.base_file)
    pushes = ", ".join(f"{v:g}" for v in sorted(table["push_N"].unique()))
    caption = (f"The actuations of sweep '{plan.name}' ({', '.join(table['actuation'].unique())}) under pushes of "
               f"{pushes} N: per run the metrics of `cosim.sweep.metrics` against the push. Base scenario "
               f"{plan.base_file.name} ({scenario_text(base)}; the push magnitude varied).")
    return Drawn("comparison", fig, caption)


def write_comparison(result: SweepResult, folder: Path, plan: Plan, formats=("png",),
                     dpi: int = style.DEFAULT_DPI) -> tuple[pd.DataFrame, list[Path]]:
    """comparison.csv and the figure comparison (every format at `dpi`) into `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    table = comparison_table(result)
    files = [folder / "comparison.csv"]
    table.to_csv(files[0], index=False)
    files += style.write(lambda: [comparison_figure(table, plan)], folder, formats, dpi,
                         f"Figures of cosim actuations {plan.file}")
    return table, files


def side_by_side_figure(runs: dict[str, pd.DataFrame], scenarios: dict) -> Drawn:
    """Hip deviation from the plan, the pairs' pretension and the push estimate against time."""
    fig, axes = style.panels(3, height=1.9)
    for k, (name, t) in enumerate(runs.items()):
        colour = style.SERIES[k % len(style.SERIES)]
        deviation = np.hypot(t["leg.hip_x"] - t["leg.hip_x_planned"], t["leg.hip_z"] - t["leg.hip_z_planned"])
        axes[0, 0].plot(t["time"], 1000 * deviation, label=name, color=colour)
        for pair, line in ((2, "-"), (4, "--")):
            if f"leg.pretension_{pair}" in t:
                axes[1, 0].plot(t["time"], t[f"leg.pretension_{pair}"], line, color=colour, label=f"{name}, pair {pair}")
        if "leg.F_est_x" in t:
            axes[2, 0].plot(t["time"], t["leg.F_est_x"], color=colour, label=f"{name}, estimate")
    first = next(iter(runs.values()))
    axes[2, 0].plot(first["time"], first["leg.F_ext_x"], label="applied", **style.REFERENCE)
    axes[0, 0].set_ylabel("hip deviation [mm]")
    axes[1, 0].set_ylabel("pretension [N]")
    axes[2, 0].set_ylabel("push F_x [N]")
    axes[-1, 0].set_xlabel("time [s]")
    for ax in axes[:, 0]:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
    described = " ".join(f"{name}: {scenario_text(s)}." for name, s in scenarios.items())
    caption = ("Scenarios side by side: the hip's distance from its planned path (top), the pretension of pairs 2 "
               "(solid) and 4 (dashed) (middle) and the push on the hip, applied (dashed) and as the stiffness "
               f"control estimates it (bottom). {described}")
    return Drawn("side_by_side", fig, caption)


def run_side_by_side(scenarios: list[Path], folder: Path, formats=("png",),
                     dpi: int = style.DEFAULT_DPI) -> tuple[pd.DataFrame, list[Path]]:
    """Run each scenario into <folder>/<name>.csv (+ sidecar; progress per run); side_by_side.csv:
    one row of metrics per scenario (push start and V_max from the scenario); the figure
    side_by_side (`side_by_side_figure`) in every format at `dpi`."""
    from cosim.scenario.loader import parse, read
    from cosim.scenario.run import run_file

    from .metrics import compute

    folder.mkdir(parents=True, exist_ok=True)
    rows, runs, parsed = [], {}, {}
    with progress.bar(len(scenarios), "side-by-side", "run") as bar:
        for file in scenarios:
            scenario, _ = parse(read(file), file)
            csv = folder / f"{scenario.name}.csv"
            run_file(file, csv, progress=False)
            table = pd.read_csv(csv, comment="#")
            start = min((p.start for p in scenario.external_forces), default=scenario.simulation.start_time)
            rows.append({"scenario": scenario.name, **compute(table, start, float(scenario.motor.get("V_max", 24.0)))})
            runs[scenario.name], parsed[scenario.name] = table, scenario
            bar.update()
    summary = pd.DataFrame(rows)
    files = [folder / "side_by_side.csv"]
    summary.to_csv(files[0], index=False)
    files += style.write(lambda: [side_by_side_figure(runs, parsed)], folder, formats, dpi,
                         "Figures of cosim side-by-side " + " ".join(map(str, scenarios)))
    return summary, files
