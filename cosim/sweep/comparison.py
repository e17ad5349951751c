"""The actuations side by side (`cosim actuations`): a sweep whose axes are `actuation` and
one push magnitude, tabulated per actuation and push (comparison.csv) and drawn
(comparison.png: each metric against the push, one line per actuation)."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cosim.errors import UserError  # noqa: E402

from .config import Plan  # noqa: E402
from .metrics import METRICS  # noqa: E402
from .runner import SweepResult  # noqa: E402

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


def comparison_figure(table: pd.DataFrame, path: Path) -> Path:
    fig, axes = plt.subplots(2, 4, figsize=(16, 7), sharex=True)
    for ax, name in zip(axes.ravel(), SHOWN):
        for actuation, rows in table.groupby("actuation", sort=False):
            ax.plot(rows["push_N"], rows[name], marker="o", label=actuation)
        ax.set(title=name, xlabel="push (N)")
        ax.grid(alpha=0.3)
    axes.ravel()[0].legend(fontsize=8)
    axes.ravel()[-1].axis("off")
    fig.suptitle("stance leg under a push at 0.3 s: the three actuations")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_comparison(result: SweepResult, folder: Path) -> tuple[pd.DataFrame, list[Path]]:
    folder.mkdir(parents=True, exist_ok=True)
    table = comparison_table(result)
    files = [folder / "comparison.csv"]
    table.to_csv(files[0], index=False)
    files.append(comparison_figure(table, folder / "comparison.png"))
    return table, files


def run_side_by_side(scenarios: list[Path], folder: Path) -> tuple[pd.DataFrame, list[Path]]:
    """Run each scenario into <folder>/<name>.csv (+ sidecar); side_by_side.csv: one row of
    metrics per scenario (push start and V_max from the scenario); side_by_side.png: hip
    deviation from the plan, the pairs' pretension and the push estimate against time."""
    from cosim.scenario.loader import parse, read
    from cosim.scenario.run import run_file

    from .metrics import compute

    folder.mkdir(parents=True, exist_ok=True)
    rows, runs = [], {}
    for file in scenarios:
        scenario, _ = parse(read(file), file)
        csv = folder / f"{scenario.name}.csv"
        run_file(file, csv, progress=False)
        table = pd.read_csv(csv, comment="#")
        start = min((p.start for p in scenario.external_forces), default=scenario.simulation.start_time)
        rows.append({"scenario": scenario.name, **compute(table, start, float(scenario.motor.get("V_max", 24.0)))})
        runs[scenario.name] = table
    summary = pd.DataFrame(rows)
    files = [folder / "side_by_side.csv"]
    summary.to_csv(files[0], index=False)
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    for name, t in runs.items():
        deviation = np.hypot(t["leg.hip_x"] - t["leg.hip_x_planned"], t["leg.hip_z"] - t["leg.hip_z_planned"])
        axes[0].plot(t["time"], 1000 * deviation, label=name)
        for pair in (2, 4):
            if f"leg.pretension_{pair}" in t:
                axes[1].plot(t["time"], t[f"leg.pretension_{pair}"], label=f"{name}, pair {pair}")
        if "leg.F_est_x" in t:
            axes[2].plot(t["time"], t["leg.F_est_x"], label=f"{name}, estimate x")
        axes[2].plot(t["time"], t["leg.F_ext_x"], "k:", lw=1)
    axes[0].set_ylabel("hip deviation from plan (mm)")
    axes[1].set_ylabel("pretension (N)")
    axes[2].set(ylabel="push F_x (N; dotted: applied)", xlabel="time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    files.append(folder / "side_by_side.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return summary, files
