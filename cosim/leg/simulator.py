"""Forward simulation of the paper's stance leg under muscle forces (ankle fixed at the
origin), advanced one communication step at a time with classical RK4 (forces and external
force held constant over the step). The integration, the derivative and what is observed
after a step are compiled kernels (`jit`). Walking is the biped's (`biped_simulator`)."""

from __future__ import annotations

import numpy as np

from .dynamics import _forward_dynamics
from .jit import kernel
from .kinematics import (
    A_LENGTH,
    LegState,
    Phase,
    _full_angles,
    _jacobian,
    _tip,
    chain,
    full_angles,
    inverse_kinematics,
    jacobian,
    pose,
    tip_position,
)
from .layout import Field, Layout
from .muscles import MUSCLES, _joint_side, moment_arms
from .params import JOINT_NAMES, LegParameters
from .trajectory import GaitParameters, stance_target

OBSERVED = Layout([
    *[Field(f"q_{j}", "rad") for j in JOINT_NAMES], *[Field(f"qd_{j}", "rad/s") for j in JOINT_NAMES],
    Field("x_joint", "m", labels=MUSCLES, description="joint-side muscle displacement M^T q"),
    Field("v_joint", "m/s", labels=MUSCLES, description="its rate M^T qd"),
    Field("knee_x", "m"), Field("knee_z", "m"), Field("ankle_x", "m"), Field("ankle_z", "m"),
])
"""Layout of the leg's row of `Simulator.observe`: joint angles and rates over (hip, knee,
ankle), joint-side muscle displacements and rates over MUSCLES, knee and ankle (world)."""
Q, QD, X_JOINT, V_JOINT, KNEE, ANKLE = (OBSERVED.offset(n) for n in (
    "q_hip", "qd_hip", "x_joint", "v_joint", "knee_x", "ankle_x"))
HIP = Layout([Field("hip_x", "m"), Field("hip_z", "m"), Field("hip_vx", "m/s"), Field("hip_vz", "m/s")])
"""Layout of the hip's position and velocity (world) of `Simulator.observe`."""


class Simulator:
    """The stance leg's forward dynamics. State starts on the plan of `gait` at t = 0 (or at
    `legs0`, one leg state). The state y is the stance chain's angles (2) and their rates (2);
    the foot stands at the origin. Leg states and observation rows are per leg (one)."""

    def __init__(
        self,
        params: LegParameters,
        gait: GaitParameters,
        substeps: int = 1,
        legs0: tuple[LegState, ...] | None = None,
    ) -> None:
        self.params, self.gait, self.substeps = params, gait, substeps
        self.chain = chain(params, Phase.STANCE)
        self._joints = np.array([*self.chain.joints, self.chain.free_joint], dtype=np.int64)
        self._M = moment_arms(params.r)
        self._observed = np.zeros((1, OBSERVED.size))
        self._hip = np.zeros(HIP.size)
        self.time = 0.0
        self.foot = np.zeros(2)  # the stance foot (ankle), world frame (m)
        if legs0 is None:
            legs0 = self._planned_start()
        joints = list(self.chain.joints)
        self.y = np.concatenate([legs0[0].q[joints], legs0[0].qd[joints]])

    def _planned_start(self) -> tuple[LegState, ...]:
        target = stance_target(self.gait, 0, 0.0)
        q = inverse_kinematics(self.chain, target.p)
        qd = np.linalg.solve(jacobian(self.chain, q), target.v)
        return (LegState(*full_angles(self.chain, q, qd)),)

    @property
    def legs(self) -> tuple[LegState, ...]:
        """The current leg state (one)."""
        y = self.y.tolist()
        ch = self.chain
        return (LegState(np.array(_full_angles(ch, y[0], y[1])), np.array(_full_angles(ch, y[2], y[3], total=0.0))),)

    @property
    def hip(self) -> tuple[np.ndarray, np.ndarray]:
        """Hip position (m) and velocity (m/s), world frame."""
        q, qd = self.y[0:2], self.y[2:4]
        return self.foot + tip_position(self.chain, q), jacobian(self.chain, q) @ qd

    def observe(self, rows: np.ndarray | None = None, hip: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """What can be measured now: the leg's row (1 x OBSERVED) and the hip (layout HIP),
        written into `rows` and `hip` if given, else into arrays the next call reuses."""
        rows = self._observed if rows is None else rows
        hip = self._hip if hip is None else hip
        _observe(self.chain.packed, self._joints, self._M, self.y, self.foot[0], self.foot[1], rows[0], hip)
        return rows, hip

    def muscle_displacement(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint-side muscle displacements x_joint = M^T q (m) and their rates (m/s), one
        row of 9 (for the one leg)."""
        observed = self.observe()[0]
        return observed[:, X_JOINT:V_JOINT].copy(), observed[:, V_JOINT:KNEE].copy()

    def derivative(self, y: np.ndarray, forces: np.ndarray, force: np.ndarray) -> np.ndarray:
        """dy/dt of the leg state y (the layout of `self.y`) under muscle forces (N, shape
        (1, 9)) and an external hip force (N)."""
        out = np.empty(len(y))
        tau = _chain_torques(self._joints, self._M, np.asarray(forces, dtype=float).reshape(1, 9))
        _rates(self.chain.packed, tau, np.asarray(y, dtype=float), float(force[0]), float(force[1]), out)
        return out

    def step(self, forces: np.ndarray, h: float, external_force=(0.0, 0.0)) -> None:
        """Advance by h (s) under muscle forces (N, shape (1, 9), MUSCLES order) and an
        external force on the hip (N, world frame), both held over the step (RK4)."""
        self.y = _rk4(self.chain.packed, self._joints, self._M, np.asarray(forces, dtype=float), self.y,
                      float(external_force[0]), float(external_force[1]), h, self.substeps)
        self.time += h


# -- kernels ---------------------------------------------------------------------------------


@kernel
def _chain_torques(joints: np.ndarray, M: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """Torques tau = M f (N m) on the chain's two joints from the muscle forces (N, one row of 9)."""
    tau = np.zeros(2)
    for i in range(2):
        joint = joints[i]
        for m in range(9):
            tau[i] += M[joint, m] * forces[0, m]
    return tau


@kernel
def _rates(c: np.ndarray, tau: np.ndarray, y: np.ndarray, fx: float, fz: float, out: np.ndarray) -> None:
    """dy/dt into out for the chain's joint torques tau (N m) and the hip force (fx, fz) (N)."""
    ps = pose(c, y[0], y[1])
    qdd = _forward_dynamics(c, ps, (y[2], y[3]), (tau[0], tau[1]), (fx, fz), (0.0, 0.0))
    out[0], out[1], out[2], out[3] = y[2], y[3], qdd[0], qdd[1]


@kernel
def _rk4(c: np.ndarray, joints: np.ndarray, M: np.ndarray, forces: np.ndarray, y: np.ndarray,
         fx: float, fz: float, h: float, substeps: int) -> np.ndarray:
    """y after h (s) of classical Runge-Kutta in `substeps` equal steps, muscle forces (N,
    one row of 9) and hip force (fx, fz) (N) held."""
    tau = _chain_torques(joints, M, forces)
    n = len(y)
    k1, k2, k3, k4 = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    dt = h / substeps
    y = y.copy()
    for _ in range(substeps):
        _rates(c, tau, y, fx, fz, k1)
        _rates(c, tau, y + dt / 2 * k1, fx, fz, k2)
        _rates(c, tau, y + dt / 2 * k2, fx, fz, k3)
        _rates(c, tau, y + dt * k3, fx, fz, k4)
        y += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


@kernel
def _observe(c: np.ndarray, joints: np.ndarray, M: np.ndarray, y: np.ndarray, foot_x: float, foot_z: float,
             row: np.ndarray, hip: np.ndarray) -> None:
    """Fills `Simulator.observe`'s row (layout OBSERVED) and hip (layout HIP); joints = (the
    chain's two joints, the free one)."""
    ps = pose(c, y[0], y[1])
    tip = _tip(c, ps)
    j11, j12, j21, j22 = _jacobian(c, ps)
    hip[0], hip[1] = foot_x + tip[0], foot_z + tip[1]
    hip[2], hip[3] = j11 * y[2] + j12 * y[3], j21 * y[2] + j22 * y[3]
    a, b, ad, bd = y[0], y[1], y[2], y[3]
    j0, j1, free = joints[0], joints[1], joints[2]
    row[Q + j0], row[Q + j1], row[Q + free] = a, b, np.pi / 2 - (a + b)
    row[QD + j0], row[QD + j1], row[QD + free] = ad, bd, -(ad + bd)
    for m in range(9):
        row[X_JOINT + m] = _joint_side(M, row[Q:QD], m)
        row[V_JOINT + m] = _joint_side(M, row[QD:X_JOINT], m)
    la = c[A_LENGTH]
    row[KNEE], row[KNEE + 1] = foot_x + la * ps[0], foot_z + la * ps[1]
    row[ANKLE], row[ANKLE + 1] = foot_x, foot_z
