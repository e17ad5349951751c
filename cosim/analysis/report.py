"""`cosim capacity`'s outputs in one folder: capacity.csv (the figures per posture and
actuation), stiffness.csv, capacity.json (everything needed to recompute and check the
polygons), the figures (`figure_style.write`, every chosen format, captions.md):
capacity (the paper's fig. 3 at the first posture, or one per given posture) and
capacity_time (the figures along a run or plan); and `cosim stiffness`'s pretension sweep."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from cosim import figure_style as style
from cosim import progress
from cosim.leg import MuscleParameters, Phase
from cosim.leg.params import JOINT_NAMES

from .capacity import ACTUATIONS, BUDGETS, Capacity, capacity
from .figures import capacity_figure, co_contraction_figure, posture_text, time_series_figure
from .leg import Muscles, Posture, StaticLeg
from .series import capacity_table, co_contraction_sweep, holding_forces, stiffness_row
from .stiffness import end_point_stiffness

FIGURES_PER_POSTURE = 12
"""Postures given by hand get one fig. 3 each, up to this many."""


@dataclass(frozen=True)
class CapacityReport:
    table: pd.DataFrame
    stiffness: pd.DataFrame
    files: list[Path]


def _posture_entry(result: Capacity, leg: StaticLeg, muscles: Muscles) -> dict:
    p = result.posture
    actuations = {}
    for actuation in ACTUATIONS:
        polygon = result.polygons[actuation]
        actuations[actuation] = {
            "n_vertices": len(polygon.vertices), "vertices_N": polygon.vertices.tolist(),
            "area_N2": polygon.area, "min_force_N": polygon.min_force, "max_force_N": polygon.max_force,
            "isotropy": polygon.isotropy}
    actuations["conventional"]["torque_limits_Nm"] = result.torque_limits.tolist()
    joints = [JOINT_NAMES[j] for j in leg.chain(p.phase).joints]
    return {
        "time_s": p.time, "phase": p.phase.value,
        "joint_angles_rad": {j: float(p.q[i]) for i, j in enumerate(JOINT_NAMES)},
        "joint_rates_rad_per_s": {j: float(p.qd[i]) for i, j in enumerate(JOINT_NAMES)},
        "end_point_m": {"x": float(result.end_point[0]), "z": float(result.end_point[1]),
                        "relative_to": "ankle" if p.phase is Phase.STANCE else "hip",
                        "point": "hip" if p.phase is Phase.STANCE else "ankle"},
        "driven_joints": joints,
        "muscle_force_bounds_N": {m: [float(lo), float(hi)] for m, lo, hi in zip(muscles.names, muscles.lower, muscles.upper)},
        "moment_arms_m": leg.torque_arms(p.phase, muscles.names).tolist(),
        "jacobian_m_per_rad": leg.jacobian(p).tolist(),
        "actuations": actuations,
    }


def _muscles_text(muscles: Muscles, mp: MuscleParameters) -> str:
    pretension = ", ".join(f"{p:g}" for p in muscles.pretension)
    return (f"Muscles {', '.join(muscles.names)}, each force in [pretension, force_max], force_max = "
            f"{muscles.force_max:g} N, pretension of pairs 1-4 {pretension} N (e5: 0); muscle spring K = {mp.K:g} N/m, "
            f"K3 = {mp.K3:g} N/m^3, tendon {mp.K_tendon:g} N/m")


def capacity_context(source: str, muscles: Muscles, mp: MuscleParameters, budget: str, gravity: bool,
                     velocity: bool) -> str:
    """The values of a capacity analysis, for its captions."""
    bias = " and ".join(name for name, on in (("gravity", gravity), ("velocity", velocity)) if on)
    return (f"Source: {source}. {_muscles_text(muscles, mp)}. Conventional leg: {BUDGETS[budget]} (budget "
            f"'{budget}'). " + (f"Shifted by the {bias} torques." if bias else "No gravity or velocity torques (b = 0)."))


def write_capacity(folder: Path, leg: StaticLeg, muscles: Muscles, mp: MuscleParameters, postures: list[Posture],
                   tensions: list[np.ndarray] | None = None, budget: str = "motors", gravity: bool = False,
                   velocity: bool = False, source: str = "", formats=("png",),
                   dpi: int = style.DEFAULT_DPI) -> CapacityReport:
    """Analyse every posture and write the folder's files (module docstring) with the figures
    in every format at `dpi`; progress (`cosim.progress`) per posture, then per figure."""
    folder.mkdir(parents=True, exist_ok=True)
    results, rows = [], []
    with progress.bar(len(postures), "capacity", "posture") as bar:
        for i, p in enumerate(postures):
            results.append(capacity(leg, p, muscles, budget, gravity, velocity))
            rows.append(stiffness_row(leg, p, muscles, mp, tensions[i] if tensions is not None else None))
            bar.update()
    table = capacity_table(results)
    stiffness = pd.DataFrame(rows)
    files = [folder / "capacity.csv", folder / "stiffness.csv", folder / "capacity.json"]
    table.to_csv(files[0], index=False)
    stiffness.to_csv(files[1], index=False)
    document = {
        "source": source,
        "force": "force the leg exerts on its environment at its end point, F = J^-T (M_c f - b), N; "
                 "b = gravity and velocity torques when included",
        "budget": budget, "budget_rule": BUDGETS[budget],
        "gravity_included": gravity, "velocity_included": velocity,
        "leg": {k: v for k, v in asdict(leg.params).items()},
        "muscles": list(muscles.names), "force_max_N": muscles.force_max, "pretension_N": list(muscles.pretension),
        "muscle_law": {"K_N_per_m": mp.K, "K3_N_per_m3": mp.K3, "K_tendon_N_per_m": mp.K_tendon},
        "postures": [_posture_entry(r, leg, muscles) for r in results],
    }
    files[2].write_text(json.dumps(document, indent=1))
    timed = len(postures) > 1 and all(p.time is not None for p in postures)
    chosen = results[:1] if timed else results[:FIGURES_PER_POSTURE]
    context = capacity_context(source, muscles, mp, budget, gravity, velocity)

    def draw():
        for i, result in enumerate(chosen):
            joints = tuple(JOINT_NAMES[j] for j in leg.chain(result.posture.phase).joints)
            yield capacity_figure(result, joints, context, "capacity" if i == 0 else f"capacity_{i + 1}")
        if timed:
            yield time_series_figure(table, context)

    with progress.bar(len(chosen) + timed, "capacity", "figure") as bar:
        files += style.write(draw, folder, formats, dpi, f"Figures of cosim capacity {source}", done=bar.update)
    return CapacityReport(table, stiffness, files)


def summary(report: CapacityReport) -> pd.DataFrame:
    """Per actuation: the figures at the first posture and the range of the minimum force
    and isotropy over all postures."""
    rows = []
    for actuation, group in report.table.groupby("actuation", sort=False):
        first = group.iloc[0]
        rows.append({"actuation": actuation, "vertices": int(first["vertices"]), "area_N2": first["area_N2"],
                     "min_force_N": first["min_force_N"], "max_force_N": first["max_force_N"],
                     "isotropy": first["isotropy"], "min_force_lowest_N": group["min_force_N"].min(),
                     "min_force_highest_N": group["min_force_N"].max(), "postures": len(group)})
    return pd.DataFrame(rows)


def co_contraction_laws(leg: StaticLeg, posture: Posture, muscles: Muscles, mp: MuscleParameters, K3: float,
                        pretension: np.ndarray) -> tuple[dict[str, pd.DataFrame], dict[str, list]]:
    """Per spring law (the muscle law's linear spring, K3 = 0, and the progressive K3, N/m^3)
    the pretension sweep (`co_contraction_sweep`) and the stiffness ellipses at about five of
    its pretensions, [(pretension N, ellipse points N/m)]; progress per law."""
    laws = {"linear": replace(mp, K3=0.0), f"progressive K3={K3:g}": replace(mp, K3=K3)}
    tables, ellipses = {}, {}
    with progress.bar(len(laws), "stiffness", "spring law") as bar:
        for law, m in laws.items():
            tables[law] = co_contraction_sweep(leg, posture, muscles, m, pretension)
            shown = pretension[:: max(1, len(pretension) // 4)]
            ellipses[law] = [(p, end_point_stiffness(leg, posture, muscles.names, holding_forces(
                leg, posture, Muscles(muscles.names, muscles.force_max, (float(p),) * 4)), m).ellipse()) for p in shown]
            bar.update()
    return tables, ellipses


def co_contraction_context(posture: Posture, muscles: Muscles, mp: MuscleParameters, source: str) -> str:
    """The values of a pretension sweep, for its caption."""
    return (f"Posture: {posture_text(posture)}. Source: {source}. {_muscles_text(muscles, mp)} (here the "
            f"pretension is swept and K3 is each law's); the forces holding the posture from the controller's qp "
            f"distribution (pull-only, no end-point force).")


def write_co_contraction(folder: Path, leg: StaticLeg, posture: Posture, muscles: Muscles, mp: MuscleParameters,
                         K3: float, pretension: np.ndarray, source: str = "", formats=("png",),
                         dpi: int = style.DEFAULT_DPI) -> tuple[pd.DataFrame, list[Path]]:
    """The pretension sweep (`co_contraction_sweep`) with the muscle law's linear spring
    (K3 = 0) and with the progressive K3 (N/m^3): co_contraction_stiffness.csv (both laws,
    column `law`) and the figure co_contraction_stiffness in every format at `dpi`."""
    folder.mkdir(parents=True, exist_ok=True)
    tables, ellipses = co_contraction_laws(leg, posture, muscles, mp, K3, pretension)
    table = pd.concat([t.assign(law=law) for law, t in tables.items()], ignore_index=True)
    files = [folder / "co_contraction_stiffness.csv"]
    table.to_csv(files[0], index=False)
    context = co_contraction_context(posture, muscles, mp, source)
    files += style.write(lambda: [co_contraction_figure(tables, ellipses, context)], folder, formats, dpi,
                         f"Figures of cosim stiffness {source}")
    return table, files
