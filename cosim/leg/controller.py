"""Walking controller: plan -> inverse kinematics -> computed torque -> muscle forces ->
motor position references, one call per communication step."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .distribution import DistributionParameters, distributor
from .dynamics import Vec2, _inverse_dynamics
from .kinematics import LegState, Phase, Pose, _full_angles, _joint_reference, chains, pose
from .muscles import MUSCLES, MuscleParameters, _static, moment_arms
from .params import LegParameters
from .trajectory import GaitParameters, Point, _hip, _stance_target, _swing_target, stance_leg, step_index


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


class _PlanPoint:
    """The plan of one chain at time t (s): joint angles q (rad), rates qd (rad/s) and
    accelerations qdd (rad/s^2) as (a, b) pairs, the pose at q, the base acceleration
    (m/s^2); and the feed-forward muscle forces (N) for the known force `force` (N)."""

    __slots__ = ("t", "q", "qd", "qdd", "pose", "base_acceleration", "force", "forces")

    def __init__(self, t: float, q: Vec2, qd: Vec2, qdd: Vec2, pose: Pose, base_acceleration: Vec2) -> None:
        self.t, self.q, self.qd, self.qdd, self.pose = t, q, qd, qdd, pose
        self.base_acceleration = base_acceleration
        self.force: Vec2 | None = None
        self.forces: list[float] = []


def _no_force(t: float) -> tuple[float, float]:
    return (0.0, 0.0)


class Controller:
    """Controller of one stance leg (legs=1, the paper's figures 5-10; needs a one-step
    gait) or of two walking legs (legs=2). `known_force(t)` (N, world frame) is the push
    on the hip that the stance leg compensates through -J^T F, eq. (12).

    Everything that depends on the parameters alone (chains, the distribution's
    pseudo-inverse, null space and bounds, the moment arms) is set up here; a call works
    on plain floats (`kinematics`, `dynamics` and `distribution` kernels)."""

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
        self.known_force = known_force or _no_force
        self._M = moment_arms(params.r)
        self._distributors = {phase: distributor(phase, params, control.distribution) for phase in Phase}
        self._plans: dict[tuple[Phase, int], list[_PlanPoint]] = {}  # see `_plan`

    def _task(self, phase: Phase, k: int, t: float) -> tuple[Point, Vec2]:
        """The chain's tip path point at time t of step k (relative to its base) and the
        base acceleration (m/s^2): the stance leg carries the hip, the swing leg hangs
        from the (accelerating) hip."""
        if phase is Phase.STANCE:
            return _stance_target(self.gait, k, t), (0.0, 0.0)
        hip = _hip(self.gait, t)
        return _swing_target(self.gait, k, t), (hip[4], hip[5])

    def _plan(self, phase: Phase, k: int, t: float) -> _PlanPoint:
        """The plan of `phase` at time t (s) of step k. A call at t needs it at t - dt, t
        and t + dt (the force rate); at a communication step h = dt the next call
        needs t and t + dt again, so points are kept and reused for times that agree
        to within round-off (the engine's t + h and its next time start + (i+1) h
        differ by an ulp or so)."""
        points = self._plans.get((phase, k))
        if points is None:
            if len(self._plans) >= 4:  # forget the oldest step
                del self._plans[next(iter(self._plans))]
            points = self._plans[(phase, k)] = []
        tolerance = 1e-15 * (1.0 + abs(t))
        for point in points:
            if abs(point.t - t) <= tolerance:
                return point
        target, base_acceleration = self._task(phase, k, t)
        point = _PlanPoint(t, *_joint_reference(self.chains[phase], target[0:2], target[2:4], target[4:6]),
                           base_acceleration)
        points.append(point)
        if len(points) > 4:
            del points[0]
        return point

    def _feedforward(self, phase: Phase, k: int, t: float, force: Vec2) -> list[float]:
        """Muscle forces (N) of the plan alone (no feedback) at time t of step k under the
        known force (N), kept with the plan point for the next call at the same force."""
        point = self._plan(phase, k, t)
        if point.force != force:
            tip_force = force if phase is Phase.STANCE else (0.0, 0.0)
            tau = _inverse_dynamics(self.chains[phase], point.pose, point.qd, point.qdd, tip_force,
                                    point.base_acceleration)
            d = self._distributors[phase]
            point.force, point.forces = force, d.forces(d.muscle_torques(d.torques(tau)))
        return point.forces

    def _command(self, leg: int, t: float, state: LegState) -> LegCommand:
        c = self.control
        k = step_index(self.gait, t)
        phase = Phase.STANCE if stance_leg(self.gait, k) == leg else Phase.SWING
        fx, fz = self.known_force(t)
        F = (float(fx), float(fz))
        ch, d = self.chains[phase], self._distributors[phase]
        plan = self._plan(phase, k, t)
        q_d, qd_d, qdd_d, base_acceleration = plan.q, plan.qd, plan.qdd, plan.base_acceleration
        tip_force = F if phase is Phase.STANCE else (0.0, 0.0)
        q, qd = state.q.tolist(), state.qd.tolist()
        j0, j1 = ch.joints
        q2, qd2 = (q[j0], q[j1]), (qd[j0], qd[j1])
        kp, kd = c.kp, c.kd
        qdd_cmd = (qdd_d[0] + kp * (q_d[0] - q2[0]) + kd * (qd_d[0] - qd2[0]),
                   qdd_d[1] + kp * (q_d[1] - q2[1]) + kd * (qd_d[1] - qd2[1]))
        tau2 = _inverse_dynamics(ch, pose(ch, *q2), qd2, qdd_cmd, tip_force, base_acceleration)
        generators = d.torques(tau2)
        T = d.muscle_torques(generators)
        forces = d.forces(T)
        achieved = d.achieved(generators)
        # Rate of the force reference: central difference of the feedforward forces along
        # the plan of the same step, at the current known force.
        dt = c.rate_step
        ahead, behind = self._feedforward(phase, k, t + dt, F), self._feedforward(phase, k, t - dt, F)
        # Motor references x = M^T q + total_stretch(f), xd = M^T qd + total_stretch'(f) fdot.
        mp, limit = c.muscle, c.distribution.force_limit
        # M^T q exactly as `Simulator.muscle_displacement` computes it, so that a muscle
        # asked for zero force gets exactly zero stretch at the muscle FMU.
        x_joint, xd_joint = (self._M.T @ state.q).tolist(), (self._M.T @ state.qd).tolist()
        two_dt = 2 * dt
        x, xd, over_stretch = [], [], []
        for name, f, f_ahead, f_behind, xj, xdj in zip(MUSCLES, forces, ahead, behind, x_joint, xd_joint):
            s, total, compliance = _static(f, mp)
            x.append(xj + total)
            xd.append(xdj + compliance * ((f_ahead - f_behind) / two_dt))
            if s > mp.rest_length:
                over_stretch.append(name)
        report = Report(
            push=tuple(n for n, f in zip(MUSCLES, forces) if f < -1e-9) if min(forces) < -1e-9 else (),
            over_limit=tuple(n for n, f in zip(MUSCLES, forces) if f > limit * (1 + 1e-9))
            if max(forces) > limit * (1 + 1e-9) else (),
            over_stretch=tuple(over_stretch),
            torque_error=math.hypot(achieved[0] - tau2[0], achieved[1] - tau2[1]),
        )
        tau = [0.0, 0.0, 0.0]
        tau[j0], tau[j1] = tau2
        return LegCommand(
            phase,
            np.array(_full_angles(ch, *q_d)),
            np.array(_full_angles(ch, *qd_d, total=0.0)),
            np.array(tau),
            np.array(T),
            np.array(forces),
            np.array(x),
            np.array(xd),
            report,
        )

    def __call__(self, t: float, legs: Sequence[LegState]) -> tuple[LegCommand, ...]:
        """Commands for every leg at time t (s) from the measured leg states."""
        if len(legs) != self.legs:
            raise ValueError(f"expected {self.legs} leg states, got {len(legs)}")
        return tuple(self._command(j, t, s) for j, s in enumerate(legs))
