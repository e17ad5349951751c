"""Stiffness control under pushes (the paper's future work): co-contraction of the stance
pairs that resist an estimated external force, raised while it acts and lowered after.

Estimator (`PushEstimator`): the residual of the stance chain's equations of motion,
eqs. (7)-(13), D qdd + C qd + g = tau + J^T F: with the measured rates qd, their backward
difference over the communication step for qdd and the chain torques tau = M_c f of the
muscle forces that acted over that step,

    F_raw = J^-T (D qdd + C qd + g - tau),

low-passed by a first-order filter of time constant `filter_time` (s) against the
difference's noise. It needs no force sensor: only the model, the joint encoders and the
muscle forces (the muscle FMUs' tendon force, as a load cell on each cable would give).

Law (`StiffnessControl`): a chain joint j whose torque the push loads, |(J^T F)_j|, gets
pretension p_j = min(max_pretension, gain |(J^T F)_j| / r) on its monoarticular pair (stance:
knee pair 2 and ankle pair 4) once |F| exceeds `threshold`, on top of the scenario's own
pretension; each pretension follows its target through a first-order lag of `rise_time`
(s) going up and `fall_time` going down. With progressive muscle springs (K3 > 0) the
extra tension raises the joints' stiffness (`cosim.analysis.stiffness`); with linear ones
it cannot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dynamics import coriolis_matrix, gravity_torque, mass_matrix
from .kinematics import ANKLE, HIP, KNEE, Chain, jacobian

PAIR_OF_JOINT = {HIP: 0, KNEE: 1, ANKLE: 3}
"""Index (0..3) of the monoarticular pair acting on each joint."""


@dataclass(frozen=True)
class StiffnessControlParameters:
    """gain (1): pretension (N) per newton of pair force the push's joint torque needs;
    max_pretension (N); threshold (N): estimated force below which nothing is added;
    rise_time, fall_time (s): first-order lags of the pretension up and down;
    filter_time (s): the estimator's low-pass time constant."""

    gain: float = 0.5
    max_pretension: float = 300.0
    threshold: float = 10.0
    rise_time: float = 0.01
    fall_time: float = 0.1
    filter_time: float = 0.005

    def __post_init__(self) -> None:
        if not (self.gain >= 0 and self.max_pretension >= 0 and self.threshold >= 0 and self.rise_time > 0
                and self.fall_time > 0 and self.filter_time >= 0):
            raise ValueError(f"invalid StiffnessControlParameters {self}")


class PushEstimator:
    """External force (N, world frame) on the stance chain's tip from the residual of its
    equations of motion (module docstring)."""

    def __init__(self, chain: Chain, filter_time: float) -> None:
        self.chain, self.filter_time = chain, filter_time
        self.estimate = np.zeros(2)
        self._qd: np.ndarray | None = None

    def update(self, q2: np.ndarray, qd2: np.ndarray, tau2: np.ndarray, dt: float) -> np.ndarray:
        """The filtered estimate (N) after a step of dt (s) that ended at chain angles q2
        (rad) and rates qd2 (rad/s) under chain torques tau2 (N m)."""
        if self._qd is not None and dt > 0:
            ch = self.chain
            qdd = (qd2 - self._qd) / dt
            residual = mass_matrix(ch, q2) @ qdd + coriolis_matrix(ch, q2, qd2) @ qd2 + gravity_torque(ch, q2) - tau2
            raw = np.linalg.solve(jacobian(ch, q2).T, residual)
            self.estimate += (dt / (self.filter_time + dt)) * (raw - self.estimate)
        self._qd = np.array(qd2, dtype=float)
        return self.estimate


class StiffnessControl:
    """Pretension of the pairs 1..4 (N) from the estimated push (module docstring)."""

    def __init__(self, chain: Chain, r: float, base: tuple[float, float, float, float],
                 parameters: StiffnessControlParameters) -> None:
        self.chain, self.r, self.base, self.p = chain, r, np.array(base, dtype=float), parameters
        self.estimator = PushEstimator(chain, parameters.filter_time)
        self.extra = np.zeros(4)

    def update(self, q2: np.ndarray, qd2: np.ndarray, tau2: np.ndarray, dt: float) -> np.ndarray:
        """Pretension (N, pairs 1..4) after a step of dt (s); see PushEstimator.update."""
        force = self.estimator.update(q2, qd2, tau2, dt)
        target = np.zeros(4)
        if math.hypot(*force) > self.p.threshold:
            load = np.abs(jacobian(self.chain, q2).T @ force)  # N m on the chain's joints
            for joint, torque in zip(self.chain.joints, load):
                target[PAIR_OF_JOINT[joint]] = min(self.p.max_pretension, self.p.gain * torque / self.r)
        for i in range(4):
            lag = self.p.rise_time if target[i] > self.extra[i] else self.p.fall_time
            self.extra[i] += (1.0 - math.exp(-dt / lag)) * (target[i] - self.extra[i])
        return self.base + self.extra
