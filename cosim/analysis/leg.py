"""The static leg the capacity and stiffness analyses work on: one chain (`cosim.leg.chain`)
at a posture, its muscles and their force bounds.

A chain integrates two joints (stance: ankle, knee; swing: hip, knee); its third joint
follows from hip + knee + ankle = pi/2 (upright trunk, flat foot). So a muscle acts on the
chain with the torque rows of its driven joints (`torque_arms`, what `cosim.leg.simulator`
applies; a torque at the third joint is taken by the trunk or the foot), while its
joint-side length x_joint = M^T q changes with all three angles (`length_arms`, the
chain-coordinate derivative of M^T q). The two agree for every muscle that does not cross
the third joint (all of the paper's stance muscles e2, f2, e4, f4, e5).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cosim.leg import MUSCLES, Chain, LegParameters, Phase, chain, coriolis_matrix, gravity_torque, jacobian
from cosim.leg import moment_arms, tip_position

PAIRS = (("e1", "f1"), ("e2", "f2"), ("e3", "f3"), ("e4", "f4"))
"""The antagonistic pairs 1..4 (e5 has no antagonist)."""
BIARTICULAR = ("e3", "f3", "e5")


@dataclass(frozen=True)
class Posture:
    """Joint angles q (rad) and rates qd (rad/s) as (hip, knee, ankle), the leg's phase and
    the time (s) it was recorded at (None for a posture given by hand)."""

    q: np.ndarray
    phase: Phase = Phase.STANCE
    qd: np.ndarray = field(default_factory=lambda: np.zeros(3))
    time: float | None = None

    def __post_init__(self) -> None:
        q = np.asarray(self.q, dtype=float)
        if q.shape != (3,) or abs(q.sum() - np.pi / 2) > 1e-6:
            raise ValueError(f"a posture needs hip + knee + ankle = pi/2 rad, got {q} (sum {q.sum():.6f})")
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "qd", np.asarray(self.qd, dtype=float))


@dataclass(frozen=True)
class Muscles:
    """The muscles of a leg (subset of MUSCLES, in that order), their largest force
    force_max (N) and the pretension of pairs 1..4 (N), each pair's lower force bound."""

    names: tuple[str, ...]
    force_max: float
    pretension: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "names", tuple(m for m in MUSCLES if m in self.names))
        if not self.force_max > max(self.pretension):
            raise ValueError(f"force_max {self.force_max} N must exceed every pretension {self.pretension}")

    @property
    def lower(self) -> np.ndarray:
        """Lower force bound of each muscle (N): its pair's pretension, 0 for e5."""
        pre = {m: p for pair, p in zip(PAIRS, self.pretension) for m in pair}
        return np.array([pre.get(m, 0.0) for m in self.names])

    @property
    def upper(self) -> np.ndarray:
        return np.full(len(self.names), self.force_max)

    def without(self, removed: tuple[str, ...]) -> Muscles:
        return Muscles(tuple(m for m in self.names if m not in removed), self.force_max, self.pretension)


@dataclass(frozen=True)
class StaticLeg:
    """One leg's chains (`cosim.leg.chain` of each phase: stance from the ankle, swing from
    the hip) and moment arms."""

    params: LegParameters

    def chain(self, phase: Phase) -> Chain:
        return chain(self.params, phase)

    def chain_angles(self, posture: Posture) -> tuple[np.ndarray, np.ndarray]:
        """The chain's two joint angles (rad) and rates (rad/s)."""
        joints = list(self.chain(posture.phase).joints)
        return posture.q[joints], posture.qd[joints]

    def jacobian(self, posture: Posture) -> np.ndarray:
        """d end point / d chain angles (m/rad), eq. (6) in stance."""
        return jacobian(self.chain(posture.phase), self.chain_angles(posture)[0])

    def end_point(self, posture: Posture) -> np.ndarray:
        """End point (m) relative to the chain's base: hip above the ankle (stance), ankle
        below the hip (swing)."""
        return tip_position(self.chain(posture.phase), self.chain_angles(posture)[0])

    def bias(self, posture: Posture, gravity: bool = True, velocity: bool = True) -> np.ndarray:
        """Joint torques (N m) the muscles must supply before any end-point force:
        g(q) (eq. 10) and C(q, qd) qd (eq. 9), each optional."""
        ch = self.chain(posture.phase)
        q2, qd2 = self.chain_angles(posture)
        out = np.zeros(2)
        if gravity:
            out += gravity_torque(ch, q2)
        if velocity:
            out += coriolis_matrix(ch, q2, qd2) @ qd2
        return out

    def torque_arms(self, phase: Phase, names: tuple[str, ...]) -> np.ndarray:
        """2 x n moment arms (m): chain torques = torque_arms @ f."""
        M = moment_arms(self.params.r)
        return M[np.ix_(list(self.chain(phase).joints), [MUSCLES.index(m) for m in names])]

    def length_arms(self, phase: Phase, names: tuple[str, ...]) -> np.ndarray:
        """2 x n: d x_joint / d chain angles (m/rad), x_joint = M^T q with the third joint
        following from the sum pi/2."""
        ch = self.chain(phase)
        dq = np.zeros((3, 2))  # d (hip, knee, ankle) / d chain angles
        for column, joint in enumerate(ch.joints):
            dq[joint, column] = 1.0
            dq[ch.free_joint, column] = -1.0
        M = moment_arms(self.params.r)[:, [MUSCLES.index(m) for m in names]]
        return (M.T @ dq).T
