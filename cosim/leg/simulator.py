"""Forward simulation of the leg(s) under muscle forces, advanced one communication step
at a time with classical RK4 (forces and external force held constant over the step).

legs=1: the paper's single stance leg, ankle fixed at the origin.
legs=2: walking. The stance leg carries the body (its chain includes the swing leg's
mass at the hip); the swing leg hangs from the hip and feels its acceleration. At each
planned switch time k T the swing foot touches down where it is (projected onto the
ground z = 0) and becomes the stance foot; the hip position and velocity are kept (the
new stance angles follow by inverse kinematics, their rates by J^-1 v_hip: an
inelastic touchdown that stops the foot), while the old stance leg lifts off with its
joint angles and rates unchanged.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .dynamics import _forward_dynamics
from .kinematics import (
    LegState,
    Phase,
    _full_angles,
    _jacobian,
    _jacobian_dot_qdot,
    chains,
    full_angles,
    inverse_kinematics,
    jacobian,
    pose,
    tip_position,
)
from .muscles import moment_arms
from .params import LegParameters
from .trajectory import GaitParameters, foothold, stance_target, step_index, swing_target


def rk4_step(f: Callable[[np.ndarray], np.ndarray], y: np.ndarray, h: float) -> np.ndarray:
    """One classical Runge-Kutta step of dy/dt = f(y) over h (s)."""
    k1 = f(y)
    k2 = f(y + h / 2 * k1)
    k3 = f(y + h / 2 * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


class Simulator:
    """Leg forward dynamics. State starts on the plan of `gait` at t = 0 (or at `legs0`)."""

    def __init__(
        self,
        params: LegParameters,
        gait: GaitParameters,
        legs: int = 2,
        substeps: int = 1,
        legs0: tuple[LegState, ...] | None = None,
    ) -> None:
        self.params, self.gait, self.n_legs, self.substeps = params, gait, legs, substeps
        self.chains = chains(params, legs)
        self._M = moment_arms(params.r)
        self.time = 0.0
        self.step_index = 0
        self.stance = 0  # which leg stands
        self.foot = foothold(gait, 0)  # stance foot, world frame (m)
        if legs0 is None:
            legs0 = self._planned_start()
        sw = 1 - self.stance
        parts = [legs0[self.stance].q[list(self.chains[Phase.STANCE].joints)],
                 legs0[self.stance].qd[list(self.chains[Phase.STANCE].joints)]]
        if legs == 2:
            parts += [legs0[sw].q[list(self.chains[Phase.SWING].joints)],
                      legs0[sw].qd[list(self.chains[Phase.SWING].joints)]]
        self.y = np.concatenate(parts)

    def _planned_start(self) -> tuple[LegState, ...]:
        out = []
        for phase, target in ((Phase.STANCE, stance_target(self.gait, 0, 0.0)),
                              (Phase.SWING, swing_target(self.gait, 0, 0.0)))[: self.n_legs]:
            ch = self.chains[phase]
            q = inverse_kinematics(ch, target.p)
            qd = np.linalg.solve(jacobian(ch, q), target.v)
            out.append(LegState(*full_angles(ch, q, qd)))
        return tuple(out)

    @property
    def legs(self) -> tuple[LegState, ...]:
        """Current state of each leg (leg order, not phase order)."""
        y = self.y.tolist()
        states = {self.stance: self._state(Phase.STANCE, y[0:4])}
        if self.n_legs == 2:
            states[1 - self.stance] = self._state(Phase.SWING, y[4:8])
        return tuple(states[j] for j in range(self.n_legs))

    def _state(self, phase: Phase, y: list[float]) -> LegState:
        ch = self.chains[phase]
        return LegState(np.array(_full_angles(ch, y[0], y[1])), np.array(_full_angles(ch, y[2], y[3], total=0.0)))

    @property
    def hip(self) -> tuple[np.ndarray, np.ndarray]:
        """Hip position (m) and velocity (m/s), world frame."""
        ch, q, qd = self.chains[Phase.STANCE], self.y[0:2], self.y[2:4]
        return self.foot + tip_position(ch, q), jacobian(ch, q) @ qd

    def swing_foot(self) -> np.ndarray:
        """Swing foot (ankle) position (m), world frame."""
        return self.hip[0] + tip_position(self.chains[Phase.SWING], self.y[4:6])

    def muscle_displacement(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint-side muscle displacements x_joint = M^T q (m) and their rates (m/s), one
        row of 9 per leg."""
        legs = self.legs
        return (np.array([self._M.T @ s.q for s in legs]), np.array([self._M.T @ s.qd for s in legs]))

    def derivative(self, y: np.ndarray, forces: np.ndarray, force: np.ndarray) -> np.ndarray:
        """dy/dt of the leg state y (the layout of `self.y`) under muscle forces (N, shape
        (legs, 9)) and an external hip force (N), for the current stance leg."""
        torques = self._joint_torques(forces)
        return np.array(self._rates(np.asarray(y, dtype=float).tolist(), torques, (float(force[0]), float(force[1]))))

    def _joint_torques(self, forces: np.ndarray) -> tuple[tuple[float, float], ...]:
        """Torques (N m) on the driven joints of the stance and (legs=2) the swing chain,
        tau = M f, from muscle forces (N, shape (legs, 9))."""
        tau = (self._M @ np.asarray(forces, dtype=float).reshape(self.n_legs, 9).T).T.tolist()
        legs = (self.stance, 1 - self.stance)[: self.n_legs]
        return tuple((tau[j][ch.joints[0]], tau[j][ch.joints[1]])
                     for j, ch in zip(legs, (self.chains[Phase.STANCE], self.chains[Phase.SWING])))

    def _rates(self, y: list[float], torques: tuple[tuple[float, float], ...], force: tuple[float, float]) -> list[float]:
        """Floats kernel of `derivative` with the joint torques of `_joint_torques`."""
        st = self.chains[Phase.STANCE]
        ps = pose(st, y[0], y[1])
        qd = (y[2], y[3])
        qdd = _forward_dynamics(st, ps, qd, torques[0], force, (0.0, 0.0))
        if self.n_legs == 1:
            return [y[2], y[3], qdd[0], qdd[1]]
        j11, j12, j21, j22 = _jacobian(st, ps)
        hx, hz = _jacobian_dot_qdot(st, ps, *qd)
        a_hip = (j11 * qdd[0] + j12 * qdd[1] + hx, j21 * qdd[0] + j22 * qdd[1] + hz)
        sw = self.chains[Phase.SWING]
        qdd_sw = _forward_dynamics(sw, pose(sw, y[4], y[5]), (y[6], y[7]), torques[1], (0.0, 0.0), a_hip)
        return [y[2], y[3], qdd[0], qdd[1], y[6], y[7], qdd_sw[0], qdd_sw[1]]

    def step(self, forces: np.ndarray, h: float, external_force=(0.0, 0.0)) -> tuple[LegState, ...]:
        """Advance by h (s) under muscle forces (N, shape (legs, 9), MUSCLES order) and an
        external force on the hip (N, world frame), both held over the step. Returns the
        new leg states."""
        torques = self._joint_torques(forces)
        F = (float(external_force[0]), float(external_force[1]))
        y = self.y
        for _ in range(self.substeps):
            y = rk4_step(lambda x: np.array(self._rates(x.tolist(), torques, F)), y, h / self.substeps)
        self.y = y
        self.time += h
        if self.n_legs == 2 and step_index(self.gait, self.time) != self.step_index:
            self._switch()
        return self.legs

    def _switch(self) -> None:
        st, sw = self.chains[Phase.STANCE], self.chains[Phase.SWING]
        hip_p, hip_v = self.hip
        new_foot = np.array([self.swing_foot()[0], 0.0])
        q_new = inverse_kinematics(st, hip_p - new_foot)
        qd_new = np.linalg.solve(jacobian(st, q_new), hip_v)
        q_old, qd_old = full_angles(st, self.y[0:2], self.y[2:4])
        lifted = list(sw.joints)
        self.y = np.r_[q_new, qd_new, q_old[lifted], qd_old[lifted]]
        self.foot = new_foot
        self.stance = 1 - self.stance
        self.step_index = step_index(self.gait, self.time)

