"""Physical parameters of the leg and the external push (paper Table 3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


JOINT_NAMES = ("hip", "knee", "ankle")
"""The joints of a leg, in the order of its joint angle vector q (`kinematics.HIP` .. `ANKLE`)."""


@dataclass(frozen=True)
class LegParameters:
    """Two-link planar leg, SI units.

    Link 1 is the thigh (hip-knee), link 2 the shank (knee-ankle), as in the paper's
    eq. (5), where l1 is the link attached to the hip.

    m1, m2: link masses (kg). l1, l2: link lengths (m). r: pulley radius of every
    joint, the muscles' moment arm (m).
    com1: thigh centre of mass as a fraction of l1, measured from the hip.
    com2: shank centre of mass as a fraction of l2, measured from the knee.
    inertia1, inertia2: link inertia about its own centre of mass (kg m^2); None means
    a uniform rod, m l^2 / 12 (the paper gives none).
    body_mass: point mass carried at the hip by a stance leg (kg); the trunk does not
    rotate, so it adds no inertia of its own.
    gravity: magnitude of gravitational acceleration, acting along -z (m/s^2).
    """

    m1: float = 2.0
    m2: float = 2.0
    l1: float = 0.2
    l2: float = 0.2
    r: float = 0.03
    com1: float = 0.5
    com2: float = 0.5
    inertia1: float | None = None
    inertia2: float | None = None
    body_mass: float = 0.0
    gravity: float = 9.81

    def __post_init__(self) -> None:
        for name in ("m1", "m2", "l1", "l2", "r"):
            if not getattr(self, name) > 0:
                raise ValueError(f"LegParameters.{name} must be > 0, got {getattr(self, name)}")
        for name in ("com1", "com2"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"LegParameters.{name} must lie in [0, 1], got {getattr(self, name)}")
        if self.body_mass < 0:
            raise ValueError(f"LegParameters.body_mass must be >= 0, got {self.body_mass}")

    @property
    def lc1(self) -> float:
        """Distance hip to thigh centre of mass (m)."""
        return self.com1 * self.l1

    @property
    def lc2(self) -> float:
        """Distance knee to shank centre of mass (m)."""
        return self.com2 * self.l2

    @property
    def I1(self) -> float:
        """Thigh inertia about its centre of mass (kg m^2)."""
        return self.m1 * self.l1**2 / 12 if self.inertia1 is None else self.inertia1

    @property
    def I2(self) -> float:
        """Shank inertia about its centre of mass (kg m^2)."""
        return self.m2 * self.l2**2 / 12 if self.inertia2 is None else self.inertia2


@dataclass(frozen=True)
class Push:
    """External force on the body (hip), N, world frame (x forward, z up).

    Acts from `start` (s) for `duration` (s; None = until the end), like the paper's
    F_ex = 100 N applied at t = 0.3 s.
    """

    force: tuple[float, float] = (100.0, 0.0)
    start: float = 0.3
    duration: float | None = None

    def __call__(self, t: float) -> np.ndarray:
        """Force (N) at time t (s)."""
        on = t >= self.start and (self.duration is None or t < self.start + self.duration)
        return np.array(self.force, dtype=float) if on else np.zeros(2)
