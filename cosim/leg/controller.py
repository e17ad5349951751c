"""The paper's stance-leg controller: plan -> inverse kinematics -> computed torque ->
muscle forces -> motor position references, one call per communication step. The command
row of a leg (`COMMAND`) is the biped controller's too (`biped_control.LEG`)."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .distribution import (
    PRETENSION, RADIUS, DistributionParameters, Distributor, _achieved, _muscle_torques, _torques, distributor,
)
from .dynamics import _inverse_dynamics
from .jit import kernel
from .kinematics import (
    A_LENGTH, B_LENGTH, LegState, Phase, UnreachableError, _joint_reference, _reachable, chain, pose, unreachable,
)
from .layout import Field, Layout
from .muscles import MUSCLES, REST_LENGTH, MuscleParameters, _forces, _joint_side, _static, moment_arms
from .params import JOINT_NAMES, LegParameters
from .trajectory import GaitParameters, _stance_target


@dataclass(frozen=True)
class ControlParameters:
    """kp (1/s^2), kd (1/s): joint-space PD gains of the computed-torque law
    tau = D(q) (qdd_d + kp e + kd de) + C(q, qd) qd + g(q) - J^T F_known, e = q_d - q.
    rate_step (s): central-difference step for the force-reference rate.
    reference: "measured" (default): cable references about the measured joint angles,
    x = M^T q + stretch(f); "planned": about the planned ones, x = M^T q_d + stretch(f), so
    that the muscles' own stiffness pulls the leg back to its plan (stiffness control)."""

    kp: float = 400.0
    kd: float = 40.0
    distribution: DistributionParameters = field(default_factory=DistributionParameters)
    muscle: MuscleParameters = field(default_factory=MuscleParameters)
    rate_step: float = 1e-3
    reference: str = "measured"

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise ValueError(f"ControlParameters.reference {self.reference!r} is not one of {', '.join(REFERENCES)}")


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


def _no_force(t: float) -> tuple[float, float]:
    return (0.0, 0.0)


COMMAND = Layout([
    *[Field(f"q_{j}_planned", "rad") for j in JOINT_NAMES],
    *[Field(f"qd_{j}_planned", "rad/s") for j in JOINT_NAMES],
    *[Field(f"tau_{j}", "N.m", description="asked joint torque") for j in JOINT_NAMES],
    *[Field(f"T{i}", "N.m", description="muscle torque") for i in range(1, 6)],
    Field("f_ref", "N", labels=MUSCLES), Field("x_ref", "m", labels=MUSCLES), Field("v_ref", "m/s", labels=MUSCLES),
    Field("torque_error", "N.m", description="asked minus deliverable joint torque"),
    Field("over_stretch", "1", labels=MUSCLES), Field("phase", "1", description="1 stance, 0 swing"),
])
"""Layout of one leg's command row: planned joint angles (rad) and rates (rad/s), asked joint
torques (0 on a joint the stance chain does not drive), T1..T5, muscle force, cable position
and velocity references over MUSCLES, the torque error, 1 for every muscle stretched beyond
its rest length, and the phase."""
Q_DES, QD_DES, TAU, T_MUSCLE, FORCE, X_REF, V_REF, TORQUE_ERROR, OVER_STRETCH, PHASE = (COMMAND.offset(n) for n in (
    "q_hip_planned", "qd_hip_planned", "tau_hip", "T1", "f_ref", "x_ref", "v_ref", "torque_error", "over_stretch",
    "phase"))
GAINS = Layout([Field("kp", "1/s^2"), Field("kd", "1/s"), Field("rate_step", "s"),
                Field("planned", "1", description="1: cable references about the planned joint angles")])
"""Layout of the controller's packed gains (`ControlParameters`)."""
GAINS_KP, GAINS_KD, GAINS_RATE_STEP, GAINS_PLANNED = (GAINS.offset(n) for n in GAINS.names)
REFERENCES = ("measured", "planned")


class Controller:
    """Controller of the paper's stance leg (figures 5-10; needs a one-step gait).
    `known_force(t)` (N, world frame) is the push on the hip that it compensates through
    -J^T F, eq. (12).

    Everything that depends on the parameters alone (the chain, the distribution's
    pseudo-inverse, null space and bounds, the moment arms) is packed here for the compiled
    `_command` kernel. Commands and leg states are per leg (one row, one state) as the
    simulator's."""

    def __init__(
        self,
        params: LegParameters,
        gait: GaitParameters,
        control: ControlParameters = ControlParameters(),
        known_force: Callable[[float], np.ndarray] | None = None,
    ) -> None:
        if gait.n_steps != 1:
            raise ValueError("a single stance leg needs a one-step gait (n_steps=1)")
        self.params, self.gait, self.control = params, gait, control
        self.chain = chain(params, Phase.STANCE)
        self.known_force = known_force or _no_force
        self._M = moment_arms(params.r)
        self._distribution = distributor(Phase.STANCE, params, control.distribution).packed
        self._joints = np.array([*self.chain.joints, self.chain.free_joint], dtype=np.int64)
        self._gains = GAINS.pack({"kp": control.kp, "kd": control.kd, "rate_step": control.rate_step,
                                  "planned": REFERENCES.index(control.reference)})

    def set_pretension(self, pretension: tuple[float, float, float, float]) -> None:
        """Change the co-contraction of pairs 1..4 (N) for the commands from now on (the
        distribution's pretension and force bounds; stiffness control)."""
        dp = replace(self.control.distribution, pretension=tuple(float(p) for p in pretension))
        self._distribution = Distributor(Phase.STANCE, self.params, dp).packed

    def first_unreachable(self, stop_time: float, per_step: int = 200,
                          most: int = 100_000) -> tuple[float, UnreachableError] | None:
        """The first time t (s) in [0, stop_time] at which the plan leaves the leg's reach,
        and the error, or None; the plan is sampled `per_step` times per step (at most
        `most` times in all) and at both ends."""
        g = self.gait
        count = min(math.ceil(stop_time / g.step_period * per_step), most)
        for t in np.linspace(0.0, stop_time, max(count, 1) + 1):
            x, z = _stance_target(g.packed, 0, float(t))[:2]
            if not _reachable(self.chain.packed, x, z):
                return float(t), unreachable(self.chain, x, z)
        return None

    def commands_into(self, t: float, q: np.ndarray, qd: np.ndarray, known_force: tuple[float, float],
                      out: np.ndarray) -> None:
        """The leg's command at time t (s) from its joint angles q (rad) and rates qd (rad/s)
        over (hip, knee, ankle), one row in q, qd and out (layout COMMAND), under the known
        force `self.known_force(t)` (N), passed in. Raises UnreachableError if the plan
        leaves the leg's reach."""
        when, x, z = _command(self.chain.packed, self.gait.packed, self._distribution, self.control.muscle.packed,
                              self._gains, self._M, self._joints, t, q[0], qd[0], float(known_force[0]),
                              float(known_force[1]), out[0])
        if when == when:
            raise unreachable(self.chain, x, z)

    def __call__(self, t: float, legs: Sequence[LegState]) -> tuple[LegCommand, ...]:
        """The command at time t (s) from the measured leg state (one)."""
        if len(legs) != 1:
            raise ValueError(f"expected 1 leg state, got {len(legs)}")
        out = np.empty((1, COMMAND.size))
        self.commands_into(t, np.array([legs[0].q], dtype=float), np.array([legs[0].qd], dtype=float),
                           self.known_force(t), out)
        row, limit = out[0], self.control.distribution.force_limit
        forces = row[FORCE:X_REF]
        report = Report(
            push=tuple(n for n, f in zip(MUSCLES, forces) if f < -1e-9),
            over_limit=tuple(n for n, f in zip(MUSCLES, forces) if f > limit * (1 + 1e-9)),
            over_stretch=tuple(n for n, flag in zip(MUSCLES, row[OVER_STRETCH:PHASE]) if flag),
            torque_error=float(row[TORQUE_ERROR]),
        )
        return (LegCommand(Phase.STANCE, row[Q_DES:QD_DES], row[QD_DES:TAU], row[TAU:T_MUSCLE],
                           row[T_MUSCLE:FORCE], forces, row[X_REF:V_REF], row[V_REF:TORQUE_ERROR], report),)


# -- kernels ---------------------------------------------------------------------------------


@kernel
def _plan(c: np.ndarray, g: np.ndarray, t: float):
    """The stance chain's plan at time t (s): reachable flag, tip target (x, z) (m) and the
    joint reference (q, qd, qdd, pose; see `kinematics._joint_reference`)."""
    target = _stance_target(g, 0, t)
    x, z = target[0], target[1]
    ok = _reachable(c, x, z)
    if not ok:  # a reachable stand-in keeps the arithmetic finite; the caller raises with (x, z)
        target = (c[A_LENGTH] + c[B_LENGTH], 0.0, 0.0, 0.0, 0.0, 0.0)
    q, qd, qdd, ps = _joint_reference(c, (target[0], target[1]), (target[2], target[3]), (target[4], target[5]))
    return ok, x, z, q, qd, qdd, ps


@kernel
def _feedforward(c, g, d, t, force, T, f):
    """Muscle torques T and forces f (N) of the plan alone (no feedback) at time t (s).
    Returns whether the plan is within reach at t, and its tip target (x, z) (m) there."""
    ok, x, z, q, qd, qdd, ps = _plan(c, g, t)
    tau = _inverse_dynamics(c, ps, qd, qdd, force, (0.0, 0.0))
    _muscle_torques(d, _torques(d, tau[0], tau[1]), T)
    _forces(T, d[RADIUS], d[PRETENSION:], f)
    return ok, x, z


@kernel
def _command(c, g, d, mp, gains, M, joints, t, q, qd, fx, fz, out):
    """The stance leg's command into out (layout COMMAND): plan -> inverse kinematics ->
    computed torque tau = D (qdd_d + kp e + kd de) + C qd + g - J^T F (eqs. 7-13) ->
    distribution -> muscle forces -> motor references x = M^T q + total_stretch(f), xd =
    M^T qd + total_stretch'(f) fdot, with fdot the central difference of the feedforward
    forces along the plan; joints = (the chain's two joints, the free one). Returns (nan, 0,
    0), or the time and tip target (m) of a plan point out of reach."""
    j0, j1, free = joints[0], joints[1], joints[2]
    force = (fx, fz)
    out[PHASE] = 1.0
    ok, x, z, q_d, qd_d, qdd_d, _ = _plan(c, g, t)
    if not ok:
        return t, x, z
    kp, kd, dt = gains[GAINS_KP], gains[GAINS_KD], gains[GAINS_RATE_STEP]
    q2, qd2 = (q[j0], q[j1]), (qd[j0], qd[j1])
    qdd_cmd = (qdd_d[0] + kp * (q_d[0] - q2[0]) + kd * (qd_d[0] - qd2[0]),
               qdd_d[1] + kp * (q_d[1] - q2[1]) + kd * (qd_d[1] - qd2[1]))
    tau2 = _inverse_dynamics(c, pose(c, q2[0], q2[1]), qd2, qdd_cmd, force, (0.0, 0.0))
    generators = _torques(d, tau2[0], tau2[1])
    T, forces = out[T_MUSCLE:FORCE], out[FORCE:X_REF]
    _muscle_torques(d, generators, T)
    _forces(T, d[RADIUS], d[PRETENSION:], forces)
    achieved = _achieved(d, generators)
    out[TORQUE_ERROR] = math.hypot(achieved[0] - tau2[0], achieved[1] - tau2[1])
    for base, a, b, total in ((Q_DES, q_d[0], q_d[1], np.pi / 2), (QD_DES, qd_d[0], qd_d[1], 0.0)):
        out[base + j0], out[base + j1], out[base + free] = a, b, total - (a + b)
    out[TAU + j0], out[TAU + j1], out[TAU + free] = tau2[0], tau2[1], 0.0
    T_ff, ahead, behind = np.empty(5), np.empty(9), np.empty(9)
    for when, into in ((t + dt, ahead), (t - dt, behind)):
        ok, x, z = _feedforward(c, g, d, when, force, T_ff, into)
        if not ok:
            return when, x, z
    about_plan = gains[GAINS_PLANNED] == 1.0
    q_ref = out[Q_DES:QD_DES] if about_plan else q
    qd_ref = out[QD_DES:TAU] if about_plan else qd
    for m in range(9):
        s, total, compliance = _static(forces[m], mp)
        out[X_REF + m] = _joint_side(M, q_ref, m) + total
        out[V_REF + m] = _joint_side(M, qd_ref, m) + compliance * ((ahead[m] - behind[m]) / (2 * dt))
        out[OVER_STRETCH + m] = 1.0 if s > mp[REST_LENGTH] else 0.0
    return math.nan, 0.0, 0.0
