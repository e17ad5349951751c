"""Gait planning (section 2.1): hip and foot paths of two legs alternating stance and swing.

Step k (k = 0 .. n_steps-1) lasts [k T, (k+1) T]; leg k % 2 is in stance on the
foothold x = k L, the other leg swings from foothold k-1 to foothold k+1. Double support
is instantaneous (the phase switch happens at t = k T). The hip moves at the constant
height H with constant velocity v = L / T, from L/2 behind to L/2 ahead of the stance
foot; the swing foot covers 2 L in the same T (mean x-velocity 2 v, the paper's ratio)
on a minimum-jerk profile with a clearance bump, so its velocity and acceleration are
zero at lift-off and touchdown. The single stance leg of the paper is step 0 alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GaitParameters:
    """step_length L: distance between successive footholds, also the hip's travel per
    step (m). step_period T: duration of one step (s). clearance: peak foot height in
    swing (m). hip_height H (m). n_steps: number of steps planned. The defaults keep the
    stance ankle angle in [75, 95] deg for the Table 3 leg."""

    step_length: float = 0.1
    step_period: float = 0.5
    clearance: float = 0.03
    hip_height: float = 0.394
    n_steps: int = 4

    def __post_init__(self) -> None:
        if not (self.step_length > 0 and self.step_period > 0 and self.hip_height > 0):
            raise ValueError(f"invalid GaitParameters {self}")
        if self.clearance < 0 or self.n_steps < 1:
            raise ValueError(f"invalid GaitParameters {self}")

    @property
    def speed(self) -> float:
        """Mean forward speed of the hip (m/s)."""
        return self.step_length / self.step_period

    @property
    def duration(self) -> float:
        """Duration of the whole plan (s)."""
        return self.n_steps * self.step_period


@dataclass(frozen=True)
class PathPoint:
    """Position (m), velocity (m/s) and acceleration (m/s^2) of a point, x-z plane."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def __sub__(self, other: PathPoint) -> PathPoint:
        return PathPoint(self.p - other.p, self.v - other.v, self.a - other.a)


def step_index(gait: GaitParameters, t: float) -> int:
    """Index of the step running at time t (s); a step owns its start instant."""
    return int(np.clip(np.floor(t / gait.step_period + 1e-9), 0, gait.n_steps - 1))


def stance_leg(gait: GaitParameters, k: int) -> int:
    """Which leg (0 or 1) stands during step k."""
    return k % 2


def foothold(gait: GaitParameters, k: int) -> np.ndarray:
    """Ground contact point of the stance foot of step k (m); k = -1 is the initial
    position of the first swing foot."""
    return np.array([k * gait.step_length, 0.0])


def hip(gait: GaitParameters, t: float) -> PathPoint:
    """Planned hip path (world frame)."""
    v = gait.speed
    return PathPoint(
        np.array([-gait.step_length / 2 + v * t, gait.hip_height]), np.array([v, 0.0]), np.zeros(2)
    )


def swing_foot(gait: GaitParameters, k: int, t: float) -> PathPoint:
    """Planned foot path of the swing leg during step k (world frame)."""
    T = gait.step_period
    s = t / T - k
    # minimum-jerk progress and a bump 64 s^3 (1-s)^3 (peak 1 at s = 1/2), and derivatives
    prog = np.array([10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4,
                     60 * s - 180 * s**2 + 120 * s**3])
    u = s * (1 - s)
    bump = 64 * np.array([u**3, 3 * u**2 * (1 - 2 * s), 6 * u * (1 - 2 * s) ** 2 - 6 * u**2])
    scale = np.array([1.0, 1.0 / T, 1.0 / T**2])  # d/ds -> d/dt
    x = 2 * gait.step_length * prog * scale
    x[0] += foothold(gait, k - 1)[0]
    z = gait.clearance * bump * scale
    return PathPoint(np.array([x[0], z[0]]), np.array([x[1], z[1]]), np.array([x[2], z[2]]))


def stance_target(gait: GaitParameters, k: int, t: float) -> PathPoint:
    """Planned hip path relative to the stance foot of step k."""
    h = hip(gait, t)
    return PathPoint(h.p - foothold(gait, k), h.v, h.a)


def swing_target(gait: GaitParameters, k: int, t: float) -> PathPoint:
    """Planned swing-foot path of step k relative to the hip."""
    return swing_foot(gait, k, t) - hip(gait, t)
