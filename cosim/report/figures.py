"""The paper's figures (figs. 5-10) and the run's own, from a results CSV, with captions.

File names (one figure each; walking runs get one per leg, suffix ``_left`` / ``_right``):

  fig05_joint_torques       joint torques asked by the controller and delivered by the muscles
  fig06_muscle_torques      muscle torques T1..T5 (fig. 7 instead when the run has a push,
                            ``fig07_muscle_torques``, with the external force)
  fig08_motor_pair2         cable reference, cable position and joint side of muscles e2, f2
  fig09_motor_pair4         the same for e4, f4; fig10_motor_pair5 for e5
  motor_pair1, motor_pair3  the same for the hip pairs (walking; not in the paper)
  joint_angles              hip, knee, ankle angles against their plan
  muscle_forces_mono        force reference and force of the monoarticular muscles (pairs
                            1, 2, 4: rows), extensor and flexor (columns); slack shaded
  muscle_forces_bi          the same for the biarticular muscles (pairs 3, 5)
  motor_electrical_mono|bi  applied and demanded voltage, current, per muscle group
  hip_path                  hip path against its plan, and the deviation over time
  gait_snapshots            stick figures along the run, coloured by time

Captions carry the run's values (gains Kp, Kd, K, V_max, push), from the sidecar. Only
columns present in the CSV are drawn; a figure with nothing to draw is left out.
"""

from __future__ import annotations

import numpy as np

from cosim import figure_style as style
from cosim.figure_style import Drawn

from . import gait as gait_geometry
from .results import Results

PAIRS = {1: ("e1", "f1"), 2: ("e2", "f2"), 3: ("e3", "f3"), 4: ("e4", "f4"), 5: ("e5",)}
GROUPS = {"mono": (1, 2, 4), "bi": (3, 5)}
GROUP_NAMES = {"mono": "monoarticular", "bi": "biarticular"}
PAPER_MOTOR_FIGURE = {2: 8, 4: 9, 5: 10}
JOINTS = ("hip", "knee", "ankle")


def _leg_label(side: str) -> str:
    return f"{side.rstrip('_')} leg" if side else "stance leg"


def _suffix(side: str) -> str:
    return f"_{side.rstrip('_')}" if side else ""


def _num(value: float | None, unit: str = "") -> str:
    return "FMU default" if value is None else f"{value:g}{(' ' + unit) if unit else ''}"


def run_sentence(r: Results, events: bool = True) -> str:
    """What the run is, for every caption: scenario, step, algorithm, pushes."""
    s = r.scenario
    parts = [f"Scenario '{r.name}'"]
    if s is not None:
        sim = s.simulation
        parts.append(f"{s.leg} leg{'s' if s.legs > 1 else ''}, {sim.algorithm} coupling, "
                     f"step {sim.step * 1e3:g} ms, extrapolation {sim.extrapolation}")
        for p in s.external_forces:
            until = f" to {p.end:g} s" if p.end is not None else ""
            parts.append(f"push ({p.force[0]:g}, {p.force[1]:g}) N on the hip from {p.start:g} s{until}"
                         f"{' (compensated)' if p.compensated else ''}")
    text = "; ".join(parts) + "."
    if events and r.push_times:
        text += " Dotted lines: push on/off."
    if r.note:
        text += f" The {r.note}."
    return text


def _drive_values(r: Results) -> str:
    return (f"K = {_num(r.parameter('muscle', 'K'), 'N/m')}, V_max = {_num(r.parameter('motor', 'V_max'), 'V')}")


def joint_torques(r: Results) -> list[Drawn]:
    drawn = []
    for side in r.sides:
        joints = [j for j in JOINTS if r.has(f"leg.{side}tau_{j}") and (j != "hip" or np.any(r.get(f"leg.{side}tau_{j}")))]
        if not joints:
            continue
        fig, axes = style.panels(len(joints))
        for ax, j in zip(axes[:, 0], joints):
            ax.plot(r.time, r.get(f"leg.{side}tau_{j}"), label="asked (controller)", **style.REFERENCE)
            if r.has(f"leg.{side}tau_{j}_muscles"):
                ax.plot(r.time, r.get(f"leg.{side}tau_{j}_muscles"), label="delivered, M f", **style.ACTUAL)
            ax.set_ylabel(f"{j} torque [N m]")
            ax.set_title(f"{_leg_label(side)}: {j}")
            style.mark_events(ax, r.push_times)
            ax.legend(loc="best")
        axes[-1, 0].set_xlabel("time [s]")
        drawn.append(Drawn(f"fig05_joint_torques{_suffix(side)}", fig,
                           f"Joint torques of the {_leg_label(side)} (paper fig. 5): asked by the computed-torque "
                           f"controller (dashed) and delivered by the muscle forces, tau = M f (solid). "
                           + run_sentence(r)))
    return drawn


def joint_angles(r: Results) -> list[Drawn]:
    drawn = []
    for side in r.sides:
        joints = [j for j in JOINTS if r.has(f"leg.{side}q_{j}")]
        if not joints:
            continue
        fig, axes = style.panels(len(joints), height=1.7)
        for ax, j in zip(axes[:, 0], joints):
            if r.has(f"leg.{side}q_{j}_planned"):
                ax.plot(r.time, np.degrees(r.get(f"leg.{side}q_{j}_planned")), label="planned", **style.REFERENCE)
            ax.plot(r.time, np.degrees(r.get(f"leg.{side}q_{j}")), label="actual", **style.ACTUAL)
            ax.set_ylabel(f"{j} [deg]")
            ax.set_title(f"{_leg_label(side)}: {j}")
            style.mark_events(ax, r.push_times)
        axes[0, 0].legend(loc="best")
        axes[-1, 0].set_xlabel("time [s]")
        drawn.append(Drawn(f"joint_angles{_suffix(side)}", fig,
                           f"Joint angles of the {_leg_label(side)}, planned (dashed) and actual (solid), deg: hip "
                           f"(thigh against the upright trunk, > 0 extension), knee (flexion > 0), ankle (shank "
                           f"against the ground, 90 deg upright). " + run_sentence(r)))
    return drawn


def muscle_torques(r: Results) -> list[Drawn]:
    drawn = []
    pushed = r.has("leg.F_ext_x") and np.any(r.get("leg.F_ext_x") != 0) or (
        r.has("leg.F_ext_z") and np.any(r.get("leg.F_ext_z") != 0))
    number = 7 if pushed else 6
    radius = r.scenario.leg_parameters.r if r.scenario else None
    for side in r.sides:
        columns = [(i, f"leg.{side}T{i}") for i in range(1, 6) if r.has(f"leg.{side}T{i}")]
        columns = [(i, c) for i, c in columns if np.any(r.get(c) != 0)]
        if not columns:
            continue
        fig, axes = style.panels(2 if pushed else 1, height=2.3 if pushed else 2.8)
        ax = axes[0, 0]
        for k, (i, c) in enumerate(columns):
            ax.plot(r.time, r.get(c), label=f"T{i}", color=style.SERIES[k])
        ax.set_ylabel("muscle torque [N m]")
        ax.set_title(f"{_leg_label(side)}: muscle torques")
        ax.legend(ncol=len(columns), loc="best")
        style.mark_events(ax, r.push_times)
        if pushed:
            force = axes[1, 0]
            force.plot(r.time, r.get("leg.F_ext_x"), label="F_x", **style.ACTUAL)
            if r.has("leg.F_ext_z"):
                force.plot(r.time, r.get("leg.F_ext_z"), label="F_z", **style.SECOND)
            force.set_ylabel("force on hip [N]")
            force.set_title("external force")
            force.legend(loc="best")
        axes[-1, 0].set_xlabel("time [s]")
        shown = ", ".join(f"T{i}" for i, _ in columns)
        drawn.append(Drawn(f"fig0{number}_muscle_torques{_suffix(side)}", fig,
                           f"Muscle torques {shown} of the {_leg_label(side)} (paper fig. {number}"
                           f"{', with the external force' if pushed else ''}): T_i = (e_i - f_i) r for the pairs, "
                           f"T5 = e5 r, moment arm r = {_num(radius, 'm')}; torques that stay 0 are left out. "
                           + run_sentence(r)))
    return drawn


def _pair_muscles(r: Results, side: str, pair: int, needs: str) -> list[str]:
    return [m for m in PAIRS[pair] if m in r.muscles(side) and r.has(needs.format(side=side, m=m))]


def motor_tracking(r: Results) -> list[Drawn]:
    drawn = []
    for side in r.sides:
        for pair in PAIRS:
            muscles = _pair_muscles(r, side, pair, "drive_{side}{m}.x")
            if not muscles:
                continue
            fig, axes = style.panels(1, len(muscles), height=2.6)
            for ax, m in zip(axes[0], muscles):
                if r.has(f"leg.{side}x_ref_{m}"):
                    ax.plot(r.time, 1e3 * r.get(f"leg.{side}x_ref_{m}"), label="reference", **style.REFERENCE)
                ax.plot(r.time, 1e3 * r.get(f"drive_{side}{m}.x"), label="cable position", **style.ACTUAL)
                if r.has(f"leg.{side}x_joint_{m}"):
                    ax.plot(r.time, 1e3 * r.get(f"leg.{side}x_joint_{m}"), label="joint side", **style.THIRD)
                ax.set_title(f"{side}{m}")
                ax.set_ylabel("cable take-up [mm]")
                ax.set_xlabel("time [s]")
                style.mark_events(ax, r.push_times)
            axes[0, 0].legend(loc="best")
            gains = "; ".join(f"{m}: Kp = {kp:g} V/mm, Kd = {kd:g} V.s/mm"
                              for m, (kp, kd) in ((m, r.gains(m)) for m in muscles))
            number = PAPER_MOTOR_FIGURE.get(pair)
            kind = "biarticular" if pair in GROUPS["bi"] else "monoarticular"
            name = f"fig{number:02d}_motor_pair{pair}" if number else f"motor_pair{pair}"
            paper = f" (paper fig. {number})" if number else ""
            drawn.append(Drawn(name + _suffix(side), fig,
                               f"Motor position control of {kind} muscle{'s' if len(muscles) > 1 else ''} "
                               f"#{pair} of the {_leg_label(side)}{paper}: cable reference from the static "
                               f"muscle law (dashed), cable position (solid) and joint-side displacement "
                               f"M^T q (green), mm. {gains}; {_drive_values(r)}. " + run_sentence(r)))
    return drawn


def _group_grid(r: Results, side: str, group: str, needs: str):
    """Rows = pairs of the group that have a muscle with the needed column, columns = e, f."""
    rows = [(p, [m for m in PAIRS[p] if m in _pair_muscles(r, side, p, needs)]) for p in GROUPS[group]]
    return [(p, ms) for p, ms in rows if ms]


def _muscle_panels(r: Results, needs: str):
    """Per leg side and muscle group with a muscle that has the `needs` column: (side, group,
    rows of `_group_grid`, figure, axes, cells), cells the (row, column, axes, muscle) of every
    muscle panel (the grid's unused panels hidden, the bottom row's x axis labelled)."""
    for side in r.sides:
        for group in GROUPS:
            rows = _group_grid(r, side, group, needs)
            if not rows:
                continue
            cols = max(len(ms) for _, ms in rows)
            fig, axes = style.panels(len(rows), cols, height=1.9)
            cells = []
            for i, (_, ms) in enumerate(rows):
                for j in range(cols):
                    if j < len(ms):
                        cells.append((i, j, axes[i, j], ms[j]))
                    else:
                        axes[i, j].set_visible(False)
            for ax in axes[-1]:
                ax.set_xlabel("time [s]")
            yield side, group, rows, fig, cells


def muscle_forces(r: Results) -> list[Drawn]:
    drawn = []
    for side, group, rows, fig, cells in _muscle_panels(r, "muscle_{side}{m}.f"):
        for i, j, ax, m in cells:
            if r.has(f"leg.{side}f_ref_{m}"):
                ax.plot(r.time, r.get(f"leg.{side}f_ref_{m}"), label="reference", **style.REFERENCE)
            ax.plot(r.time, r.get(f"muscle_{side}{m}.f"), label="muscle force", **style.ACTUAL)
            if r.has(f"muscle_{side}{m}.slack"):
                slack = r.get(f"muscle_{side}{m}.slack") > 0.5
                if slack.any():
                    ax.fill_between(r.time, 0, 1, where=slack, transform=ax.get_xaxis_transform(),
                                    label="slack", **style.SLACK)
            ax.set_title(f"{side}{m}")
            ax.set_ylabel("force [N]")
            style.mark_events(ax, r.push_times)
            if i == j == 0:
                ax.legend(loc="best")
        drawn.append(Drawn(f"muscle_forces_{group}{_suffix(side)}", fig,
                           f"Forces of the {GROUP_NAMES[group]} muscles of the {_leg_label(side)} (rows: pairs "
                           f"{', '.join(str(p) for p, _ in rows)}; extensor e, flexor f): force reference of the "
                           f"distribution (dashed) and the Muscle FMU's force (solid); shaded: slack (no force). "
                           f"{_drive_values(r)}. " + run_sentence(r)))
    return drawn


def motor_electrical(r: Results) -> list[Drawn]:
    drawn = []
    v_max = r.parameter("motor", "V_max")
    for side, group, rows, fig, cells in _muscle_panels(r, "drive_{side}{m}.V"):
        for i, j, ax, m in cells:
            V = r.get(f"drive_{side}{m}.V")
            ax.plot(r.time, V, label="applied V", **style.ACTUAL)
            if r.has(f"drive_{side}{m}.V_demand"):
                limit = 1.5 * max(1.0, float(np.nanmax(np.abs(V), initial=0.0)))
                ax.plot(r.time, np.clip(r.get(f"drive_{side}{m}.V_demand"), -limit, limit),
                        label="demanded (clipped view)", **style.REFERENCE)
            ax.set_ylabel("voltage [V]")
            ax.set_title(f"drive_{side}{m}")
            style.mark_events(ax, r.push_times)
            if r.has(f"drive_{side}{m}.i"):
                current = ax.twinx()
                current.grid(False)
                current.plot(r.time, r.get(f"drive_{side}{m}.i"), label="current", color="tab:red", lw=0.8)
                current.set_ylabel("current [A]", color="tab:red")
                current.spines["right"].set_visible(True)
            if i == j == 0:
                ax.legend(loc="upper left")
        drawn.append(Drawn(f"motor_electrical_{group}{_suffix(side)}", fig,
                           f"Drives of the {GROUP_NAMES[group]} muscles of the {_leg_label(side)}: applied "
                           f"voltage (solid, saturating at +-V_max = {_num(v_max, 'V')}), the controller's "
                           f"unsaturated demand (dashed, clipped to 1.5x the applied range) and current (red, "
                           f"right axis). " + run_sentence(r)))
    return drawn


def hip_path(r: Results) -> list[Drawn]:
    if not r.has("leg.hip_x", "leg.hip_z"):
        return []
    planned = r.has("leg.hip_x_planned", "leg.hip_z_planned")
    fig, axes = style.panels(2 if planned else 1, sharex=False, height=2.4)
    path = axes[0, 0]
    path.plot(r.get("leg.hip_x"), r.get("leg.hip_z"), label="actual", **style.ACTUAL)
    path.set_xlabel("hip x [m]")
    path.set_ylabel("hip z [m]")
    path.set_title("hip path")
    if planned:
        path.plot(r.get("leg.hip_x_planned"), r.get("leg.hip_z_planned"), label="planned", **style.REFERENCE)
        deviation = np.hypot(r.get("leg.hip_x") - r.get("leg.hip_x_planned"), r.get("leg.hip_z") - r.get("leg.hip_z_planned"))
        ax = axes[1, 0]
        ax.plot(r.time, 1e3 * deviation, **style.ACTUAL)
        ax.set_ylabel("deviation [mm]")
        ax.set_xlabel("time [s]")
        ax.set_title("distance of the hip from its plan")
        style.mark_events(ax, r.push_times)
    path.legend(loc="best")
    return [Drawn("hip_path", fig, "Hip path in the x-z plane, actual (solid) and planned (dashed), and the hip's "
                  "distance from the plan over time. " + run_sentence(r))]


def gait_snapshots(r: Results, snapshots: int = 9) -> list[Drawn]:
    rows = np.unique(np.linspace(0, len(r.table) - 1, snapshots).round().astype(int))
    g = gait_geometry.read(r, rows)
    if g is None:
        return []
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    x0, x1, z0, z1 = g.bounds
    width = min(style.WIDTH, max(3.5, 2.6 * (x1 - x0) / (z1 - z0)))
    fig, ax = plt.subplots(figsize=(width + 0.9, 2.6 * 1.1))
    norm = Normalize(float(g.time[0]), float(g.time[-1]) if g.time[-1] > g.time[0] else float(g.time[0]) + 1)
    cmap = plt.get_cmap("viridis")
    styles = ("-", "--")
    for k, t in enumerate(g.time):
        colour = cmap(norm(t))
        for n, (label, points) in enumerate(g.legs.items()):
            ax.plot(points[k, :4, 0], points[k, :4, 1], styles[n % 2], marker="o", ms=2.5, lw=1.1, color=colour,
                    label=(f"{label} leg" if k == 0 and len(g.legs) > 1 else None))
            ax.plot(points[k, 4:, 0], points[k, 4:, 1], styles[n % 2], lw=1.1, color=colour)
    ax.axhline(0, color="k", lw=1)
    ax.set_xlim(x0, x1)
    ax.set_ylim(z0, z1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    fig.colorbar(plt.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, label="time [s]", shrink=0.9)
    if len(g.legs) > 1:
        fig.legend(loc="outside upper center", ncol=len(g.legs))
    times = ", ".join(f"{t:.2f}" for t in g.time)
    return [Drawn("gait_snapshots", fig, f"Stick figure (trunk drawn upright, hip, knee, ankle, flat foot) at "
                  f"t = {times} s, coloured by time; ground at z = 0. " + run_sentence(r, events=False))]


PAPER_FIGURES = (joint_torques, muscle_torques, motor_tracking)
FIGURES = PAPER_FIGURES + (joint_angles, muscle_forces, motor_electrical, hip_path, gait_snapshots)


def draw_all(r: Results, done=None):
    """Every figure the CSV's columns allow, one `Drawn` at a time (open; the caller saves
    and closes it); ``done()`` after each kind of figure (`FIGURES`), for progress."""
    for figure in FIGURES:
        yield from figure(r)
        if done is not None:
            done()
