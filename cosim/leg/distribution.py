"""Distribution of joint torques over redundant muscle torques T1..T5 (section 2.3).

Each phase drives two joints with three generators (TORQUE_MAP restricted):
  stance (ankle, knee) with (T4, T2, T5): tau3 = T4 + T5, tau2 = T2 + T5, eq. (3);
  swing  (hip, knee)   with (T1, T2, T3): tau1 = T1 + T3, tau2 = T2 + T3, eq. (4).
The other generators carry only their pretension. Methods:
  "minimum_norm":  min sum T^2, closed form eq. (14) (and its stance twin);
  "infinity_norm": min max |T| (exact, over the one-dimensional null space);
  "qp":            min sum T^2 with every muscle pulling (T5 >= 0) and each muscle
                   force <= force_limit; if no torque split satisfies the bounds, the
                   bounded least-squares torque error is minimised instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import lsq_linear

from .kinematics import JOINTS, Phase
from .muscles import TORQUE_MAP, forces_from_torques
from .params import LegParameters

GENERATORS = {Phase.STANCE: (3, 1, 4), Phase.SWING: (0, 1, 2)}
METHODS = ("minimum_norm", "infinity_norm", "qp")


@dataclass(frozen=True)
class DistributionParameters:
    """method: one of METHODS. pretension: co-contraction force of each antagonistic pair
    1..4 (N), the force on its slack side. force_limit: largest muscle force (N)."""

    method: str = "qp"
    pretension: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    force_limit: float = 2000.0

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"unknown distribution method {self.method!r}; choose one of {METHODS}")
        if len(self.pretension) != 4 or min(self.pretension) < 0:
            raise ValueError(f"pretension must be 4 values >= 0 (N), got {self.pretension}")
        if not self.force_limit > max(self.pretension):
            raise ValueError("force_limit must exceed every pretension")


@dataclass(frozen=True)
class Distribution:
    """muscle_torques T1..T5 (N m), forces (N, MUSCLES order; e5 < 0 means a push),
    tau achieved on the phase's two active joints (N m), torque_error = |achieved - asked|."""

    muscle_torques: np.ndarray
    forces: np.ndarray
    tau: np.ndarray
    torque_error: float


def _bounds(phase: Phase, r: float, dp: DistributionParameters) -> tuple[np.ndarray, np.ndarray]:
    room = (dp.force_limit - np.array(dp.pretension + (0.0,))) * r
    lb, ub = -room, room
    lb[4] = 0.0  # e5 has no antagonist: T5 >= 0
    g = list(GENERATORS[phase])
    return lb[g], ub[g]


def _qp(A: np.ndarray, tau: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    # T = T_mn + n s with n spanning the null space; T_mn is orthogonal to n, so the
    # bounded optimum is the feasible s closest to 0.
    t_mn = np.linalg.pinv(A) @ tau
    n = np.linalg.svd(A)[2][-1]
    lo, hi = -np.inf, np.inf
    for ti, ni, l, u in zip(t_mn, n, lb, ub):
        if abs(ni) > 1e-12:
            a, b = sorted(((l - ti) / ni, (u - ti) / ni))
            lo, hi = max(lo, a), min(hi, b)
        elif not l <= ti <= u:
            lo, hi = np.inf, -np.inf
    if lo <= hi:
        return np.clip(t_mn + n * np.clip(0.0, lo, hi), lb, ub)  # clip: rounding only
    return lsq_linear(A, tau, bounds=(lb, ub), method="bvls").x


def _infinity_norm(A: np.ndarray, tau: np.ndarray) -> np.ndarray:
    # max_i |T_mn_i + n_i s| is convex piecewise linear in s; its minimum lies where two
    # of the lines c_i + n_i s = +-(c_j + n_j s) cross, or at a zero of one of them.
    c = np.linalg.pinv(A) @ tau
    n = np.linalg.svd(A)[2][-1]
    cand = [-ci / ni for ci, ni in zip(c, n) if abs(ni) > 1e-12]
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            for sign in (1.0, -1.0):
                den = n[i] - sign * n[j]
                if abs(den) > 1e-12:
                    cand.append(-(c[i] - sign * c[j]) / den)
    peak = [np.max(np.abs(c + n * s)) for s in cand]
    return c + n * cand[int(np.argmin(peak))]


def distribute(
    tau: np.ndarray, phase: Phase, params: LegParameters, dp: DistributionParameters
) -> Distribution:
    """Split the joint torques tau (N m) of the phase's active joints JOINTS[phase]
    (stance: (ankle, knee), swing: (hip, knee)) into muscle torques and forces."""
    tau = np.asarray(tau, dtype=float)
    g = list(GENERATORS[phase])
    A = TORQUE_MAP[np.ix_(list(JOINTS[phase]), g)]
    if dp.method == "minimum_norm":
        t = np.linalg.pinv(A) @ tau
    elif dp.method == "infinity_norm":
        t = _infinity_norm(A, tau)
    else:
        t = _qp(A, tau, *_bounds(phase, params.r, dp))
    T = np.zeros(5)
    T[g] = t
    achieved = A @ t
    forces = forces_from_torques(T, params.r, np.asarray(dp.pretension, dtype=float))
    return Distribution(T, forces, achieved, float(np.linalg.norm(achieved - tau)))
