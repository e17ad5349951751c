"""PNG figures of a results CSV written by `cosim run` (matplotlib, Agg backend).

  joint_torques.png     asked joint torques and those the muscle forces deliver (fig. 5)
  muscle_torques.png    muscle torques T1..T5 (figs. 6-7) and the external force
  muscle_forces.png     force reference vs muscle force, spring stretch, slack, per muscle
  motor_tracking.png    cable reference vs cable position per muscle (figs. 8-10)
  motor_electrical.png  voltage (applied and demanded) and current per muscle
  hip_path.png          hip path in the x-z plane, actual vs planned, and its deviation
  ground_reaction.png   the biped's ground forces, centre of pressure, friction demand, pitch
  stick_figure.png      leg snapshots along the run
Only columns present in the CSV are drawn; a figure with nothing to draw is skipped.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from cosim.errors import UserError  # noqa: E402
from cosim.leg import MUSCLES  # noqa: E402


class PlotError(UserError):
    exit_code = 2


def _sides(df: pd.DataFrame) -> list[str]:
    """Leg prefixes present: [''] for stance, ['left_', 'right_'] for walking."""
    found = [p for p in ("left_", "right_") if f"leg.{p}q_knee" in df or f"leg.{p}T2" in df]
    return found or [""]


def _label(prefix: str) -> str:
    return prefix.rstrip("_") + " leg" if prefix else "stance leg"


def _tag(prefix: str, m: str) -> str:
    return f"{prefix}{m}"


def _muscles(df: pd.DataFrame, prefix: str) -> list[str]:
    return [m for m in MUSCLES if f"muscle_{_tag(prefix, m)}.f" in df or f"leg.{prefix}x_ref_{m}" in df]


def _grid(n: int, width: float = 11.0, row_height: float = 2.3, sharex=True):
    cols = 1 if n <= 3 else 2
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(width, max(3.0, row_height * rows)), sharex=sharex, squeeze=False)
    flat = axes.ravel()
    for ax in flat[n:]:
        ax.set_visible(False)
    return fig, flat[:n]


def _finish(fig, axes, path: Path, title: str, events) -> Path:
    for ax in axes:
        ax.grid(True, alpha=0.3)
        for t in events:
            ax.axvline(t, color="0.5", lw=0.8, ls=":")
    for ax in axes[-2:]:
        ax.set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _push_times(df: pd.DataFrame) -> list[float]:
    if "leg.F_ext_x" not in df:
        return []
    F = np.hypot(df["leg.F_ext_x"], df.get("leg.F_ext_z", 0 * df["leg.F_ext_x"]))
    on = (F > 1e-9).to_numpy()
    changes = np.flatnonzero(np.diff(on.astype(int)))
    return [float(df.time.iloc[i + 1]) for i in changes]


def joint_torques(df, out, events):
    series = [(p, j) for p in _sides(df) for j in ("hip", "knee", "ankle") if f"leg.{p}tau_{j}" in df
              and (np.any(df[f"leg.{p}tau_{j}"] != 0) or j != "hip")]
    if not series:
        return None
    fig, axes = _grid(len(series))
    for ax, (p, j) in zip(axes, series):
        ax.plot(df.time, df[f"leg.{p}tau_{j}"], label="asked (controller)")
        if f"leg.{p}tau_{j}_muscles" in df:
            ax.plot(df.time, df[f"leg.{p}tau_{j}_muscles"], "--", label="delivered by muscle forces")
        ax.set_ylabel(f"{j} torque [N m]")
        ax.set_title(f"{_label(p)}: {j}", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    return _finish(fig, axes, out / "joint_torques.png", "Joint torques (fig. 5)", events)


def muscle_torques(df, out, events):
    sides = _sides(df)
    n = len(sides) + ("leg.F_ext_x" in df)
    fig, axes = _grid(n, row_height=3.0)
    for ax, p in zip(axes, sides):
        for i in range(1, 6):
            c = f"leg.{p}T{i}"
            if c in df and np.any(df[c] != 0):
                ax.plot(df.time, df[c], label=f"T{i}")
        ax.set_ylabel("muscle torque [N m]")
        ax.set_title(f"{_label(p)}: T1..T5, T_i = (e_i - f_i) r, T5 = e5 r", fontsize=9)
        ax.legend(fontsize=7, ncol=5)
    if "leg.F_ext_x" in df:
        ax = axes[-1]
        ax.plot(df.time, df["leg.F_ext_x"], label="F_x")
        ax.plot(df.time, df["leg.F_ext_z"], label="F_z")
        ax.set_ylabel("external force [N]")
        ax.set_title("external force on the hip", fontsize=9)
        ax.legend(fontsize=7)
    return _finish(fig, axes, out / "muscle_torques.png", "Muscle torques (figs. 6-7)", events)


def muscle_forces(df, out, events):
    items = [(p, m) for p in _sides(df) for m in _muscles(df, p)]
    if not items:
        return None
    fig, axes = _grid(len(items), width=13)
    for ax, (p, m) in zip(axes, items):
        tag = _tag(p, m)
        if f"leg.{p}f_ref_{m}" in df:
            ax.plot(df.time, df[f"leg.{p}f_ref_{m}"], label="reference")
        if f"muscle_{tag}.f" in df:
            ax.plot(df.time, df[f"muscle_{tag}.f"], "--", label="muscle force")
        ax.set_ylabel("force [N]")
        ax.set_title(tag, fontsize=9)
        if f"muscle_{tag}.stretch" in df:
            ax2 = ax.twinx()
            ax2.plot(df.time, 1e3 * df[f"muscle_{tag}.stretch"], color="tab:green", lw=0.8, label="stretch")
            ax2.set_ylabel("stretch [mm]", color="tab:green", fontsize=8)
        if f"muscle_{tag}.slack" in df:
            slack = df[f"muscle_{tag}.slack"].to_numpy() > 0.5
            if slack.any():
                ax.fill_between(df.time, 0, 1, where=slack, color="tab:red", alpha=0.12,
                                transform=ax.get_xaxis_transform(), label="slack")
        ax.legend(fontsize=7, loc="upper left")
    return _finish(fig, axes, out / "muscle_forces.png", "Muscle forces, stretch (green) and slack (red)", events)


def motor_tracking(df, out, events):
    items = [(p, m) for p in _sides(df) for m in _muscles(df, p) if f"drive_{_tag(p, m)}.x" in df]
    if not items:
        return None
    fig, axes = _grid(len(items), width=13)
    for ax, (p, m) in zip(axes, items):
        tag = _tag(p, m)
        if f"leg.{p}x_ref_{m}" in df:
            ax.plot(df.time, 1e3 * df[f"leg.{p}x_ref_{m}"], label="reference")
        ax.plot(df.time, 1e3 * df[f"drive_{tag}.x"], "--", label="cable position")
        if f"leg.{p}x_joint_{m}" in df:
            ax.plot(df.time, 1e3 * df[f"leg.{p}x_joint_{m}"], ":", lw=0.9, label="joint side")
        ax.set_ylabel("cable [mm]")
        ax.set_title(f"drive_{tag}", fontsize=9)
        ax.legend(fontsize=7)
    return _finish(fig, axes, out / "motor_tracking.png", "Motor position control (figs. 8-10)", events)


def motor_electrical(df, out, events):
    items = [(p, m) for p in _sides(df) for m in _muscles(df, p) if f"drive_{_tag(p, m)}.V" in df]
    if not items:
        return None
    fig, axes = _grid(len(items), width=13)
    for ax, (p, m) in zip(axes, items):
        tag = _tag(p, m)
        V = df[f"drive_{tag}.V"]
        ax.plot(df.time, V, label="applied V")
        if f"drive_{tag}.V_demand" in df:
            lim = 1.5 * max(1.0, float(np.abs(V).max()))
            ax.plot(df.time, np.clip(df[f"drive_{tag}.V_demand"], -lim, lim), ":", lw=0.8, label="demanded (clipped view)")
        ax.set_ylabel("voltage [V]")
        ax.set_title(f"drive_{tag}", fontsize=9)
        if f"drive_{tag}.i" in df:
            ax2 = ax.twinx()
            ax2.plot(df.time, df[f"drive_{tag}.i"], color="tab:red", lw=0.8)
            ax2.set_ylabel("current [A]", color="tab:red", fontsize=8)
        ax.legend(fontsize=7, loc="upper left")
    return _finish(fig, axes, out / "motor_electrical.png", "Motor voltage and current (red)", events)


def hip_path(df, out, events):
    if "leg.hip_x" not in df:
        return None
    fig, (a, b) = plt.subplots(2, 1, figsize=(9, 7))
    a.plot(df["leg.hip_x"], df["leg.hip_z"], label="actual")
    if "leg.hip_x_planned" in df:
        a.plot(df["leg.hip_x_planned"], df["leg.hip_z_planned"], "--", label="planned")
        dev = np.hypot(df["leg.hip_x"] - df["leg.hip_x_planned"], df["leg.hip_z"] - df["leg.hip_z_planned"])
        b.plot(df.time, 1e3 * dev)
        b.set_ylabel("hip deviation from plan [mm]")
        b.set_xlabel("time [s]")
        b.grid(True, alpha=0.3)
        for t in events:
            b.axvline(t, color="0.5", lw=0.8, ls=":")
    a.set_xlabel("hip x [m]")
    a.set_ylabel("hip z [m]")
    a.set_title("hip path", fontsize=9)
    a.grid(True, alpha=0.3)
    a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "hip_path.png", dpi=110)
    plt.close(fig)
    return out / "hip_path.png"


def ground_reaction(df, out, events):
    """The biped's feet (columns of `leg.OBSERVATION` and the controller's `ROBOT` row): normal
    and tangential ground force per foot, centre of pressure (plant and prediction), friction
    demand against mu, trunk pitch and the lowest point."""
    feet = [s for s in ("L", "R") if f"leg.fz_{s}" in df]
    if not feet:
        return None
    fig, axes = _grid(5)
    for s in feet:
        axes[0].plot(df.time, df[f"leg.fz_{s}"], label=f"F_z {s}")
        axes[0].plot(df.time, df[f"leg.fx_{s}"], ":", label=f"F_x {s}")
        axes[1].plot(df.time, df[f"leg.cop_{s}"], label=f"CoP {s} (plant)")
        axes[2].plot(df.time, df[f"leg.friction_demand_{s}"], label=f"|F_x|/F_z {s}")
    if "leg.cop_predicted" in df:
        axes[1].plot(df.time, df["leg.cop_predicted"], "--", lw=0.8, label="CoP predicted")
    axes[2].axhline(0.8, color="r", lw=0.8, ls="--", label="mu")
    axes[2].set_ylim(0, 1)
    for ax, column, label in ((axes[3], "leg.pitch", "trunk pitch [rad]"), (axes[4], "leg.lowest_z", "lowest point [m]")):
        if column in df:
            ax.plot(df.time, df[column])
        ax.set_ylabel(label, fontsize=8)
    axes[0].set_ylabel("ground force [N]", fontsize=8)
    axes[1].set_ylabel("x [m]", fontsize=8)
    for ax in axes[:3]:
        ax.legend(fontsize=7)
    return _finish(fig, axes, out / "ground_reaction.png", "ground reaction, pitch, lowest point", events)


def stick_figure(df, out, events, snapshots: int = 9):
    sides = _sides(df)
    need = ["leg.hip_x", "leg.hip_z"] + [f"leg.{p}{c}" for p in sides for c in ("knee_x", "knee_z", "ankle_x", "ankle_z")]
    if not all(c in df for c in need):
        return None
    xs = df[[c for c in need if c.endswith("_x")]].to_numpy()
    x_low, x_high = float(np.nanmin(xs)) - 0.05, float(np.nanmax(xs)) + 0.05
    z_high = float(df["leg.hip_z"].max()) + 0.07
    width = min(14.0, max(6.0, 4.2 * (x_high - x_low) / (z_high + 0.03)))  # equal axis scales
    fig, ax = plt.subplots(figsize=(width, 5.2))
    rows = np.linspace(0, len(df) - 1, snapshots).astype(int)
    cmap = plt.get_cmap("viridis")
    colours = {"": None, "left_": "tab:blue", "right_": "tab:orange"}
    for k, i in enumerate(rows):
        r = df.iloc[i]
        shade = cmap(k / max(1, snapshots - 1))
        for p in sides:
            xs = [r["leg.hip_x"], r[f"leg.{p}knee_x"], r[f"leg.{p}ankle_x"]]
            zs = [r["leg.hip_z"], r[f"leg.{p}knee_z"], r[f"leg.{p}ankle_z"]]
            ax.plot(xs, zs, "-o", ms=3, color=colours[p] or shade, alpha=0.35 + 0.65 * k / max(1, snapshots - 1),
                    label=(_label(p) if k == snapshots - 1 and p else None))
        ax.annotate(f"{r['time']:.2f} s", (r["leg.hip_x"], r["leg.hip_z"]), textcoords="offset points",
                    xytext=(0, 6 + 9 * (k % 2)), ha="center", fontsize=7)
    ax.axhline(0, color="k", lw=1)
    ax.set_xlim(x_low, x_high)
    ax.set_ylim(-0.03, z_high)
    ax.set_aspect("equal", adjustable="box")  # keep the limits: the ground stays in view
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("Leg snapshots (hip - knee - ankle)", fontsize=10)
    if len(sides) > 1:
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "stick_figure.png", dpi=110)
    plt.close(fig)
    return out / "stick_figure.png"


FIGURES = (joint_torques, muscle_torques, muscle_forces, motor_tracking, motor_electrical, hip_path, ground_reaction,
           stick_figure)


def read_results(csv: Path) -> tuple[pd.DataFrame, str | None]:
    """The results table and the ended-early note, if any."""
    try:
        text = Path(csv).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise PlotError(f"{csv}: no such results file") from None
    note = next((line[2:] for line in text.splitlines() if line.startswith("# ")), None)
    try:
        df = pd.read_csv(csv, comment="#")
    except Exception as error:  # pandas raises several types
        raise PlotError(f"{csv}: not a results CSV ({error})") from None
    if "time" not in df or df.empty:
        raise PlotError(f"{csv}: not a results CSV of 'cosim run' (no 'time' column or no rows)")
    return df, note


def plot_results(csv: str | Path, folder: str | Path | None = None) -> list[Path]:
    """Write every figure that the CSV's columns allow; return their paths."""
    csv = Path(csv)
    df, note = read_results(csv)
    out = Path(folder) if folder is not None else csv.with_name(csv.stem + "_plots")
    out.mkdir(parents=True, exist_ok=True)
    events = _push_times(df)
    written = [path for fig in FIGURES if (path := fig(df, out, events)) is not None]
    if note:
        (out / "NOTE.txt").write_text(note + "\n", encoding="utf-8")
    return written

