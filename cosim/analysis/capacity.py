"""Force capacity of a leg at a posture for three actuations (the paper's fig. 3):

- muscles: the scenario's muscles, each force in [pretension, force_max] (a zonotope with
  one generator per muscle; the paper's stance set e2, f2, e4, f4, e5 gives a hexagon);
- monoarticular: the same muscles without the biarticular ones (e3, f3, e5), the paper's
  parallelogram drawn beside the hexagon;
- conventional: one motor per driven joint with a symmetric torque limit set by an equal
  actuator budget (`BUDGETS`), a parallelogram.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .leg import BIARTICULAR, Muscles, Posture, StaticLeg
from .polytope import Polygon, zonotope

ACTUATIONS = ("muscles", "monoarticular", "conventional")

BUDGETS = ("motors", "joints")
"""Equal-budget rules for the conventional leg's joint torque limits tau_max (N m):
- motors (default): equal installed motor capacity. Every muscle has one motor drive of
  peak cable force force_max on the pulley radius r, i.e. peak torque force_max r; the
  conventional leg's two joint motors share the same total, n force_max r with n the
  muscles acting on the chain, equally: tau_max = n force_max r / 2 per joint. With one
  motor size and the same joint speed this is equal peak power and equal motor mass.
- joints: equal joint strength. Each joint motor gets the largest torque magnitude the
  muscles can produce at that joint (knee: e2 + e5 = 2 force_max r for the stance set)."""


def force_map(leg: StaticLeg, posture: Posture) -> np.ndarray:
    """J^-T (1/m): end-point force (N) the leg exerts on its environment per chain torque."""
    return np.linalg.inv(leg.jacobian(posture)).T


def muscle_polygon(leg: StaticLeg, posture: Posture, muscles: Muscles, bias: np.ndarray | None = None) -> Polygon:
    """Forces F = J^-T (M_c f - bias) (N) for f in [muscles.lower, muscles.upper]."""
    A = force_map(leg, posture)
    shift = None if bias is None else -A @ bias
    return zonotope(A @ leg.torque_arms(posture.phase, muscles.names), muscles.lower, muscles.upper, shift)


def conventional_polygon(leg: StaticLeg, posture: Posture, torque_limits: np.ndarray,
                         bias: np.ndarray | None = None) -> Polygon:
    """Forces F = J^-T (tau - bias) (N) for |tau_j| <= torque_limits_j (N m)."""
    A = force_map(leg, posture)
    limits = np.asarray(torque_limits, dtype=float)
    return zonotope(A, -limits, limits, None if bias is None else -A @ bias)


def torque_limits(leg: StaticLeg, posture: Posture, muscles: Muscles, budget: str = "motors") -> np.ndarray:
    """The conventional leg's joint torque limits (N m) under `budget` (see BUDGETS)."""
    arms = leg.torque_arms(posture.phase, muscles.names)
    if budget == "motors":
        acting = int(np.count_nonzero(np.any(arms != 0, axis=0)))
        return np.full(2, acting * muscles.force_max * leg.params.r / 2)
    if budget == "joints":
        up = np.where(arms > 0, arms * muscles.upper, arms * muscles.lower).sum(axis=1)
        down = np.where(arms < 0, arms * muscles.upper, arms * muscles.lower).sum(axis=1)
        return np.maximum(up, -down)
    raise ValueError(f"unknown budget {budget!r}; choose one of {', '.join(BUDGETS)}")


@dataclass(frozen=True)
class Capacity:
    """The force polygons (N) of each actuation at one posture, the conventional torque
    limits (N m) and each muscle's unit force direction at the end point."""

    posture: Posture
    end_point: np.ndarray
    polygons: dict[str, Polygon]
    torque_limits: np.ndarray
    directions: dict[str, np.ndarray]


def capacity(leg: StaticLeg, posture: Posture, muscles: Muscles, budget: str = "motors",
             gravity: bool = False, velocity: bool = False) -> Capacity:
    """The three actuations' polygons at `posture`; gravity and velocity torques (eqs. 9-10)
    shift them when asked (the same shift for every actuation)."""
    bias = leg.bias(posture, gravity, velocity) if gravity or velocity else None
    limits = torque_limits(leg, posture, muscles, budget)
    polygons = {
        "muscles": muscle_polygon(leg, posture, muscles, bias),
        "monoarticular": muscle_polygon(leg, posture, muscles.without(BIARTICULAR), bias),
        "conventional": conventional_polygon(leg, posture, limits, bias),
    }
    A = force_map(leg, posture) @ leg.torque_arms(posture.phase, muscles.names)
    directions = {m: A[:, i] / np.linalg.norm(A[:, i]) for i, m in enumerate(muscles.names)
                  if np.linalg.norm(A[:, i]) > 0}
    return Capacity(posture, leg.end_point(posture), polygons, limits, directions)
