"""Figures of the capacity and stiffness analyses in cosim's figure style: each a
`figure_style.Drawn` (open figure, file stem, caption) for `figure_style.write`.

Captions state what is drawn and then `context`, the analysis's values (source, muscles and
their force bounds, the budget rule, the muscle law, gravity and velocity terms), written by
the caller (`cosim.analysis.report`)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd

from cosim import figure_style as style
from cosim.figure_style import Drawn

from .capacity import ACTUATIONS, Capacity
from .leg import Posture

LINES = {"muscles": dict(color="tab:red", lw=1.5, ls="-"),
         "monoarticular": dict(color="tab:blue", lw=1.2, ls="--"),
         "conventional": dict(color="0.15", lw=1.2, ls="-")}
LABEL = {"muscles": "muscles (mono + biarticular)", "monoarticular": "monoarticular muscles only",
         "conventional": "conventional, one motor per joint"}
GENERATOR = "tab:green"


def direction_labels(result: Capacity) -> dict[str, str]:
    """Muscle -> 'D<k>', k counting the end-point force directions counter-clockwise from +x
    (the paper's D1-D6 for three muscle pairs; a pair's two muscles point opposite ways)."""
    angle = {m: math.atan2(g[1], g[0]) % (2 * math.pi) for m, g in result.force_generators.items()}
    return {m: f"D{k + 1}" for k, m in enumerate(sorted(angle, key=angle.get))}


def posture_text(t: Posture) -> str:
    return (f"{t.phase.value} leg at hip {t.q[0]:.3f}, knee {t.q[1]:.3f}, ankle {t.q[2]:.3f} rad"
            + ("" if t.time is None else f" (t = {t.time:g} s)"))


def _closed(v: np.ndarray) -> np.ndarray:
    return np.vstack([v, v[:1]])


def _label_generators(ax, generators: dict[str, np.ndarray], labels: dict[str, str]) -> list:
    """Each generator drawn from the origin, labelled at its tip on the side away from the
    origin; returns the labels."""
    texts = []
    for m, g in generators.items():
        ax.annotate("", xy=g, xytext=(0, 0), arrowprops=dict(arrowstyle="->", color=GENERATOR, lw=0.9))
        texts.append(ax.annotate(f"{labels[m]} {m}", xy=g, xytext=(3 * np.sign(g[0]), 3 * np.sign(g[1])),
                                 textcoords="offset points", color=GENERATOR, fontsize=7,
                                 ha="left" if g[0] >= 0 else "right", va="bottom" if g[1] >= 0 else "top"))
    return texts


def _separate(fig, texts: list, passes: int = 20) -> None:
    """Shift labels (offset annotations) up or down, away from the origin, until no two
    overlap: nearly parallel generators end close together. Lays the figure out first."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for _ in range(passes):
        boxes = [t.get_window_extent(renderer) for t in texts]
        clashes = [(a, b) for a, b in itertools.combinations(range(len(texts)), 2) if boxes[a].overlaps(boxes[b])]
        if not clashes:
            return
        for _, b in clashes:
            dx, dy = texts[b].get_position()
            step = boxes[b].height * 72 / fig.dpi + 1  # points
            texts[b].set_position((dx, dy + (step if dy >= 0 else -step)))


def capacity_figure(result: Capacity, joints: tuple[str, str], context: str, name: str = "capacity") -> Drawn:
    """The paper's fig. 3: the polygons of every actuation in joint-torque space (left) and
    end-point force space (right); each muscle's generator drawn from the origin and
    labelled with its direction D1..Dn."""
    fig, axes = style.panels(1, 2, height=3.4, sharex=False)
    ax_t, ax_f = axes[0]
    labels = direction_labels(result)
    texts = []
    for ax, polygons, generators in ((ax_t, result.torque_polygons, result.torque_generators),
                                     (ax_f, result.polygons, result.force_generators)):
        for actuation in ACTUATIONS:
            v = _closed(polygons[actuation].vertices)
            ax.plot(v[:, 0], v[:, 1], label=LABEL[actuation] if ax is ax_t else None, **LINES[actuation])
        ax.plot([0], [0], "k+", ms=8)
        texts += _label_generators(ax, generators, labels)
    ax_t.set(xlabel=f"{joints[0]} torque [N m]", ylabel=f"{joints[1]} torque [N m]", title="joint torques")
    ax_t.set_aspect("equal", adjustable="datalim")
    ax_f.set(xlabel="F_x [N]", ylabel="F_z [N]", title="end-point force the leg exerts")
    fig.legend(loc="outside upper center", ncol=3)
    _separate(fig, texts)
    limits = ", ".join(f"{tau:.4g}" for tau in result.torque_limits)
    caption = (f"Force capacity (paper fig. 3) of the {posture_text(result.posture)}: the joint torques (left, N m; "
               f"{joints[0]} and {joints[1]}) and the end-point force the leg exerts on its environment (right, N; "
               f"axes scaled separately) that the muscles (red), the monoarticular muscles alone (blue, dashed) and "
               f"a conventional leg with one motor per joint (black; |tau| <= {limits} N m) can produce. Green: "
               f"each muscle's generator, the torque or force its whole force range adds, labelled with its "
               f"direction D1..Dn counter-clockwise from +x; +: zero force. {context}")
    return Drawn(name, fig, caption)


def time_series_figure(table: pd.DataFrame, context: str, name: str = "capacity_time") -> Drawn:
    """Area, minimum force and isotropy of each actuation against time."""
    fig, axes = style.panels(3, height=1.8)
    for actuation in ACTUATIONS:
        rows = table[table["actuation"] == actuation]
        for ax, column in zip(axes[:, 0], ("area_N2", "min_force_N", "isotropy")):
            ax.plot(rows["time"], rows[column], label=LABEL[actuation], **LINES[actuation])
    for ax, label in zip(axes[:, 0], ("area [N^2]", "minimum force [N]", "isotropy [1]")):
        ax.set_ylabel(label)
    axes[0, 0].set_yscale("log")
    axes[-1, 0].set_xlabel("time [s]")
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="outside upper center", ncol=3)
    times = table["time"]
    caption = (f"Force capacity along the motion, {table['time'].nunique()} postures from t = {times.min():g} to "
               f"{times.max():g} s: area of each actuation's end-point force polygon (log scale), its minimum "
               f"force (the largest force available in every direction; < 0: the leg cannot hold its bias) and "
               f"isotropy (minimum / maximum force). {context}")
    return Drawn(name, fig, caption)


def co_contraction_figure(tables: dict[str, pd.DataFrame], ellipses: dict[str, list], context: str,
                          name: str = "co_contraction_stiffness") -> Drawn:
    """Principal end-point stiffnesses against pretension per spring law (left) and the
    stiffness ellipses at a few pretensions (right)."""
    fig, axes = style.panels(1, 2, height=3.2, sharex=False)
    ax_k, ax_e = axes[0]
    for (law, table), color in zip(tables.items(), ("tab:blue", "tab:red")):
        ax_k.plot(table["pretension_N"], table["k_major_N_per_m"], color=color, label=f"{law}, major")
        ax_k.plot(table["pretension_N"], table["k_minor_N_per_m"], color=color, ls="--", label=f"{law}, minor")
        for p, e in ellipses[law]:  # the first law's (smaller) ellipses on top
            ax_e.plot(e[:, 0], e[:, 1], color=color, alpha=0.4 + 0.6 * p / max(1.0, table["pretension_N"].max()),
                      zorder=3 if law == next(iter(tables)) else 2)
    ax_k.set(xlabel="pretension of every pair [N]", ylabel="principal stiffness [N/m]",
             title="stiffness under co-contraction")
    ax_k.set_yscale("symlog", linthresh=100.0)
    ax_e.set(xlabel="K_x u, x [N/m]", ylabel="K_x u, z [N/m]", title="stiffness ellipses")
    ax_e.set_aspect("equal", adjustable="datalim")
    fig.legend(*ax_k.get_legend_handles_labels(), loc="outside upper center", ncol=2)
    shown = {law: ", ".join(f"{p:g}" for p, _ in e) for law, e in ellipses.items()}
    first = next(iter(tables.values()))["pretension_N"]
    caption = (f"End-point stiffness holding the posture under co-contraction, the same pretension on every "
               f"complete pair ({first.min():g} to {first.max():g} N, {len(first)} values), for each spring law "
               f"(blue: {list(tables)[0]}, red: {list(tables)[-1]}): principal stiffnesses (left; solid major, "
               f"dashed minor; linear scale within +-100 N/m, logarithmic beyond) and the ellipses "
               f"{{K_x u : |u| = 1}} (right) at pretensions {shown[list(tables)[0]]} N, darker with more "
               f"pretension. {context}")
    return Drawn(name, fig, caption)
