"""Walking controller: plan -> inverse kinematics -> computed torque -> muscle forces ->
motor position references, one call per communication step."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .distribution import Distribution, DistributionParameters, distribute
from .dynamics import inverse_dynamics
from .kinematics import Chain, LegState, Phase, chains, full_angles, joint_reference
from .muscles import MUSCLES, MuscleParameters, moment_arms, motor_reference, spring_stretch
from .params import LegParameters
from .trajectory import (
    GaitParameters,
    PathPoint,
    hip,
    stance_leg,
    stance_target,
    step_index,
    swing_target,
)


@dataclass(frozen=True)
class ControlParameters:
    """kp (1/s^2), kd (1/s): joint-space PD gains of the computed-torque law
    tau = D(q) (qdd_d + kp e + kd de) + C(q, qd) qd + g(q) - J^T F_known, e = q_d - q.
    rate_step (s): central-difference step for the force-reference rate."""

    kp: float = 400.0
    kd: float = 40.0
    distribution: DistributionParameters = field(default_factory=DistributionParameters)
    muscle: MuscleParameters = field(default_factory=MuscleParameters)
    rate_step: float = 1e-3


@dataclass(frozen=True)
class Report:
    """Muscles (names from MUSCLES) that would need to push, exceed the force limit, or
    whose spring is stretched beyond the muscle rest length; torque_error (N m) is the
    part of the asked joint torque the bounded distribution could not deliver."""

    push: tuple[str, ...]
    over_limit: tuple[str, ...]
    over_stretch: tuple[str, ...]
    torque_error: float

    @property
    def ok(self) -> bool:
        return not (self.push or self.over_limit or self.over_stretch) and self.torque_error < 1e-6


@dataclass(frozen=True)
class LegCommand:
    """One leg's command. Vectors over (hip, knee, ankle) are 3-long, over MUSCLES 9-long.
    q_des (rad), qd_des (rad/s): planned joint state; tau (N m): asked joint torques (0 on
    the joint the phase does not drive); muscle_torques T1..T5 (N m); forces (N);
    motor_position (m) and motor_velocity (m/s): cable references for the muscle FMUs."""

    phase: Phase
    q_des: np.ndarray
    qd_des: np.ndarray
    tau: np.ndarray
    muscle_torques: np.ndarray
    forces: np.ndarray
    motor_position: np.ndarray
    motor_velocity: np.ndarray
    report: Report


@dataclass(frozen=True)
class _Task:
    chain: Chain
    target: PathPoint  # chain tip relative to its base
    base_acceleration: np.ndarray
    force: np.ndarray  # known external force on the tip (N)


class Controller:
    """Controller of one stance leg (legs=1, the paper's figures 5-10; needs a one-step
    gait) or of two walking legs (legs=2). `known_force(t)` (N, world frame) is the push
    on the hip that the stance leg compensates through -J^T F, eq. (12)."""

    def __init__(
        self,
        params: LegParameters,
        gait: GaitParameters,
        control: ControlParameters = ControlParameters(),
        legs: int = 2,
        known_force: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        if legs == 1 and gait.n_steps != 1:
            raise ValueError("a single stance leg needs a one-step gait (n_steps=1)")
        self.params, self.gait, self.control, self.legs = params, gait, control, legs
        self.chains = chains(params, legs)
        self.known_force = known_force or (lambda t: np.zeros(2))
        self._M = moment_arms(params.r)

    def phase(self, leg: int, t: float) -> Phase:
        """Phase of `leg` at time t (s)."""
        return Phase.STANCE if stance_leg(self.gait, step_index(self.gait, t)) == leg else Phase.SWING

    def _task(self, phase: Phase, k: int, t: float, force: np.ndarray) -> _Task:
        if phase is Phase.STANCE:
            return _Task(self.chains[phase], stance_target(self.gait, k, t), np.zeros(2), force)
        return _Task(self.chains[phase], swing_target(self.gait, k, t), hip(self.gait, t).a, np.zeros(2))

    def _feedforward(self, phase: Phase, k: int, t: float, force: np.ndarray) -> np.ndarray:
        """Muscle forces (N) of the plan alone (no feedback) at time t of step k."""
        task = self._task(phase, k, t, force)
        q, qd, qdd = joint_reference(task.chain, task.target.p, task.target.v, task.target.a)
        tau = inverse_dynamics(task.chain, q, qd, qdd, task.force, task.base_acceleration)
        return distribute(tau, phase, self.params, self.control.distribution).forces

    def _command(self, leg: int, t: float, state: LegState) -> LegCommand:
        c = self.control
        k = step_index(self.gait, t)
        phase = self.phase(leg, t)
        F = np.asarray(self.known_force(t), dtype=float)
        task = self._task(phase, k, t, F)
        ch = task.chain
        q_d, qd_d, qdd_d = joint_reference(ch, task.target.p, task.target.v, task.target.a)
        idx = list(ch.joints)
        q2, qd2 = state.q[idx], state.qd[idx]
        qdd_cmd = qdd_d + c.kp * (q_d - q2) + c.kd * (qd_d - qd2)
        tau2 = inverse_dynamics(ch, q2, qd2, qdd_cmd, task.force, task.base_acceleration)
        dist = distribute(tau2, phase, self.params, c.distribution)
        # Rate of the force reference: central difference of the feedforward forces along
        # the plan of the same step, at the current known force.
        dt = c.rate_step
        force_rate = (self._feedforward(phase, k, t + dt, F) - self._feedforward(phase, k, t - dt, F)) / (2 * dt)
        x, xd = motor_reference(dist.forces, force_rate, self._M.T @ state.q, self._M.T @ state.qd, c.muscle)
        tau = np.zeros(3)
        tau[idx] = tau2
        q_des, qd_des = full_angles(ch, q_d, qd_d)
        return LegCommand(
            phase, q_des, qd_des, tau, dist.muscle_torques, dist.forces, x, xd, self._report(dist)
        )

    def _report(self, dist: Distribution) -> Report:
        f = dist.forces
        lim = self.control.distribution.force_limit
        names = np.array(MUSCLES)
        return Report(
            push=tuple(names[f < -1e-9]),
            over_limit=tuple(names[f > lim * (1 + 1e-9)]),
            over_stretch=tuple(names[spring_stretch(f, self.control.muscle) > self.control.muscle.rest_length]),
            torque_error=dist.torque_error,
        )

    def __call__(self, t: float, legs: Sequence[LegState]) -> tuple[LegCommand, ...]:
        """Commands for every leg at time t (s) from the measured leg states."""
        if len(legs) != self.legs:
            raise ValueError(f"expected {self.legs} leg states, got {len(legs)}")
        return tuple(self._command(j, t, s) for j, s in enumerate(legs))
