"""Figures of the capacity and stiffness analyses (matplotlib, Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from .capacity import ACTUATIONS, Capacity  # noqa: E402

STYLE = {"muscles": dict(color="tab:red", lw=2.0, ls="-"),
         "monoarticular": dict(color="tab:blue", lw=1.5, ls="--"),
         "conventional": dict(color="black", lw=1.5, ls="-")}
LABEL = {"muscles": "muscles (mono + biarticular)", "monoarticular": "monoarticular muscles only",
         "conventional": "conventional, one motor per joint"}


def direction_labels(result: Capacity) -> dict[str, str]:
    """Muscle -> 'D<k>', k counting the end-point force directions counter-clockwise from +x
    (the paper's D1-D6 for three muscle pairs; a pair's two muscles point opposite ways)."""
    angle = {m: math.atan2(g[1], g[0]) % (2 * math.pi) for m, g in result.force_generators.items()}
    return {m: f"D{k + 1}" for k, m in enumerate(sorted(angle, key=angle.get))}


def _closed(v: np.ndarray) -> np.ndarray:
    return np.vstack([v, v[:1]])


def capacity_figure(result: Capacity, joints: tuple[str, str], path: Path) -> Path:
    """The paper's fig. 3: the polygons of every actuation in joint-torque space (left) and
    end-point force space (right); each muscle's generator drawn from the origin and
    labelled with its direction D1..Dn."""
    fig, (ax_t, ax_f) = plt.subplots(1, 2, figsize=(12, 5.5))
    labels = direction_labels(result)
    for ax, polygons, generators in ((ax_t, result.torque_polygons, result.torque_generators),
                                     (ax_f, result.polygons, result.force_generators)):
        for actuation in ACTUATIONS:
            v = _closed(polygons[actuation].vertices)
            ax.plot(v[:, 0], v[:, 1], label=LABEL[actuation], **STYLE[actuation])
        ax.plot([0], [0], "k+", ms=10)
        for m, g in generators.items():
            ax.annotate("", xy=g, xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="tab:green"))
            ax.annotate(f"{labels[m]} {m}", xy=g, color="tab:green", fontsize=9)
    t = result.posture
    ax_t.set(xlabel=f"{joints[0]} torque (N m)", ylabel=f"{joints[1]} torque (N m)", title="joint torques")
    ax_t.set_aspect("equal", adjustable="datalim")
    ax_f.set(xlabel="F_x (N)", ylabel="F_z (N)", title="end-point force the leg exerts (axes scaled separately)")
    ax_t.legend(loc="lower right", fontsize=8)
    fig.suptitle(f"{t.phase.value} leg, hip {t.q[0]:.3f}, knee {t.q[1]:.3f}, ankle {t.q[2]:.3f} rad"
                 + ("" if t.time is None else f", t = {t.time:g} s"))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def time_series_figure(table: pd.DataFrame, path: Path) -> Path:
    """Area, minimum force and isotropy of each actuation against time."""
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for actuation in ACTUATIONS:
        rows = table[table["actuation"] == actuation]
        for ax, column in zip(axes, ("area_N2", "min_force_N", "isotropy")):
            ax.plot(rows["time"], rows[column], label=LABEL[actuation], **STYLE[actuation])
    for ax, label in zip(axes, ("area (N^2)", "minimum force (N)", "isotropy F_min / F_max")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_yscale("log")
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def co_contraction_figure(tables: dict[str, pd.DataFrame], ellipses: dict[str, list], path: Path) -> Path:
    """Principal end-point stiffnesses against pretension per spring law (left) and the
    stiffness ellipses at a few pretensions (right)."""
    fig, (ax_k, ax_e) = plt.subplots(1, 2, figsize=(12, 5))
    for (law, table), color in zip(tables.items(), ("tab:blue", "tab:red")):
        ax_k.plot(table["pretension_N"], table["k_major_N_per_m"], color=color, label=f"{law}, major")
        ax_k.plot(table["pretension_N"], table["k_minor_N_per_m"], color=color, ls="--", label=f"{law}, minor")
        for p, e in ellipses[law]:
            ax_e.plot(e[:, 0], e[:, 1], color=color, alpha=0.4 + 0.6 * p / max(1.0, table["pretension_N"].max()))
    ax_k.set(xlabel="pretension of every pair (N)", ylabel="principal stiffness (N/m)", yscale="log",
             title="end-point stiffness under co-contraction")
    ax_k.legend(fontsize=8)
    ax_k.grid(alpha=0.3)
    ax_e.set(xlabel="K_x u, x (N/m)", ylabel="K_x u, z (N/m)", title="stiffness ellipses (darker: more pretension)")
    ax_e.set_aspect("equal", adjustable="datalim")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
