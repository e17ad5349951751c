"""Chain dynamics shared by both phases: tau = D qdd + C qd + g - J^T F, eqs. (7)-(13).

All quantities are in the chain's two joint angles (stance: (theta3, theta2), swing:
(theta1, theta2), see `kinematics`). Gravity comes from the world-frame potential
energy sum(m g z_com); a base that accelerates without rotating (the hip carrying a
swing leg) enters as the effective gravity vector (0, -g) - a_base. F (N) is an
external force on the chain tip (the hip in stance) in the world frame.
"""

from __future__ import annotations

import numpy as np

from .kinematics import Chain, _w, jacobian


def _s(ch: Chain) -> np.ndarray:
    return np.asarray(ch.signs)


def mass_matrix(ch: Chain, q2: np.ndarray) -> np.ndarray:
    """Inertia matrix D (kg m^2), eq. (8) in stance."""
    A, B = ch.proximal, ch.distal
    _, qb = ch.chain_angles(q2)
    k = B.mass * A.length * B.com * np.cos(qb)
    d22 = B.mass * B.com**2 + B.inertia
    d12 = d22 + k
    d11 = A.mass * A.com**2 + A.inertia + B.mass * A.length**2 + d22 + 2 * k
    s = _s(ch)
    return np.outer(s, s) * np.array([[d11, d12], [d12, d22]])


def coriolis_matrix(ch: Chain, q2: np.ndarray, qd2: np.ndarray) -> np.ndarray:
    """Coriolis/centrifugal matrix C (kg m^2/s) from the Christoffel symbols of D, eq. (9)
    in stance; dD/dt - 2C is skew-symmetric."""
    _, qb = ch.chain_angles(q2)
    wa, wb = _s(ch) * qd2
    h = -ch.distal.mass * ch.proximal.length * ch.distal.com * np.sin(qb)
    s = _s(ch)
    return np.outer(s, s) * np.array([[h * wb, h * (wa + wb)], [-h * wa, 0.0]])


def gravity_torque(ch: Chain, q2: np.ndarray, base_acceleration=(0.0, 0.0)) -> np.ndarray:
    """g(q) = dV/dq (N m), eq. (10) in stance; V = -sum m g_eff . p_com."""
    A, B = ch.proximal, ch.distal
    qa, qb = ch.chain_angles(q2)
    g_eff = np.array([0.0, -ch.gravity]) - np.asarray(base_acceleration, dtype=float)
    gb = -B.mass * B.com * g_eff @ _w(qa + qb)
    ga = -(A.mass * A.com + B.mass * A.length) * g_eff @ _w(qa) + gb
    return _s(ch) * np.array([ga, gb])


def inverse_dynamics(
    ch: Chain, q2, qd2, qdd2, force=(0.0, 0.0), base_acceleration=(0.0, 0.0)
) -> np.ndarray:
    """Joint torques (N m) producing qdd2 under tip force F: D qdd + C qd + g - J^T F,
    eqs. (11)-(13)."""
    return (
        mass_matrix(ch, q2) @ qdd2
        + coriolis_matrix(ch, q2, qd2) @ qd2
        + gravity_torque(ch, q2, base_acceleration)
        - jacobian(ch, q2).T @ np.asarray(force, dtype=float)
    )


def forward_dynamics(
    ch: Chain, q2, qd2, tau2, force=(0.0, 0.0), base_acceleration=(0.0, 0.0)
) -> np.ndarray:
    """Joint accelerations (rad/s^2) under joint torques tau2 (N m) and tip force F (N)."""
    rhs = (
        np.asarray(tau2, dtype=float)
        + jacobian(ch, q2).T @ np.asarray(force, dtype=float)
        - coriolis_matrix(ch, q2, qd2) @ qd2
        - gravity_torque(ch, q2, base_acceleration)
    )
    return np.linalg.solve(mass_matrix(ch, q2), rhs)


def mechanical_energy(ch: Chain, q2, qd2) -> float:
    """Kinetic plus potential energy (J) of the chain on a fixed base at z = 0."""
    A, B = ch.proximal, ch.distal
    qa, qb = ch.chain_angles(q2)
    z_a = A.com * np.sin(qa)
    z_b = A.length * np.sin(qa) + B.com * np.sin(qa + qb)
    kinetic = 0.5 * qd2 @ mass_matrix(ch, q2) @ qd2
    return float(kinetic + ch.gravity * (A.mass * z_a + B.mass * z_b))

