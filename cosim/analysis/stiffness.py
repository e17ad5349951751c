"""End-point stiffness of a leg held by its muscles (motor cables fixed).

Each taut muscle is a spring from its motor cable to the joint side: the muscle spring
(force K s + K3 s^3, tangent K + 3 K3 s^2, Muscle.mo) in series with the tendon K_tendon,
so its tangent stiffness is k = 1 / (1 / (K + 3 K3 s^2) + 1 / K_tendon) at its tension
(`cosim.leg.muscles.stretch_compliance`); a muscle at zero tension is slack (k = 0).
With the chain torques tau = M_c f, joint-side lengths x_joint = M^T q (their chain-angle
derivative L, `StaticLeg.length_arms`) and the static balance J^T F = tau - g(q) for the
force F the leg exerts on its environment, displacing the end point by dx changes F by
dF = -K_x dx with

    K_x = J^-T (M_c diag(k) L^T + dJ^T/dq F + dg/dq) J^-1        (N/m)

(joint stiffness from the springs; the geometric term of the end-point force F through the
Jacobian's derivative; gravity's own stiffness). With linear springs and every cable taut,
co-contraction (raising both forces of a pair together) keeps tau and k, hence K_x: it
cannot stiffen the leg. With progressive springs k grows with the tension, and so does K_x.

The stiffness ellipse is the image of the unit displacement circle, {K_x u : |u| = 1} (N
per m of displacement); its principal stiffnesses and major-axis direction are those of the
symmetric part of K_x (K_x is symmetric when no muscle crosses the chain's third joint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.leg import MuscleParameters
from cosim.leg.kinematics import A_COM, A_LENGTH, A_MASS, B_COM, B_LENGTH, B_MASS, GRAVITY, S0, S1, pose
from cosim.leg.muscles import stretch_compliance

from .leg import Posture, StaticLeg


def tangent_stiffness(forces: np.ndarray, mp: MuscleParameters) -> np.ndarray:
    """Cable stiffness d f / d stretch (N/m) of each muscle at tension f (N); 0 if slack."""
    f = np.asarray(forces, dtype=float)
    return np.where(f > 0, 1.0 / np.maximum(stretch_compliance(f, mp), 1e-300), 0.0)


def geometric_stiffness(leg: StaticLeg, posture: Posture, force: np.ndarray) -> np.ndarray:
    """d (J^T F) / dq at fixed F (N m/rad), 2x2: -s_i s_j (p_j . F) with p_a the end point
    and p_b the distal link's vector (eq. 6 differentiated)."""
    c = leg.chain(posture.phase).packed
    q2 = leg.chain_angles(posture)[0]
    ca, sa, cab, sab = pose(c, float(q2[0]), float(q2[1]))[:4]
    distal = c[B_LENGTH] * np.array([cab, sab])
    tip = c[A_LENGTH] * np.array([ca, sa]) + distal
    s0, s1 = c[S0], c[S1]
    pf, df = float(tip @ force), float(distal @ force)
    return -np.array([[s0 * s0 * pf, s0 * s1 * df], [s1 * s0 * df, s1 * s1 * df]])


def gravity_stiffness(leg: StaticLeg, posture: Posture) -> np.ndarray:
    """d g / dq (N m/rad), 2x2, of the gravity torque g(q) of eq. (10)."""
    c = leg.chain(posture.phase).packed
    q2 = leg.chain_angles(posture)[0]
    sa, sab = pose(c, float(q2[0]), float(q2[1]))[1], pose(c, float(q2[0]), float(q2[1]))[3]
    g = c[GRAVITY]
    wb = c[B_MASS] * c[B_COM] * g
    wa = (c[A_MASS] * c[A_COM] + c[B_MASS] * c[A_LENGTH]) * g
    s0, s1 = c[S0], c[S1]
    return -np.array([[s0 * s0 * (wa * sa + wb * sab), s0 * s1 * wb * sab],
                      [s1 * s0 * wb * sab, s1 * s1 * wb * sab]])


@dataclass(frozen=True)
class Stiffness:
    """End-point stiffness K (N/m, 2x2), the end-point force F (N) it was taken at, the
    principal stiffnesses (N/m, major first) and the major axis angle from +x (rad)."""

    matrix: np.ndarray
    force: np.ndarray
    principal: tuple[float, float]
    angle: float

    def ellipse(self, points: int = 73) -> np.ndarray:
        """Points (N per m) of {K u : |u| = 1}, shape (points, 2)."""
        t = np.linspace(0, 2 * np.pi, points)
        return (self.matrix @ np.vstack([np.cos(t), np.sin(t)])).T


def end_point_stiffness(leg: StaticLeg, posture: Posture, names: tuple[str, ...], forces: np.ndarray,
                        mp: MuscleParameters, gravity: bool = True) -> Stiffness:
    """K_x (module docstring) with the muscles `names` at tensions `forces` (N); gravity
    False drops g(q) from the balance and its stiffness."""
    arms = leg.torque_arms(posture.phase, names)
    k = tangent_stiffness(forces, mp)
    joint = arms @ np.diag(k) @ leg.length_arms(posture.phase, names).T
    Jinv = np.linalg.inv(leg.jacobian(posture))
    force = Jinv.T @ (arms @ np.asarray(forces, dtype=float) - leg.bias(posture, gravity, velocity=False))
    joint = joint + geometric_stiffness(leg, posture, force)
    if gravity:
        joint = joint + gravity_stiffness(leg, posture)
    K = Jinv.T @ joint @ Jinv
    values, vectors = np.linalg.eigh((K + K.T) / 2)
    major = vectors[:, 1]
    angle = math.atan2(major[1], major[0])
    angle = angle - math.pi if angle > math.pi / 2 else angle + math.pi if angle <= -math.pi / 2 else angle
    return Stiffness(K, force, (float(values[1]), float(values[0])), angle)
