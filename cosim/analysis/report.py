"""`cosim capacity`'s outputs in one folder: capacity.csv (the figures per posture and
actuation), stiffness.csv, capacity.json (everything needed to recompute and check the
polygons), capacity.png (the paper's fig. 3 at the first posture, or one per given posture)
and capacity_time.png (the figures along a run or plan)."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.leg import MuscleParameters, Phase
from cosim.leg.params import JOINT_NAMES

from .capacity import ACTUATIONS, BUDGETS, Capacity, capacity
from .figures import capacity_figure, co_contraction_figure, time_series_figure
from .leg import Muscles, Posture, StaticLeg
from .series import capacity_table, co_contraction_sweep, holding_forces, stiffness_table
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


def write_capacity(folder: Path, leg: StaticLeg, muscles: Muscles, mp: MuscleParameters, postures: list[Posture],
                   tensions: list[np.ndarray] | None = None, budget: str = "motors", gravity: bool = False,
                   velocity: bool = False, source: str = "") -> CapacityReport:
    """Analyse every posture and write the folder's files (module docstring)."""
    folder.mkdir(parents=True, exist_ok=True)
    results = [capacity(leg, p, muscles, budget, gravity, velocity) for p in postures]
    table = capacity_table(results)
    stiffness = stiffness_table(leg, postures, muscles, mp, tensions)
    files = [folder / "capacity.csv", folder / "stiffness.csv", folder / "capacity.json"]
    table.to_csv(files[0], index=False)
    stiffness.to_csv(files[1], index=False)
    document = {
        "source": source,
        "force": "force the leg exerts on its environment at its end point, F = J^-T (M_c f - b), N; "
                 "b = gravity and velocity torques when included",
        "budget": budget, "budget_rule": BUDGETS[budget],
        "gravity_included": gravity, "velocity_included": velocity,
        "leg": {k: v for k, v in asdict(leg.params).items()}, "legs": leg.legs,
        "muscles": list(muscles.names), "force_max_N": muscles.force_max, "pretension_N": list(muscles.pretension),
        "muscle_law": {"K_N_per_m": mp.K, "K3_N_per_m3": mp.K3, "K_tendon_N_per_m": mp.K_tendon},
        "postures": [_posture_entry(r, leg, muscles) for r in results],
    }
    files[2].write_text(json.dumps(document, indent=1))
    timed = len(postures) > 1 and all(p.time is not None for p in postures)
    chosen = results[:1] if timed else results[:FIGURES_PER_POSTURE]
    for i, result in enumerate(chosen):
        joints = tuple(JOINT_NAMES[j] for j in leg.chain(result.posture.phase).joints)
        name = "capacity.png" if i == 0 else f"capacity_{i + 1}.png"
        files.append(capacity_figure(result, joints, folder / name))
    if timed:
        files.append(time_series_figure(table, folder / "capacity_time.png"))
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


def write_co_contraction(folder: Path, leg: StaticLeg, posture: Posture, muscles: Muscles, mp: MuscleParameters,
                         K3: float, pretension: np.ndarray) -> tuple[pd.DataFrame, list[Path]]:
    """The pretension sweep (`co_contraction_sweep`) with the muscle law's linear spring
    (K3 = 0) and with the progressive K3 (N/m^3): co_contraction_stiffness.csv (both laws,
    column `law`) and co_contraction_stiffness.png."""
    folder.mkdir(parents=True, exist_ok=True)
    laws = {"linear": replace(mp, K3=0.0), f"progressive K3={K3:g}": replace(mp, K3=K3)}
    tables, ellipses = {}, {}
    for law, m in laws.items():
        tables[law] = co_contraction_sweep(leg, posture, muscles, m, pretension)
        shown = pretension[:: max(1, len(pretension) // 4)]
        ellipses[law] = [(p, end_point_stiffness(leg, posture, muscles.names, holding_forces(
            leg, posture, Muscles(muscles.names, muscles.force_max, (float(p),) * 4)), m).ellipse()) for p in shown]
    table = pd.concat([t.assign(law=law) for law, t in tables.items()], ignore_index=True)
    files = [folder / "co_contraction_stiffness.csv"]
    table.to_csv(files[0], index=False)
    files.append(co_contraction_figure(tables, ellipses, folder / "co_contraction_stiffness.png"))
    return table, files
