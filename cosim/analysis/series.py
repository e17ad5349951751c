"""Capacity and stiffness figures over many postures: the recorded times of a results CSV,
the planned motion of a stance scenario, and a sweep over co-contraction (pretension)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cosim.leg import DistributionParameters, GaitParameters, MuscleParameters, Phase, distribute
from cosim.leg import MUSCLES, joint_reference, stance_target
from cosim.leg.kinematics import full_angles
from cosim.leg.params import JOINT_NAMES

from .capacity import ACTUATIONS, Capacity
from .leg import PAIRS, Muscles, Posture, StaticLeg
from .stiffness import end_point_stiffness



def recorded_postures(results: pd.DataFrame, prefix: str = "leg.") -> list[Posture]:
    """One posture per row of a results table with columns `<prefix>q_hip`, `q_knee`,
    `q_ankle` (rad), optionally `qd_*` (rad/s) and `phase` (1 stance, 0 swing; default
    stance). Raises KeyError naming a missing angle column."""
    q = results[[f"{prefix}q_{j}" for j in JOINT_NAMES]].to_numpy(dtype=float)
    rates = [f"{prefix}qd_{j}" for j in JOINT_NAMES]
    qd = results[rates].to_numpy(dtype=float) if all(c in results for c in rates) else np.zeros_like(q)
    phase = results[f"{prefix}phase"].to_numpy() if f"{prefix}phase" in results else np.ones(len(q))
    time = results["time"].to_numpy(dtype=float) if "time" in results else np.full(len(q), np.nan)
    # the recorded angles satisfy the sum pi/2 to rounding; put the rounding on the free joint
    out = []
    for qi, qdi, ph, t in zip(q, qd, phase, time):
        p = Phase.STANCE if ph >= 0.5 else Phase.SWING
        free = 0 if p is Phase.STANCE else 2
        qi = qi.copy()
        qi[free] = np.pi / 2 - (qi.sum() - qi[free])
        out.append(Posture(qi, p, qdi, None if np.isnan(t) else float(t)))
    return out


def planned_postures(leg: StaticLeg, gait: GaitParameters, times: np.ndarray) -> list[Posture]:
    """The stance leg's planned postures (inverse kinematics of the planned hip path
    relative to the foot, step 0) at `times` (s)."""
    ch = leg.chain(Phase.STANCE)
    out = []
    for t in times:
        target = stance_target(gait, 0, float(t))
        q2, qd2, _ = joint_reference(ch, target.p, target.v, target.a)
        q, qd = full_angles(ch, q2, qd2)
        out.append(Posture(q, Phase.STANCE, qd, float(t)))
    return out


def capacity_table(results: list[Capacity]) -> pd.DataFrame:
    """One row per analysed posture and actuation: time (s), phase, angles (rad), end point
    (m), vertices, area (N^2), min_force, max_force (N), isotropy (1)."""
    rows = []
    for result in results:
        posture = result.posture
        for actuation in ACTUATIONS:
            polygon = result.polygons[actuation]
            rows.append({
                "time": posture.time, "phase": posture.phase.value,
                **{f"q_{j}": float(posture.q[i]) for i, j in enumerate(JOINT_NAMES)},
                "end_x": float(result.end_point[0]), "end_z": float(result.end_point[1]),
                "actuation": actuation, "vertices": len(polygon.vertices), "area_N2": polygon.area,
                "min_force_N": polygon.min_force, "max_force_N": polygon.max_force, "isotropy": polygon.isotropy,
            })
    return pd.DataFrame(rows)


def stiffness_row(leg: StaticLeg, posture: Posture, muscles: Muscles, mp: MuscleParameters,
                  tensions: np.ndarray | None = None) -> dict:
    """End-point stiffness at the posture with the given muscle tensions (N), else the forces
    holding the posture (`holding_forces`): time (s), principal stiffnesses (N/m), major axis
    angle (rad), end-point force (N); one row of stiffness.csv."""
    f = tensions if tensions is not None else holding_forces(leg, posture, muscles)
    K = end_point_stiffness(leg, posture, muscles.names, f, mp)
    return {"time": posture.time, "k_major_N_per_m": K.principal[0], "k_minor_N_per_m": K.principal[1],
            "major_angle_rad": K.angle, "force_x_N": K.force[0], "force_z_N": K.force[1]}


def holding_forces(leg: StaticLeg, posture: Posture, muscles: Muscles) -> np.ndarray:
    """Muscle forces (N, `muscles.names` order) holding the posture against gravity, by the
    controller's own distribution (qp: pull-only, each pair's slack side at its pretension),
    with no end-point force."""
    pretension = tuple(p if set(pair) <= set(muscles.names) else 0.0 for pair, p in zip(PAIRS, muscles.pretension))
    dp = DistributionParameters(method="qp", pretension=pretension, force_limit=muscles.force_max)
    forces = distribute(leg.bias(posture, velocity=False), posture.phase, leg.params, dp).forces
    return np.array([forces[MUSCLES.index(m)] for m in muscles.names])


def co_contraction_sweep(leg: StaticLeg, posture: Posture, muscles: Muscles, mp: MuscleParameters,
                         pretension: np.ndarray) -> pd.DataFrame:
    """End-point stiffness holding `posture` with the same pretension (N) on every pair the
    muscles complete: per pretension the principal stiffnesses (N/m), the major axis angle
    (rad), K_x's entries and the joint torques (N m), which co-contraction leaves unchanged."""
    rows = []
    for p in pretension:
        m = Muscles(muscles.names, muscles.force_max, (float(p),) * 4)
        f = holding_forces(leg, posture, m)
        K = end_point_stiffness(leg, posture, m.names, f, mp)
        tau = leg.torque_arms(posture.phase, m.names) @ f
        rows.append({"pretension_N": float(p), "k_major_N_per_m": K.principal[0], "k_minor_N_per_m": K.principal[1],
                     "major_angle_rad": K.angle, "Kxx": K.matrix[0, 0], "Kxz": K.matrix[0, 1],
                     "Kzx": K.matrix[1, 0], "Kzz": K.matrix[1, 1], "tau_0_Nm": tau[0], "tau_1_Nm": tau[1],
                     "taut_muscles": int(np.count_nonzero(f > 0))})
    return pd.DataFrame(rows)
