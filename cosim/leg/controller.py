"""Walking controller: plan -> inverse kinematics -> computed torque -> muscle forces ->
motor position references, one call per communication step."""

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
    A_LENGTH, B_LENGTH, LegState, Phase, UnreachableError, _joint_reference, _reachable, chains, pose, unreachable,
)
from .muscles import MUSCLES, REST_LENGTH, MuscleParameters, _forces, _joint_side, _static, moment_arms
from .params import LegParameters
from .trajectory import GaitParameters, _hip, _stance_target, _step_index, _swing_target, stance_leg, step_index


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


# Layout of one leg's command row (`Controller.commands_into`): planned joint angles (rad)
# and rates (rad/s) over (hip, knee, ankle), asked joint torques (N m), T1..T5 (N m), muscle
# forces (N), cable position (m) and velocity (m/s) references over MUSCLES, the torque
# error (N m), 1 for every muscle stretched beyond its rest length, and 1 in stance (0 in
# swing).
Q_DES, QD_DES, TAU, T_MUSCLE, FORCE, X_REF, V_REF, TORQUE_ERROR, OVER_STRETCH, PHASE, COMMAND = (
    0, 3, 6, 9, 14, 23, 32, 41, 42, 51, 52)
GAINS_KP, GAINS_KD, GAINS_RATE_STEP, GAINS_PLANNED = range(4)
REFERENCES = ("measured", "planned")


class Controller:
    """Controller of one stance leg (legs=1, the paper's figures 5-10; needs a one-step
    gait) or of two walking legs (legs=2). `known_force(t)` (N, world frame) is the push
    on the hip that the stance leg compensates through -J^T F, eq. (12).

    Everything that depends on the parameters alone (chains, the distribution's
    pseudo-inverse, null space and bounds, the moment arms) is packed here for the
    compiled `_commands` kernel, which computes every leg's command in one call."""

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
        phases = (Phase.STANCE, Phase.SWING)  # kernel phase index 0, 1
        self._chains = np.stack([self.chains[ph].packed for ph in phases])
        self._distributions = np.stack([self._distributors[ph].packed for ph in phases])
        self._joints = np.array([[*self.chains[ph].joints, self.chains[ph].free_joint] for ph in phases], dtype=np.int64)
        self._gains = np.array([control.kp, control.kd, control.rate_step, REFERENCES.index(control.reference)])

    def set_pretension(self, pretension: tuple[float, float, float, float]) -> None:
        """Change the co-contraction of pairs 1..4 (N) for the commands from now on (the
        distribution's pretension and force bounds; stiffness control)."""
        dp = replace(self.control.distribution, pretension=tuple(float(p) for p in pretension))
        self._distributions = np.stack([Distributor(ph, self.params, dp).packed for ph in (Phase.STANCE, Phase.SWING)])

    def phase(self, leg: int, t: float) -> Phase:
        """The phase of `leg` at time t (s)."""
        return Phase.STANCE if stance_leg(self.gait, step_index(self.gait, t)) == leg else Phase.SWING

    def first_unreachable(self, stop_time: float, per_step: int = 200,
                          most: int = 100_000) -> tuple[float, UnreachableError] | None:
        """The first time t (s) in [0, stop_time] at which the plan leaves a leg's reach, and
        the error, or None; the plan is sampled `per_step` times per step (at most `most`
        times in all) and at both ends."""
        g = self.gait
        count = min(math.ceil(stop_time / g.step_period * per_step), most)
        for t in np.linspace(0.0, stop_time, max(count, 1) + 1):
            k = step_index(g, t)
            for leg in range(self.legs):
                stance = stance_leg(g, k) == leg
                x, z = (_stance_target if stance else _swing_target)(g.packed, k, float(t))[:2]
                chain = self.chains[Phase.STANCE if stance else Phase.SWING]
                if not _reachable(chain.packed, x, z):
                    return float(t), unreachable(chain, x, z)
        return None

    def commands_into(self, t: float, q: np.ndarray, qd: np.ndarray, known_force: tuple[float, float],
                      out: np.ndarray) -> None:
        """The command of every leg at time t (s) from its joint angles q (rad) and rates qd
        (rad/s) over (hip, knee, ankle), one row per leg in q, qd and out (layout Q_DES ..
        PHASE), under the known force `self.known_force(t)` (N), passed in. Raises
        UnreachableError if the plan leaves a leg's reach."""
        leg, x, z = _commands(self._chains, self._distributions, self._joints, self.gait.packed,
                              self.control.muscle.packed, self._gains, self._M, t, q, qd,
                              float(known_force[0]), float(known_force[1]), out)
        if leg >= 0:
            raise unreachable(self.chains[self.phase(leg, t)], x, z)

    def __call__(self, t: float, legs: Sequence[LegState]) -> tuple[LegCommand, ...]:
        """Commands for every leg at time t (s) from the measured leg states."""
        if len(legs) != self.legs:
            raise ValueError(f"expected {self.legs} leg states, got {len(legs)}")
        out = np.empty((self.legs, COMMAND))
        self.commands_into(t, np.array([s.q for s in legs], dtype=float), np.array([s.qd for s in legs], dtype=float),
                           self.known_force(t), out)
        limit = self.control.distribution.force_limit
        commands = []
        for row in out:
            forces = row[FORCE:X_REF]
            report = Report(
                push=tuple(n for n, f in zip(MUSCLES, forces) if f < -1e-9),
                over_limit=tuple(n for n, f in zip(MUSCLES, forces) if f > limit * (1 + 1e-9)),
                over_stretch=tuple(n for n, flag in zip(MUSCLES, row[OVER_STRETCH:PHASE]) if flag),
                torque_error=float(row[TORQUE_ERROR]),
            )
            commands.append(LegCommand(Phase.STANCE if row[PHASE] else Phase.SWING, row[Q_DES:QD_DES],
                                       row[QD_DES:TAU], row[TAU:T_MUSCLE], row[T_MUSCLE:FORCE], forces,
                                       row[X_REF:V_REF], row[V_REF:TORQUE_ERROR], report))
        return tuple(commands)


# -- kernels ---------------------------------------------------------------------------------


@kernel
def _plan(c: np.ndarray, g: np.ndarray, k: int, stance: bool, t: float):
    """The plan of the chain at time t (s) of step k: reachable flag, tip target (x, z) (m),
    joint reference (q, qd, qdd, pose; see `kinematics._joint_reference`) and the base
    acceleration (m/s^2): the stance leg carries the hip, the swing leg hangs from it."""
    if stance:
        target, base_acceleration = _stance_target(g, k, t), (0.0, 0.0)
    else:
        hip = _hip(g, t)
        target, base_acceleration = _swing_target(g, k, t), (hip[4], hip[5])
    x, z = target[0], target[1]
    ok = _reachable(c, x, z)
    if not ok:  # a reachable stand-in keeps the arithmetic finite; the caller raises with (x, z)
        target = (c[A_LENGTH] + c[B_LENGTH], 0.0, 0.0, 0.0, 0.0, 0.0)
    q, qd, qdd, ps = _joint_reference(c, (target[0], target[1]), (target[2], target[3]), (target[4], target[5]))
    return ok, x, z, q, qd, qdd, ps, base_acceleration


@kernel
def _feedforward(c, g, d, k, stance, t, force, T, f):
    """Muscle torques T and forces f (N) of the plan alone (no feedback) at time t (s).
    Returns whether the plan is within reach at t, and its tip target (x, z) (m) there."""
    ok, x, z, q, qd, qdd, ps, base_acceleration = _plan(c, g, k, stance, t)
    tau = _inverse_dynamics(c, ps, qd, qdd, force, base_acceleration)
    _muscle_torques(d, _torques(d, tau[0], tau[1]), T)
    _forces(T, d[RADIUS], d[PRETENSION:], f)
    return ok, x, z


@kernel
def _commands(chains, distributions, joints, g, mp, gains, M, t, q, qd, fx, fz, out):
    """Every leg's command (`_command`) at time t (s) into its row of out; chains,
    distributions and joints are indexed by phase (0 stance, 1 swing). Returns (-1, 0, 0),
    or the first leg whose plan leaves its reach and the tip target (m) there."""
    k = _step_index(g, t)
    for leg in range(q.shape[0]):
        stance = k % 2 == leg  # `trajectory.stance_leg`
        phase = 0 if stance else 1
        out[leg, PHASE] = 1.0 if stance else 0.0
        when, x, z = _command(chains[phase], g, distributions[phase], mp, gains, M, joints[phase], k, stance, t,
                              q[leg], qd[leg], fx, fz, out[leg])
        if when == when:
            return leg, x, z
    return -1, 0.0, 0.0


@kernel
def _command(c, g, d, mp, gains, M, joints, k, stance, t, q, qd, fx, fz, out):
    """One leg's command into out (layout Q_DES .. OVER_STRETCH): plan -> inverse
    kinematics -> computed torque tau = D (qdd_d + kp e + kd de) + C qd + g - J^T F
    (eqs. 7-13) -> distribution -> muscle forces -> motor references
    x = M^T q + total_stretch(f), xd = M^T qd + total_stretch'(f) fdot, with fdot the
    central difference of the feedforward forces along the plan of the same step.
    Returns (nan, 0, 0), or the time and tip target (m) of a plan point out of reach."""
    j0, j1, free = joints[0], joints[1], joints[2]
    force = (fx, fz) if stance else (0.0, 0.0)
    ok, x, z, q_d, qd_d, qdd_d, _, base_acceleration = _plan(c, g, k, stance, t)
    if not ok:
        return t, x, z
    kp, kd, dt = gains[GAINS_KP], gains[GAINS_KD], gains[GAINS_RATE_STEP]
    q2, qd2 = (q[j0], q[j1]), (qd[j0], qd[j1])
    qdd_cmd = (qdd_d[0] + kp * (q_d[0] - q2[0]) + kd * (qd_d[0] - qd2[0]),
               qdd_d[1] + kp * (q_d[1] - q2[1]) + kd * (qd_d[1] - qd2[1]))
    tau2 = _inverse_dynamics(c, pose(c, q2[0], q2[1]), qd2, qdd_cmd, force, base_acceleration)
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
        ok, x, z = _feedforward(c, g, d, k, stance, when, force, T_ff, into)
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
