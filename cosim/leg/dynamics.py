"""Chain dynamics shared by both phases: tau = D qdd + C qd + g - J^T F, eqs. (7)-(13).

All quantities are in the chain's two joint angles (stance: (theta3, theta2), swing:
(theta1, theta2), see `kinematics`). Gravity comes from the world-frame potential
energy sum(m g z_com); a base that accelerates without rotating (the hip carrying a
swing leg) enters as the effective gravity vector (0, -g) - a_base. F (N) is an
external force on the chain tip (the hip in stance) in the world frame.

The terms are compiled float kernels of the packed chain (`kinematics.Chain.packed`) on a
`kinematics.pose`, which the controller and simulator call on every step; the numpy
functions wrap them.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel
from .kinematics import (
    A_COM, A_INERTIA, A_LENGTH, A_MASS, B_COM, B_INERTIA, B_MASS, GRAVITY, S0, S1,
    Chain, Pose, _jacobian, pose, solve2,
)

Vec2 = tuple[float, float]


@kernel
def _mass(c: np.ndarray, ps: Pose) -> tuple[float, float, float]:
    """Inertia matrix D (kg m^2) as (D11, D12, D22), eq. (8) in stance."""
    k = c[B_MASS] * c[A_LENGTH] * c[B_COM] * ps[4]
    d22 = c[B_MASS] * c[B_COM] ** 2 + c[B_INERTIA]
    d12 = d22 + k
    d11 = c[A_MASS] * c[A_COM] ** 2 + c[A_INERTIA] + c[B_MASS] * c[A_LENGTH] ** 2 + d22 + 2 * k
    s0, s1 = c[S0], c[S1]
    return s0 * s0 * d11, s0 * s1 * d12, s1 * s1 * d22


@kernel
def _coriolis(c: np.ndarray, ps: Pose, ad: float, bd: float) -> tuple[float, float, float, float]:
    """Coriolis/centrifugal matrix C (kg m^2/s) as (C11, C12, C21, C22), eq. (9) in stance."""
    s0, s1 = c[S0], c[S1]
    wa, wb = s0 * ad, s1 * bd
    h = -c[B_MASS] * c[A_LENGTH] * c[B_COM] * ps[5]
    return s0 * s0 * h * wb, s0 * s1 * h * (wa + wb), -s1 * s0 * h * wa, 0.0


@kernel
def _gravity(c: np.ndarray, ps: Pose, base_acceleration: Vec2) -> Vec2:
    """g(q) = dV/dq (N m), eq. (10) in stance; V = -sum m g_eff . p_com."""
    ca, sa, cab, sab = ps[0], ps[1], ps[2], ps[3]
    gx, gz = -base_acceleration[0], -c[GRAVITY] - base_acceleration[1]
    gb = -c[B_MASS] * c[B_COM] * (-gx * sab + gz * cab)
    ga = -(c[A_MASS] * c[A_COM] + c[B_MASS] * c[A_LENGTH]) * (-gx * sa + gz * ca) + gb
    return c[S0] * ga, c[S1] * gb


@kernel
def _bias(c: np.ndarray, ps: Pose, qd: Vec2, force: Vec2, base_acceleration: Vec2) -> Vec2:
    """C qd + g - J^T F (N m): the joint torque at zero acceleration, eqs. (11)-(13)."""
    c11, c12, c21, c22 = _coriolis(c, ps, qd[0], qd[1])
    g1, g2 = _gravity(c, ps, base_acceleration)
    j11, j12, j21, j22 = _jacobian(c, ps)
    fx, fz = force
    return (
        c11 * qd[0] + c12 * qd[1] + g1 - (j11 * fx + j21 * fz),
        c21 * qd[0] + c22 * qd[1] + g2 - (j12 * fx + j22 * fz),
    )


@kernel
def _inverse_dynamics(c: np.ndarray, ps: Pose, qd: Vec2, qdd: Vec2, force: Vec2, base_acceleration: Vec2) -> Vec2:
    """Joint torques (N m) D qdd + C qd + g - J^T F at pose ps."""
    d11, d12, d22 = _mass(c, ps)
    b1, b2 = _bias(c, ps, qd, force, base_acceleration)
    return d11 * qdd[0] + d12 * qdd[1] + b1, d12 * qdd[0] + d22 * qdd[1] + b2


@kernel
def _forward_dynamics(c: np.ndarray, ps: Pose, qd: Vec2, tau: Vec2, force: Vec2, base_acceleration: Vec2) -> Vec2:
    """Joint accelerations (rad/s^2) D^-1 (tau - C qd - g + J^T F) at pose ps."""
    d11, d12, d22 = _mass(c, ps)
    b1, b2 = _bias(c, ps, qd, force, base_acceleration)
    return solve2((d11, d12, d12, d22), tau[0] - b1, tau[1] - b2)


def _vec(x) -> Vec2:
    return (float(x[0]), float(x[1]))


def mass_matrix(ch: Chain, q2: np.ndarray) -> np.ndarray:
    """Inertia matrix D (kg m^2), eq. (8) in stance."""
    d11, d12, d22 = _mass(ch.packed, pose(ch.packed, *_vec(q2)))
    return np.array([[d11, d12], [d12, d22]])


def coriolis_matrix(ch: Chain, q2: np.ndarray, qd2: np.ndarray) -> np.ndarray:
    """Coriolis/centrifugal matrix C (kg m^2/s) from the Christoffel symbols of D, eq. (9)
    in stance; dD/dt - 2C is skew-symmetric."""
    return np.array(_coriolis(ch.packed, pose(ch.packed, *_vec(q2)), *_vec(qd2))).reshape(2, 2)


def gravity_torque(ch: Chain, q2: np.ndarray, base_acceleration=(0.0, 0.0)) -> np.ndarray:
    """g(q) = dV/dq (N m), eq. (10) in stance; V = -sum m g_eff . p_com."""
    return np.array(_gravity(ch.packed, pose(ch.packed, *_vec(q2)), _vec(base_acceleration)))


def inverse_dynamics(
    ch: Chain, q2, qd2, qdd2, force=(0.0, 0.0), base_acceleration=(0.0, 0.0)
) -> np.ndarray:
    """Joint torques (N m) producing qdd2 under tip force F: D qdd + C qd + g - J^T F,
    eqs. (11)-(13)."""
    ps = pose(ch.packed, *_vec(q2))
    return np.array(_inverse_dynamics(ch.packed, ps, _vec(qd2), _vec(qdd2), _vec(force), _vec(base_acceleration)))


def forward_dynamics(
    ch: Chain, q2, qd2, tau2, force=(0.0, 0.0), base_acceleration=(0.0, 0.0)
) -> np.ndarray:
    """Joint accelerations (rad/s^2) under joint torques tau2 (N m) and tip force F (N)."""
    ps = pose(ch.packed, *_vec(q2))
    return np.array(_forward_dynamics(ch.packed, ps, _vec(qd2), _vec(tau2), _vec(force), _vec(base_acceleration)))


def mechanical_energy(ch: Chain, q2, qd2) -> float:
    """Kinetic plus potential energy (J) of the chain on a fixed base at z = 0."""
    A, B = ch.proximal, ch.distal
    qa, qb = ch.chain_angles(q2)
    z_a = A.com * np.sin(qa)
    z_b = A.length * np.sin(qa) + B.com * np.sin(qa + qb)
    kinetic = 0.5 * qd2 @ mass_matrix(ch, q2) @ qd2
    return float(kinetic + ch.gravity * (A.mass * z_a + B.mass * z_b))


def base_reaction(ch: Chain, q2, qd2, qdd2, force=(0.0, 0.0)) -> np.ndarray:
    """Force (N, world frame) the fixed base exerts on the chain (stance: the ground on the leg
    through the pinned ankle): Newton's law for the whole chain, sum m_i a_i = R + m g + F,
    so R = sum m_i a_i - m g - F, with a_i the centre-of-mass accelerations of the links at
    angles q2, rates qd2 and accelerations qdd2 (from the forward dynamics), g = (0, -g) and F
    the external tip force (N)."""
    A, B = ch.proximal, ch.distal
    qa, qb = ch.chain_angles(np.asarray(q2, dtype=float))
    wa, wb = np.asarray(ch.signs) * np.asarray(qd2, dtype=float)
    aa, ab = np.asarray(ch.signs) * np.asarray(qdd2, dtype=float)

    def rotating(radius: float, angle: float, rate: float, acceleration: float) -> np.ndarray:
        """Acceleration (m/s^2) of a point at `radius` along a line turning at `angle`."""
        c, s = np.cos(angle), np.sin(angle)
        return radius * np.array([-s * acceleration - c * rate ** 2, c * acceleration - s * rate ** 2])

    link_a = rotating(A.length, qa, wa, aa)
    momentum_rate = A.mass * rotating(A.com, qa, wa, aa) + B.mass * (link_a + rotating(B.com, qa + qb, wa + wb, aa + ab))
    weight = np.array([0.0, -(A.mass + B.mass) * ch.gravity])
    return momentum_rate - weight - np.asarray(force, dtype=float)
