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

BUDGETS = {
    "motors": "equal installed motor capacity: tau_max = n force_max r / 2 per joint, n the muscles acting on the chain",
    "joints": "equal joint strength: tau_max = the largest torque magnitude the muscles produce at each joint",
}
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
    """At one posture: the force polygons (N) and joint-torque polygons (N m) of each
    actuation, the conventional torque limits (N m), and per muscle the joint torque and
    end-point force its whole range [lower, upper] adds (its generator, N m and N)."""

    posture: Posture
    end_point: np.ndarray
    polygons: dict[str, Polygon]
    torque_polygons: dict[str, Polygon]
    torque_limits: np.ndarray
    torque_generators: dict[str, np.ndarray]
    force_generators: dict[str, np.ndarray]


def capacity(leg: StaticLeg, posture: Posture, muscles: Muscles, budget: str = "motors",
             gravity: bool = False, velocity: bool = False) -> Capacity:
    """The three actuations' polygons at `posture`; gravity and velocity torques (eqs. 9-10)
    shift them when asked (the same shift for every actuation)."""
    bias = leg.bias(posture, gravity, velocity) if gravity or velocity else None
    limits = torque_limits(leg, posture, muscles, budget)
    mono = muscles.without(BIARTICULAR)
    polygons = {
        "muscles": muscle_polygon(leg, posture, muscles, bias),
        "monoarticular": muscle_polygon(leg, posture, mono, bias),
        "conventional": conventional_polygon(leg, posture, limits, bias),
    }
    shift = None if bias is None else -bias
    arms = leg.torque_arms(posture.phase, muscles.names)
    torques = {
        "muscles": zonotope(arms, muscles.lower, muscles.upper, shift),
        "monoarticular": zonotope(leg.torque_arms(posture.phase, mono.names), mono.lower, mono.upper, shift),
        "conventional": zonotope(np.eye(2), -limits, limits, shift),
    }
    span = arms * (muscles.upper - muscles.lower)
    acting = [i for i in range(len(muscles.names)) if np.any(span[:, i] != 0)]
    A = force_map(leg, posture)
    return Capacity(posture, leg.end_point(posture), polygons, torques, limits,
                    {muscles.names[i]: span[:, i] for i in acting},
                    {muscles.names[i]: A @ span[:, i] for i in acting})
