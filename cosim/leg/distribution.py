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

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.optimize import lsq_linear

from .kinematics import JOINTS, Phase
from .muscles import TORQUE_MAP, _forces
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


class Distributor:
    """The split of one phase's two joint torques over its three generators, with every
    matrix that depends on the parameters alone computed once: the 2x3 torque map A
    (rows JOINTS[phase], columns GENERATORS[phase]), its pseudo-inverse, the unit vector
    n spanning its null space and the torque bounds. Every generator solution is
    T = T_mn + n s with T_mn = pinv(A) tau orthogonal to n; `torques` works on floats."""

    def __init__(self, phase: Phase, params: LegParameters, dp: DistributionParameters) -> None:
        self.phase, self.method, self.r = phase, dp.method, params.r
        self.generators = GENERATORS[phase]
        A = TORQUE_MAP[np.ix_(list(JOINTS[phase]), list(self.generators))]
        self.A = A
        self.rows = tuple(tuple(row) for row in A.tolist())
        self.pinv = tuple(tuple(row) for row in np.linalg.pinv(A).tolist())
        self.null = tuple(np.linalg.svd(A)[2][-1].tolist())
        room = [(dp.force_limit - p) * params.r for p in dp.pretension + (0.0,)]
        lb, ub = [-x for x in room], room
        lb[4] = 0.0  # e5 has no antagonist: T5 >= 0
        self.lb = tuple(lb[g] for g in self.generators)
        self.ub = tuple(ub[g] for g in self.generators)
        self.pretension = tuple(float(p) for p in dp.pretension)

    def minimum_norm(self, tau: tuple[float, float]) -> list[float]:
        """T_mn = pinv(A) tau (N m), eq. (14) in swing."""
        t1, t2 = tau
        return [p1 * t1 + p2 * t2 for p1, p2 in self.pinv]

    def torques(self, tau: tuple[float, float]) -> list[float]:
        """The phase's three generator torques (N m) for joint torques tau (N m)."""
        if self.method == "minimum_norm":
            return self.minimum_norm(tau)
        if self.method == "infinity_norm":
            return self._infinity_norm(tau)
        return self._qp(tau)

    def _qp(self, tau: tuple[float, float]) -> list[float]:
        # T_mn is orthogonal to n, so the bounded optimum is the feasible s closest to 0:
        # intersect the intervals lb_i <= T_mn_i + n_i s <= ub_i. A generator whose bound
        # limits s is set to that bound exactly (its active constraint), not to T_mn + n s.
        t_mn = self.minimum_norm(tau)
        lo, hi = -math.inf, math.inf
        at_lo = at_hi = None  # (generator, bound) that sets lo, hi
        for i, (ti, ni, l, u) in enumerate(zip(t_mn, self.null, self.lb, self.ub)):
            if abs(ni) > 1e-12:
                bound_a, bound_b = (l, u) if ni > 0 else (u, l)  # so that a <= b
                a, b = (bound_a - ti) / ni, (bound_b - ti) / ni
                if a > lo:
                    lo, at_lo = a, (i, bound_a)
                if b < hi:
                    hi, at_hi = b, (i, bound_b)
            elif not l <= ti <= u:
                lo, hi = math.inf, -math.inf
        if lo > hi:  # out of reach: least torque error within the bounds
            return lsq_linear(self.A, np.array(tau), bounds=(self.lb, self.ub), method="bvls").x.tolist()
        s = min(max(0.0, lo), hi)
        t = [min(max(ti + ni * s, l), u) for ti, ni, l, u in zip(t_mn, self.null, self.lb, self.ub)]  # clip: rounding
        for limit, active in ((lo, at_lo), (hi, at_hi)):
            if s == limit and active is not None:
                t[active[0]] = active[1]
        return t

    def _infinity_norm(self, tau: tuple[float, float]) -> list[float]:
        # max_i |T_mn_i + n_i s| is convex piecewise linear in s; its minimum lies where two
        # of the lines c_i + n_i s = +-(c_j + n_j s) cross, or at a zero of one of them.
        c, n = self.minimum_norm(tau), self.null
        cand = [-ci / ni for ci, ni in zip(c, n) if abs(ni) > 1e-12]
        for i in range(len(c)):
            for j in range(i + 1, len(c)):
                for sign in (1.0, -1.0):
                    den = n[i] - sign * n[j]
                    if abs(den) > 1e-12:
                        cand.append(-(c[i] - sign * c[j]) / den)
        (c0, c1, c2), (n0, n1, n2) = c, n  # three generators
        peak = [max(abs(c0 + n0 * s), abs(c1 + n1 * s), abs(c2 + n2 * s)) for s in cand]
        s = cand[peak.index(min(peak))]  # the first minimum, as numpy's argmin
        return [ci + ni * s for ci, ni in zip(c, n)]

    def muscle_torques(self, t: Sequence[float]) -> list[float]:
        """T1..T5 (N m) from the three generator torques t; the others are zero."""
        T = [0.0] * 5
        for g, ti in zip(self.generators, t):
            T[g] = ti
        return T

    def achieved(self, t: Sequence[float]) -> tuple[float, float]:
        """A t (N m): the joint torques the generator torques t deliver."""
        (a1, a2, a3), (b1, b2, b3) = self.rows
        return a1 * t[0] + a2 * t[1] + a3 * t[2], b1 * t[0] + b2 * t[1] + b3 * t[2]

    def forces(self, T: Sequence[float]) -> list[float]:
        """Muscle forces (N, MUSCLES order) of the muscle torques T1..T5 (N m)."""
        return _forces(T, self.r, self.pretension)


@lru_cache(maxsize=64)
def distributor(phase: Phase, params: LegParameters, dp: DistributionParameters) -> Distributor:
    """The (cached) `Distributor` of a phase."""
    return Distributor(phase, params, dp)


def distribute(
    tau: np.ndarray, phase: Phase, params: LegParameters, dp: DistributionParameters
) -> Distribution:
    """Split the joint torques tau (N m) of the phase's active joints JOINTS[phase]
    (stance: (ankle, knee), swing: (hip, knee)) into muscle torques and forces."""
    d = distributor(phase, params, dp)
    tau = (float(tau[0]), float(tau[1]))
    t = d.torques(tau)
    T = d.muscle_torques(t)
    achieved = d.achieved(t)
    error = math.hypot(achieved[0] - tau[0], achieved[1] - tau[1])
    return Distribution(np.array(T), np.array(d.forces(T)), np.array(achieved), error)
