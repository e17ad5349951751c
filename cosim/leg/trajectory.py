"""Gait planning (section 2.1): hip and foot paths of two legs alternating stance and swing.

The nominal plan: step k (k = 0 .. n_steps-1) lasts [k T, (k+1) T]; leg k % 2 is in stance
on the foothold x = k L, the other leg swings from foothold k-1 to foothold k+1. The hip
moves at the constant height H with constant velocity v = L / T, from L/2 behind to L/2
ahead of the stance foot; the swing foot covers 2 L in the same T (mean x-velocity 2 v, the
paper's ratio) on a minimum-jerk profile with a clearance bump 16 s^2 (1 - s)^2, so its
velocity is zero at lift-off and touchdown (`_foot_path`). The single stance leg of the paper
is step 0 alone; the biped's controller (`biped_control`) re-times the swings from contact
and adds a double support.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .jit import kernel
from .layout import Field, Layout

GAIT = Layout([Field("step_length", "m"), Field("step_period", "s"), Field("clearance", "m"),
               Field("hip_height", "m"), Field("n_steps", "1")])
"""Layout of `GaitParameters.packed`, the plan as the float array the kernels take."""
STEP_LENGTH, STEP_PERIOD, CLEARANCE, HIP_HEIGHT, N_STEPS = (GAIT.offset(n) for n in GAIT.names)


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
    packed: np.ndarray = field(init=False, repr=False, compare=False)
    """The plan for the kernels (layout `GAIT`)."""

    def __post_init__(self) -> None:
        if not (self.step_length > 0 and self.step_period > 0 and self.hip_height > 0):
            raise ValueError(f"invalid GaitParameters {self}")
        if self.clearance < 0 or self.n_steps < 1:
            raise ValueError(f"invalid GaitParameters {self}")
        object.__setattr__(self, "packed", GAIT.pack(self))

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
    return _step_index(gait.packed, t)


@kernel
def _step_index(g: np.ndarray, t: float) -> int:
    return min(max(int(math.floor(t / g[STEP_PERIOD] + 1e-9)), 0), int(g[N_STEPS]) - 1)


# Float kernels of the packed plan g: a path point as the tuple (x, z, vx, vz, ax, az)
# (m, m/s, m/s^2).
Point = tuple[float, float, float, float, float, float]


@kernel
def _hip(g: np.ndarray, t: float) -> Point:
    v = g[STEP_LENGTH] / g[STEP_PERIOD]
    return (-g[STEP_LENGTH] / 2 + v * t, g[HIP_HEIGHT], v, 0.0, 0.0, 0.0)


@kernel
def _swing_foot(g: np.ndarray, k: int, t: float) -> Point:
    T = g[STEP_PERIOD]
    return _foot_path(g, t, k * T, T, (k - 1) * g[STEP_LENGTH], (k + 1) * g[STEP_LENGTH])


@kernel
def _foot_path(g: np.ndarray, t: float, t0: float, duration: float, x0: float, x1: float) -> Point:
    """Swing foot from x0 at time t0 (s) to x1 at t0 + duration (m, s): minimum-jerk
    progress and a clearance bump (polynomials in s = (t - t0) / duration)."""
    T = duration
    s = (t - t0) / T
    # minimum-jerk progress and a bump 16 s^2 (1-s)^2 (peak 1 at s = 1/2; it rises as s^2,
    # so the foot clears the ground early), and their derivatives d/ds, d2/ds2; divided by
    # T, T^2 for d/dt
    prog = (10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4, 60 * s - 180 * s**2 + 120 * s**3)
    u = s * (1 - s)
    bump = (16 * u**2, 32 * u * (1 - 2 * s), 32 * ((1 - 2 * s) ** 2 - 2 * u))
    L2, c, T2 = x1 - x0, g[CLEARANCE], T**2
    return (x0 + L2 * prog[0], c * bump[0], L2 * prog[1] / T, c * bump[1] / T, L2 * prog[2] / T2, c * bump[2] / T2)


@kernel
def _stance_target(g: np.ndarray, k: int, t: float) -> Point:
    x, z, vx, vz, ax, az = _hip(g, t)
    return (x - k * g[STEP_LENGTH], z, vx, vz, ax, az)


def _path_point(point: Point) -> PathPoint:
    x, z, vx, vz, ax, az = point
    return PathPoint(np.array([x, z]), np.array([vx, vz]), np.array([ax, az]))


def hip(gait: GaitParameters, t: float) -> PathPoint:
    """Planned hip path (world frame): height H, constant velocity L / T."""
    return _path_point(_hip(gait.packed, t))


def hip_position(gait: GaitParameters, t: float) -> tuple[float, float]:
    """Planned hip position (m, world frame) at time t (s)."""
    x, z = _hip(gait.packed, t)[:2]
    return x, z


def swing_foot(gait: GaitParameters, k: int, t: float) -> PathPoint:
    """Planned foot path of the swing leg during step k (world frame)."""
    return _path_point(_swing_foot(gait.packed, k, t))


def stance_target(gait: GaitParameters, k: int, t: float) -> PathPoint:
    """Planned hip path relative to the stance foot of step k."""
    return _path_point(_stance_target(gait.packed, k, t))
