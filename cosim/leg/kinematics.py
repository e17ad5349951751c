"""Planar two-link chain of either phase: geometry, forward/inverse kinematics (5)-(6).

Joint angles of a leg are always the 3-vector q = (hip, knee, ankle) (rad):
  ankle q[2]: absolute angle of the shank (ankle -> knee) from the ground's +x axis,
             the paper's theta3; it grows with plantar flexion (foot flat on the ground).
  knee  q[1]: angle of the thigh (knee -> hip) relative to the shank, the paper's
             theta2; > 0 is flexion with the knee ahead of the hip-ankle line.
  hip   q[0]: angle of the thigh relative to the upright trunk, > 0 is extension
             (thigh rotated clockwise, knee behind the hip).
The trunk stays upright and the foot flat, so q[0] + q[1] + q[2] = pi/2 always; each
phase integrates two of the three angles and the third follows (`full_angles`).

A phase is a `Chain`: base point, proximal link A, distal link B, and chain angles
qa (absolute, of link A) and qb (of B relative to A) = signs * (two joint angles) + offsets.
  stance: base = ankle on the ground, A = shank, B = thigh (+ body mass at the hip),
          (qa, qb) = (theta3, theta2): the paper's eq. (5)-(11) exactly.
  swing:  base = hip, A = thigh, B = shank, (qa, qb) = (-theta1 - pi/2, -theta2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from .jit import kernel
from .layout import Field, Layout
from .params import LegParameters

HIP, KNEE, ANKLE = 0, 1, 2


class Phase(Enum):
    """Which end of the leg is fixed: the ankle ("stance", legon) or the hip ("swing", legoff)."""

    STANCE = "stance"
    SWING = "swing"


JOINTS = {Phase.STANCE: (ANKLE, KNEE), Phase.SWING: (HIP, KNEE)}
"""The two joint angles each phase integrates, in the chain's order."""


class UnreachableError(ValueError):
    """An inverse-kinematics target lies outside the leg's reach."""


@dataclass(frozen=True)
class Link:
    """Rigid link: mass (kg), length (m), centre of mass distance from its chain-proximal
    joint (m), inertia about the centre of mass (kg m^2)."""

    mass: float
    length: float
    com: float
    inertia: float


CHAIN = Layout([
    Field("sign", "1", labels=("a", "b"), description="chain angle per joint angle"),
    Field("offset", "rad", labels=("a", "b"), description="chain angle at joint angle 0"),
    Field("a_mass", "kg", description="proximal link A"), Field("a_length", "m"),
    Field("a_com", "m", description="from A's chain-proximal joint"), Field("a_inertia", "kg m^2"),
    Field("b_mass", "kg", description="distal link B"), Field("b_length", "m"), Field("b_com", "m"),
    Field("b_inertia", "kg m^2"), Field("gravity", "m/s^2"),
])
"""Layout of `Chain.packed`, the chain as the float array the kernels take."""
S0, OFF0, A_MASS, A_LENGTH, A_COM, A_INERTIA, B_MASS, B_LENGTH, B_COM, B_INERTIA, GRAVITY = (
    CHAIN.offset(n) for n in CHAIN.names)
S1, OFF1 = S0 + 1, OFF0 + 1


@dataclass(frozen=True)
class Chain:
    """A leg in one phase (see module docstring). `joints` index q = (hip, knee, ankle)."""

    phase: Phase
    joints: tuple[int, int]
    signs: tuple[float, float]
    offsets: tuple[float, float]
    proximal: Link
    distal: Link
    gravity: float
    free_joint: int = field(init=False, repr=False, compare=False)
    """The joint of q the phase does not integrate (it follows from the sum pi/2)."""
    packed: np.ndarray = field(init=False, repr=False, compare=False)
    """The chain for the kernels: signs, offsets, links and gravity (layout `CHAIN`)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "free_joint", ({HIP, KNEE, ANKLE} - set(self.joints)).pop())
        A, B = self.proximal, self.distal
        object.__setattr__(self, "packed", CHAIN.pack({
            "sign": self.signs, "offset": self.offsets, "a_mass": A.mass, "a_length": A.length, "a_com": A.com,
            "a_inertia": A.inertia, "b_mass": B.mass, "b_length": B.length, "b_com": B.com, "b_inertia": B.inertia,
            "gravity": self.gravity}))

    def chain_angles(self, q2: np.ndarray) -> np.ndarray:
        """(qa, qb) (rad) from the chain's two joint angles q2 (rad)."""
        return np.asarray(self.signs) * q2 + np.asarray(self.offsets)


def chain(params: LegParameters, phase: Phase) -> Chain:
    """The two-link chain of `params` in `phase`."""
    p = params
    if phase is Phase.STANCE:
        shank = Link(p.m2, p.l2, p.l2 - p.lc2, p.I2)
        # Thigh from the knee, with the body mass lumped at its hip end.
        m = p.m1 + p.body_mass
        c_thigh = p.l1 - p.lc1
        com = (p.m1 * c_thigh + p.body_mass * p.l1) / m
        inertia = p.I1 + p.m1 * (c_thigh - com) ** 2 + p.body_mass * (p.l1 - com) ** 2
        thigh = Link(m, p.l1, com, inertia)
        return Chain(phase, JOINTS[phase], (1.0, 1.0), (0.0, 0.0), shank, thigh, p.gravity)
    thigh = Link(p.m1, p.l1, p.lc1, p.I1)
    shank = Link(p.m2, p.l2, p.lc2, p.I2)
    return Chain(phase, JOINTS[phase], (-1.0, -1.0), (-np.pi / 2, 0.0), thigh, shank, p.gravity)


@dataclass(frozen=True)
class LegState:
    """Measured state of one leg: joint angles q (rad) and rates qd (rad/s), each the
    3-vector (hip, knee, ankle) satisfying hip + knee + ankle = pi/2."""

    q: np.ndarray
    qd: np.ndarray


def full_angles(ch: Chain, q2: np.ndarray, qd2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """3-vectors (hip, knee, ankle) of angles (rad) and rates (rad/s) from the chain's two,
    using hip + knee + ankle = pi/2 (upright trunk, flat foot)."""
    q, qd = _full_angles(ch, *q2), _full_angles(ch, *qd2, total=0.0)
    return np.array(q), np.array(qd)


def _full_angles(ch: Chain, a: float, b: float, total: float = np.pi / 2) -> list[float]:
    """(hip, knee, ankle) from the chain's two joint values a, b (angles summing to
    pi/2 with the free joint, or rates summing to 0)."""
    out = [0.0, 0.0, 0.0]
    out[ch.joints[0]], out[ch.joints[1]] = a, b
    out[ch.free_joint] = total - (a + b)
    return out


# -- float kernels ----------------------------------------------------------------------
# Compiled (`jit.kernel`) functions of the packed chain c (`Chain.packed`) and floats. A
# pose is the tuple (cos qa, sin qa, cos(qa+qb), sin(qa+qb), cos qb, sin qb) of the chain
# angles (qa, qb) at the chain's two joint angles (a, b).

Pose = tuple[float, float, float, float, float, float]


@kernel
def pose(c: np.ndarray, a: float, b: float) -> Pose:
    """Trigonometric pose (see above) at joint angles a, b (rad)."""
    qa = c[S0] * a + c[OFF0]
    qb = c[S1] * b + c[OFF1]
    qab = qa + qb
    return (math.cos(qa), math.sin(qa), math.cos(qab), math.sin(qab), math.cos(qb), math.sin(qb))


@kernel
def _tip(c: np.ndarray, ps: Pose) -> tuple[float, float]:
    """Tip position (m) relative to the base, eq. (5) in stance."""
    la, lb = c[A_LENGTH], c[B_LENGTH]
    return la * ps[0] + lb * ps[2], la * ps[1] + lb * ps[3]


@kernel
def _jacobian(c: np.ndarray, ps: Pose) -> tuple[float, float, float, float]:
    """d tip / d (a, b) (m/rad) as (J11, J12, J21, J22), eq. (6) in stance."""
    ca, sa, cab, sab = ps[0], ps[1], ps[2], ps[3]
    la, lb = c[A_LENGTH], c[B_LENGTH]
    s0, s1 = c[S0], c[S1]
    return (s0 * (-la * sa - lb * sab), s1 * (-lb * sab), s0 * (la * ca + lb * cab), s1 * (lb * cab))


@kernel
def _jacobian_dot_qdot(c: np.ndarray, ps: Pose, ad: float, bd: float) -> tuple[float, float]:
    """dJ/dt qd (m/s^2) at joint rates (ad, bd) (rad/s)."""
    wa, wab = c[S0] * ad, c[S0] * ad + c[S1] * bd
    ka, kab = c[A_LENGTH] * wa * wa, c[B_LENGTH] * wab * wab
    return -(ka * ps[0] + kab * ps[2]), -(ka * ps[1] + kab * ps[3])


@kernel
def solve2(m: tuple[float, float, float, float], x: float, z: float) -> tuple[float, float]:
    """Solution of the 2x2 system [[m11, m12], [m21, m22]] u = (x, z) (Cramer's rule)."""
    m11, m12, m21, m22 = m
    det = m11 * m22 - m12 * m21
    return (m22 * x - m12 * z) / det, (m11 * z - m21 * x) / det


@kernel
def _reachable(c: np.ndarray, x: float, z: float) -> bool:
    """True if the tip can reach (x, z) (m): its distance from the base lies in the annulus
    [|la - lb|, la + lb] (with 1e-12 m of slack)."""
    la, lb = c[A_LENGTH], c[B_LENGTH]
    d = math.hypot(x, z)
    return abs(la - lb) - 1e-12 <= d <= la + lb + 1e-12


@kernel
def _ik(c: np.ndarray, x: float, z: float) -> tuple[float, float]:
    """Joint angles (rad) putting the tip at a reachable (x, z) (m), knee flexed."""
    la, lb = c[A_LENGTH], c[B_LENGTH]
    d = math.hypot(x, z)
    cq = min(max((d * d - la * la - lb * lb) / (2 * la * lb), -1.0), 1.0)
    qb = c[S1] * math.acos(cq)  # knee flexion theta2 >= 0 in both phases
    qa = math.atan2(z, x) - math.atan2(lb * math.sin(qb), la + lb * math.cos(qb))
    return c[S0] * (qa - c[OFF0]), c[S1] * (qb - c[OFF1])


@kernel
def _joint_reference(c: np.ndarray, p: tuple[float, float], v: tuple[float, float], acc: tuple[float, float]):
    """Joint angles, rates, accelerations for a reachable tip point p (m), v (m/s), acc
    (m/s^2): (q, qd, qdd) as (a, b) pairs and the pose at q, for the dynamics that follow."""
    q = _ik(c, p[0], p[1])
    ps = pose(c, q[0], q[1])
    J = _jacobian(c, ps)
    qd = solve2(J, v[0], v[1])
    hx, hz = _jacobian_dot_qdot(c, ps, qd[0], qd[1])
    qdd = solve2(J, acc[0] - hx, acc[1] - hz)
    return q, qd, qdd, ps


def unreachable(ch: Chain, x: float, z: float) -> UnreachableError:
    """The error for an inverse-kinematics target (x, z) (m) out of the chain's reach."""
    la, lb = ch.proximal.length, ch.distal.length
    return UnreachableError(
        f"{ch.phase.value} leg: target ({x:.4f}, {z:.4f}) m is at {math.hypot(x, z):.4f} m from the "
        f"{'ankle' if ch.phase is Phase.STANCE else 'hip'}, outside the reach "
        f"[{abs(la - lb):.4f}, {la + lb:.4f}] m"
    )


def _require_reach(ch: Chain, x: float, z: float) -> None:
    """Raises UnreachableError if the tip cannot reach (x, z) (m)."""
    if not _reachable(ch.packed, x, z):
        raise unreachable(ch, x, z)


# -- numpy interface ------------------------------------------------------------------------


def _pair(x) -> tuple[float, float]:
    return (float(x[0]), float(x[1]))


def tip_position(ch: Chain, q2: np.ndarray) -> np.ndarray:
    """Chain tip relative to its base (m): hip above the ankle in stance (eq. 5), ankle
    below the hip in swing."""
    return np.array(_tip(ch.packed, pose(ch.packed, *_pair(q2))))


def jacobian(ch: Chain, q2: np.ndarray) -> np.ndarray:
    """d tip / d q2 (m/rad), 2x2; eq. (6) in stance, columns (theta3, theta2)."""
    return np.array(_jacobian(ch.packed, pose(ch.packed, *_pair(q2)))).reshape(2, 2)


def jacobian_dot_qdot(ch: Chain, q2: np.ndarray, qd2: np.ndarray) -> np.ndarray:
    """dJ/dt qd (m/s^2): tip acceleration at zero joint acceleration."""
    return np.array(_jacobian_dot_qdot(ch.packed, pose(ch.packed, *_pair(q2)), *_pair(qd2)))


def inverse_kinematics(ch: Chain, target: np.ndarray) -> np.ndarray:
    """The chain's two joint angles (rad) putting the tip at `target` (m, relative to the
    base), knee flexed (theta2 >= 0). Raises UnreachableError outside the annulus."""
    x, z = _pair(target)
    _require_reach(ch, x, z)
    return np.array(_ik(ch.packed, x, z))


def joint_reference(
    ch: Chain, p: np.ndarray, v: np.ndarray, a: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint angles (rad), rates (rad/s), accelerations (rad/s^2) for a tip path with
    position p (m), velocity v (m/s), acceleration a (m/s^2), relative to the base:
    q by inverse kinematics, qd = J^-1 v, qdd = J^-1 (a - Jdot qd)."""
    _require_reach(ch, *_pair(p))
    q, qd, qdd, _ = _joint_reference(ch.packed, _pair(p), _pair(v), _pair(a))
    return np.array(q), np.array(qd), np.array(qdd)
