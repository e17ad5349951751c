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
Without the biarticular muscles (`biarticular=False`: no T3, T5) the split is unique,
(T_mono1, T_mono2) = tau, clipped to the force bounds by "qp" (its least-squares optimum).
The splits are compiled kernels of `Distributor.packed`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .jit import kernel
from .kinematics import JOINTS, Phase, solve2
from .layout import Field, Layout
from .muscles import TORQUE_MAP, _forces
from .params import LegParameters

GENERATORS = {Phase.STANCE: (3, 1, 4), Phase.SWING: (0, 1, 2)}
METHODS = ("minimum_norm", "infinity_norm", "qp")


@dataclass(frozen=True)
class DistributionParameters:
    """method: one of METHODS. pretension: co-contraction force of each antagonistic pair
    1..4 (N), the force on its slack side. force_limit: largest muscle force (N).
    biarticular: False for a leg without the biarticular muscles e3, f3, e5."""

    method: str = "qp"
    pretension: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    force_limit: float = 2000.0
    biarticular: bool = True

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


SPLIT = Layout([
    Field("method", "1", description="index in METHODS"), Field("radius", "m", description="pulley radius r"),
    Field("pinv", "1", size=6, description="pinv(A), 3x2 row-major"),
    Field("null", "1", size=3, description="unit vector n spanning the null space of A"),
    Field("lb", "N.m", size=3, description="lower bound of each generator torque"),
    Field("ub", "N.m", size=3, description="upper bound of each generator torque"),
    Field("rows", "1", size=6, description="A, 2x3 row-major"),
    Field("generators", "1", size=3, description="index of each generator in T1..T5"),
    Field("biarticular", "1", description="1 if the biarticular generator is present, else 0"),
    Field("pretension", "N", size=4, description="pairs 1..4"),
])
"""Layout of `Distributor.packed`."""
METHOD, RADIUS, PINV, NULL, LB, UB, ROWS, GEN, BIARTICULAR, PRETENSION = (SPLIT.offset(n) for n in SPLIT.names)


class Distributor:
    """The split of one phase's two joint torques over its three generators, with every
    matrix that depends on the parameters alone computed once: the 2x3 torque map A
    (rows JOINTS[phase], columns GENERATORS[phase]), its pseudo-inverse, the unit vector
    n spanning its null space and the torque bounds, packed for the kernels (`packed`).
    Every generator solution is T = T_mn + n s with T_mn = pinv(A) tau orthogonal to n."""

    def __init__(self, phase: Phase, params: LegParameters, dp: DistributionParameters) -> None:
        self.r = params.r
        generators = GENERATORS[phase]
        A = TORQUE_MAP[np.ix_(list(JOINTS[phase]), list(generators))]
        room = [(dp.force_limit - p) * params.r for p in dp.pretension + (0.0,)]
        lb, ub = [-x for x in room], room
        lb[4] = 0.0  # e5 has no antagonist: T5 >= 0
        self.packed = SPLIT.pack({
            "method": METHODS.index(dp.method), "radius": params.r, "pinv": np.linalg.pinv(A).ravel(),
            "null": np.linalg.svd(A)[2][-1], "lb": [lb[g] for g in generators], "ub": [ub[g] for g in generators],
            "rows": A.ravel(), "generators": generators, "biarticular": 1.0 if dp.biarticular else 0.0,
            "pretension": dp.pretension})

    def torques(self, tau: tuple[float, float]) -> list[float]:
        """The phase's three generator torques (N m) for joint torques tau (N m)."""
        return list(_torques(self.packed, float(tau[0]), float(tau[1])))

    def muscle_torques(self, t) -> list[float]:
        """T1..T5 (N m) from the three generator torques t; the others are zero."""
        T = np.zeros(5)
        _muscle_torques(self.packed, (float(t[0]), float(t[1]), float(t[2])), T)
        return T.tolist()

    def achieved(self, t) -> tuple[float, float]:
        """A t (N m): the joint torques the generator torques t deliver."""
        return _achieved(self.packed, (float(t[0]), float(t[1]), float(t[2])))

    def forces(self, T) -> list[float]:
        """Muscle forces (N, MUSCLES order) of the muscle torques T1..T5 (N m)."""
        out = np.zeros(9)
        _forces(np.asarray(T, dtype=float), self.r, self.packed[PRETENSION:], out)
        return out.tolist()


Generators = tuple[float, float, float]


@kernel
def _minimum_norm(d: np.ndarray, t1: float, t2: float) -> Generators:
    """T_mn = pinv(A) tau (N m), eq. (14) in swing."""
    p = d[PINV:NULL]
    return p[0] * t1 + p[1] * t2, p[2] * t1 + p[3] * t2, p[4] * t1 + p[5] * t2


@kernel
def _torques(d: np.ndarray, t1: float, t2: float) -> Generators:
    """The phase's three generator torques (N m) for joint torques (t1, t2) (N m)."""
    method = int(d[METHOD])
    if d[BIARTICULAR] == 0.0:
        return _monoarticular(d, t1, t2, method == 2)
    if method == 0:
        return _minimum_norm(d, t1, t2)
    if method == 1:
        return _infinity_norm(d, t1, t2)
    return _qp(d, t1, t2)


@kernel
def _monoarticular(d: np.ndarray, t1: float, t2: float, bounded: bool) -> Generators:
    """(t1, t2, 0): the first two generators are the phase's monoarticular pairs, acting on
    one joint each (A = [[1, 0, 1], [0, 1, 1]] in both phases); clipped to their bounds
    when `bounded`."""
    lb, ub = d[LB:UB], d[UB:ROWS]
    if bounded:
        return min(max(t1, lb[0]), ub[0]), min(max(t2, lb[1]), ub[1]), 0.0
    return t1, t2, 0.0


@kernel
def _qp(d: np.ndarray, t1: float, t2: float) -> Generators:
    # T_mn is orthogonal to n, so the bounded optimum is the feasible s closest to 0:
    # intersect the intervals lb_i <= T_mn_i + n_i s <= ub_i. A generator whose bound
    # limits s is set to that bound exactly (its active constraint), not to T_mn + n s.
    t_mn = _minimum_norm(d, t1, t2)
    n, lb, ub = d[NULL:LB], d[LB:UB], d[UB:ROWS]
    lo, hi = -math.inf, math.inf
    i_lo = i_hi = -1  # generator that sets lo, hi
    b_lo = b_hi = 0.0  # and its bound
    for i in range(3):
        if abs(n[i]) > 1e-12:
            bound_a, bound_b = (lb[i], ub[i]) if n[i] > 0 else (ub[i], lb[i])  # so that a <= b
            a, b = (bound_a - t_mn[i]) / n[i], (bound_b - t_mn[i]) / n[i]
            if a > lo:
                lo, i_lo, b_lo = a, i, bound_a
            if b < hi:
                hi, i_hi, b_hi = b, i, bound_b
        elif not lb[i] <= t_mn[i] <= ub[i]:
            lo, hi = math.inf, -math.inf
    if lo > hi:  # out of reach: least torque error within the bounds
        return _bounded_least_squares(d, t1, t2)
    s = min(max(0.0, lo), hi)
    t = np.empty(3)
    for i in range(3):
        t[i] = min(max(t_mn[i] + n[i] * s, lb[i]), ub[i])  # clip: rounding
    if s == lo and i_lo >= 0:
        t[i_lo] = b_lo
    if s == hi and i_hi >= 0:
        t[i_hi] = b_hi
    return t[0], t[1], t[2]


@kernel
def _bounded_least_squares(d: np.ndarray, t1: float, t2: float) -> Generators:
    """argmin |A t - tau| over lb <= t <= ub, for a tau no split within the bounds meets.
    The minimum lies on a face of the box where the free generators solve the least-squares
    problem of the rest: every face (each generator free, at lb or at ub; at least one
    bound) is tried, and the best admissible candidate wins. Any two columns of A are
    independent and n has no zero entry, so the candidate of a face and the optimum are
    unique."""
    A, lb, ub = d[ROWS:GEN], d[LB:UB], d[UB:ROWS]
    best, best_t = math.inf, (0.0, 0.0, 0.0)
    t = np.empty(3)
    for code in range(27):
        c = (code % 3, code // 3 % 3, code // 9)  # 0: free, 1: at lb, 2: at ub
        free = [i for i in range(3) if c[i] == 0]
        if len(free) == 3:
            continue
        r1, r2 = t1, t2  # torque left for the free generators
        for i in range(3):
            if c[i] != 0:
                t[i] = lb[i] if c[i] == 1 else ub[i]
                r1 -= A[i] * t[i]
                r2 -= A[3 + i] * t[i]
        if len(free) == 2:
            i, j = free[0], free[1]
            t[i], t[j] = solve2((A[i], A[j], A[3 + i], A[3 + j]), r1, r2)
        elif len(free) == 1:
            i = free[0]
            t[i] = (A[i] * r1 + A[3 + i] * r2) / (A[i] ** 2 + A[3 + i] ** 2)
        admissible = True
        for i in free:
            admissible = admissible and lb[i] - 1e-12 <= t[i] <= ub[i] + 1e-12
        if not admissible:
            continue
        e1 = A[0] * t[0] + A[1] * t[1] + A[2] * t[2] - t1
        e2 = A[3] * t[0] + A[4] * t[1] + A[5] * t[2] - t2
        if e1 * e1 + e2 * e2 < best:
            best, best_t = e1 * e1 + e2 * e2, (t[0], t[1], t[2])
    return best_t


@kernel
def _infinity_norm(d: np.ndarray, t1: float, t2: float) -> Generators:
    # max_i |T_mn_i + n_i s| is convex piecewise linear in s; its minimum lies where two
    # of the lines c_i + n_i s = +-(c_j + n_j s) cross, or at a zero of one of them.
    c, n = _minimum_norm(d, t1, t2), d[NULL:LB]
    candidates = [-c[i] / n[i] for i in range(3) if abs(n[i]) > 1e-12]
    for i in range(3):
        for j in range(i + 1, 3):
            for sign in (1.0, -1.0):
                den = n[i] - sign * n[j]
                if abs(den) > 1e-12:
                    candidates.append(-(c[i] - sign * c[j]) / den)
    best, s = math.inf, 0.0
    for candidate in candidates:  # the first minimum, as numpy's argmin
        peak = max(abs(c[0] + n[0] * candidate), abs(c[1] + n[1] * candidate), abs(c[2] + n[2] * candidate))
        if peak < best:
            best, s = peak, candidate
    return c[0] + n[0] * s, c[1] + n[1] * s, c[2] + n[2] * s


@kernel
def _muscle_torques(d: np.ndarray, t: Generators, T: np.ndarray) -> None:
    """T1..T5 (N m) into T from the three generator torques t; the others are zero."""
    T[:] = 0.0
    for i in range(3):
        T[int(d[GEN + i])] = t[i]


@kernel
def _achieved(d: np.ndarray, t: Generators) -> tuple[float, float]:
    """A t (N m): the joint torques the generator torques t deliver."""
    A = d[ROWS:GEN]
    return A[0] * t[0] + A[1] * t[1] + A[2] * t[2], A[3] * t[0] + A[4] * t[1] + A[5] * t[2]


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


# -- all three joints of a leg (the biped) ---------------------------------------------------
# tau = TORQUE_MAP T over (hip, knee, ankle) with all five muscle torques T1..T5. The
# solutions of A T = tau are T = T_mn + N s, T_mn = pinv(A) tau orthogonal to the two
# orthonormal columns of N, so |T|^2 = |T_mn|^2 + |s|^2: the bounded minimum norm is the
# point of the polygon {s : lb <= T_mn + N s <= ub} closest to the origin.

SPLIT3 = Layout([
    Field("radius", "m", description="pulley radius r"), Field("A", "1", size=15, description="TORQUE_MAP, 3x5"),
    Field("pinv", "1", size=15, description="pinv(A), 5x3"),
    Field("null", "1", size=10, description="N, 5x2: orthonormal columns spanning the null space of A"),
    Field("lb", "N.m", size=5, description="lower bound of T1..T5"), Field("ub", "N.m", size=5),
    Field("pretension", "N", size=4, description="pairs 1..4"),
])
"""Layout of `distributor3`'s packed array (matrices row-major)."""
R3, A3, PINV3, NULL3, LB3, UB3, PRETENSION3 = (SPLIT3.offset(n) for n in SPLIT3.names)
REGULARISATION = 1e-6
"""Weight (relative to the torque error) of |T|^2 in the bounded least squares of a torque no
split within the bounds can deliver: min |A T - tau|^2 + REGULARISATION |T|^2, a strictly
convex box QP whose solution is unique (the least-error split of smallest norm, to about 1e-6)."""


@lru_cache(maxsize=64)
def distributor3(params: LegParameters, dp: DistributionParameters,
                 available: tuple[bool, ...] = (True,) * 5) -> np.ndarray:
    """The packed three-joint split (layout `SPLIT3`) of `dp`'s bounds: every
    pair's torque within +-(force_limit - pretension) r, T5 in [0, force_limit r]; a muscle
    torque T_i whose muscles the leg has not (`available[i]` False) is held at 0."""
    A = TORQUE_MAP
    room = [(dp.force_limit - p) * params.r if there else 0.0
            for p, there in zip(dp.pretension + (0.0,), available)]
    lb, ub = [-x for x in room], room
    lb[4] = 0.0  # e5 has no antagonist: T5 >= 0
    return SPLIT3.pack({"radius": params.r, "A": A.ravel(), "pinv": np.linalg.pinv(A).ravel(),
                        "null": np.linalg.svd(A)[2][3:].T.ravel(), "lb": lb, "ub": ub, "pretension": dp.pretension})


def distribute3(tau: np.ndarray, params: LegParameters, dp: DistributionParameters) -> Distribution:
    """Split the joint torques tau (N m) over (hip, knee, ankle) into T1..T5 (bounded
    minimum norm; least torque error if no split meets the bounds) and muscle forces."""
    d = distributor3(params, dp)
    T, forces = np.zeros(5), np.zeros(9)
    _split3(d, float(tau[0]), float(tau[1]), float(tau[2]), T)
    _forces(T, d[R3], d[PRETENSION3:], forces)
    achieved = TORQUE_MAP @ T
    return Distribution(T, forces, achieved, float(np.linalg.norm(achieved - tau)))


@kernel
def _inside(d: np.ndarray, t_mn: np.ndarray, s0: float, s1: float) -> bool:
    """Whether T_mn + N s lies within the bounds (to 1e-9 N m)."""
    for i in range(5):
        v = t_mn[i] + d[NULL3 + 2 * i] * s0 + d[NULL3 + 2 * i + 1] * s1
        if v < d[LB3 + i] - 1e-9 or v > d[UB3 + i] + 1e-9:
            return False
    return True


@kernel
def _split3(d: np.ndarray, t1: float, t2: float, t3: float, T: np.ndarray) -> None:
    """T1..T5 (N m) into T for joint torques (t1, t2, t3) (N m): the point of the feasible
    polygon nearest s = 0 is s = 0 itself, the foot of the origin on one of the ten bound
    lines, or a vertex where two of them cross; every candidate is tried, the feasible one
    of least |s| wins. An empty polygon falls back to `_box_least_squares`."""
    P, N, lb, ub = d[PINV3:NULL3], d[NULL3:LB3], d[LB3:UB3], d[UB3:PRETENSION3]
    t_mn = np.empty(5)
    for i in range(5):
        t_mn[i] = P[3 * i] * t1 + P[3 * i + 1] * t2 + P[3 * i + 2] * t3
    best, b0, b1 = math.inf, 0.0, 0.0
    if _inside(d, t_mn, 0.0, 0.0):
        best = 0.0
    else:
        # line k: N_i . s = c_k, i = k // 2, c = bound - T_mn_i (lower bound for even k)
        for k in range(10):
            i = k // 2
            ck = (lb[i] if k % 2 == 0 else ub[i]) - t_mn[i]
            n0, n1 = N[2 * i], N[2 * i + 1]
            nn = n0 * n0 + n1 * n1
            if nn > 1e-24:
                s0, s1 = ck * n0 / nn, ck * n1 / nn
                r = s0 * s0 + s1 * s1
                if r < best and _inside(d, t_mn, s0, s1):
                    best, b0, b1 = r, s0, s1
            for m in range(k + 1, 10):
                j = m // 2
                if j == i:
                    continue
                cm = (lb[j] if m % 2 == 0 else ub[j]) - t_mn[j]
                m0, m1 = N[2 * j], N[2 * j + 1]
                det = n0 * m1 - n1 * m0
                if abs(det) < 1e-12:
                    continue
                s0, s1 = (ck * m1 - n1 * cm) / det, (n0 * cm - ck * m0) / det
                r = s0 * s0 + s1 * s1
                if r < best and _inside(d, t_mn, s0, s1):
                    best, b0, b1 = r, s0, s1
    if best == math.inf:
        _box_least_squares(d, t1, t2, t3, T)
        return
    for i in range(5):
        T[i] = min(max(t_mn[i] + N[2 * i] * b0 + N[2 * i + 1] * b1, lb[i]), ub[i])


@kernel
def _box_least_squares(d: np.ndarray, t1: float, t2: float, t3: float, T: np.ndarray) -> None:
    """argmin |A T - tau|^2 + REGULARISATION |T|^2 over lb <= T <= ub into T. The problem
    is strictly convex, so its minimum is the minimiser over the affine hull of the face of
    the box it lies on: every face (each T_i free, at lb or at ub) is tried and the
    admissible candidate of least objective wins."""
    A, lb, ub = d[A3:PINV3].reshape(3, 5), d[LB3:UB3], d[UB3:PRETENSION3]
    tau = np.array([t1, t2, t3])
    H = A.T @ A + REGULARISATION * np.eye(5)
    g = A.T @ tau
    best = math.inf
    t = np.empty(5)
    free, at_bound = np.empty(5, dtype=np.int64), np.empty(5, dtype=np.bool_)
    for code in range(243):
        n_free, c = 0, code
        for i in range(5):
            state = c % 3
            c //= 3
            at_bound[i] = state != 0
            if state == 0:
                free[n_free] = i
                n_free += 1
            else:
                t[i] = lb[i] if state == 1 else ub[i]
        if n_free == 5:
            continue
        if n_free > 0:  # the free T_i: H_ff t_f = g_f - H_fb t_b
            Hf, rhs = np.empty((n_free, n_free)), np.empty(n_free)
            for a in range(n_free):
                rhs[a] = g[free[a]]
                for b in range(n_free):
                    Hf[a, b] = H[free[a], free[b]]
            for i in range(5):
                if at_bound[i]:
                    for a in range(n_free):
                        rhs[a] -= H[free[a], i] * t[i]
            solution = np.linalg.solve(Hf, rhs)
            admissible = True
            for a in range(n_free):
                t[free[a]] = solution[a]
                admissible = admissible and lb[free[a]] - 1e-12 <= solution[a] <= ub[free[a]] + 1e-12
            if not admissible:
                continue
        e = A @ t - tau
        objective = e @ e + REGULARISATION * (t @ t)
        if objective < best:
            best = objective
            T[:] = t
