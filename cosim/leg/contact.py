"""Force laws of the biped's compliant ground contact and joint end stops, with their
derivatives for the linearly implicit integration (`biped_simulator`).

Ground plane z = 0. Each contact point (heel, toe of each foot) at height z (m) moving at
(v_x, v_z) (m/s) feels, with penetration d = -z and its rate d' = -v_z (see
`biped.ContactParameters` for the values and sources):
  normal   F_z = max(0, k d^n (1 + c d')) for d > 0, else 0 (a foot never pulls),
  friction F_x = -mu F_z v_x / sqrt(v_x^2 + v_s^2) (regularised Coulomb, |F_x| < mu F_z).
A joint beyond its range (`biped.JointLimits`) feels tau = -k_s (q - q_limit) - b_s qd,
clipped to push back only.
"""

from __future__ import annotations

import math

import numpy as np

from .biped import FRAME_SIZE, PARAMETERS, BipedParameters, CONTACT_POINTS, N_DOF, _frames, _point
from .jit import kernel

K_CONTACT = PARAMETERS.offset("contact_stiffness")
N_CONTACT = PARAMETERS.offset("contact_exponent")
C_CONTACT = PARAMETERS.offset("contact_dissipation")
MU = PARAMETERS.offset("friction")
V_SLIP = PARAMETERS.offset("slip_speed")
Q_MIN, Q_MAX = PARAMETERS.offset("limit_min"), PARAMETERS.offset("limit_max")
K_LIMIT, B_LIMIT = PARAMETERS.offset("limit_stiffness"), PARAMETERS.offset("limit_damping")

ContactForce = tuple[float, float, float, float, float, float, float]


@kernel
def _contact_force(p: np.ndarray, z: float, vx: float, vz: float) -> ContactForce:
    """Ground force on a point at height z (m), velocity (vx, vz) (m/s):
    (F_x, F_z, dF_x/dz, dF_x/dv_x, dF_x/dv_z, dF_z/dz, dF_z/dv_z) in N, N/m, N s/m."""
    d = -z
    if d <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    k, n, c = p[K_CONTACT], p[N_CONTACT], p[C_CONTACT]
    spring = k * d ** n
    damping = 1.0 + c * (-vz)
    fz = spring * damping
    if fz <= 0.0:  # the damping term would pull: no force
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    dfz_dz = -n * k * d ** (n - 1.0) * damping
    dfz_dvz = -spring * c
    mu, vs = p[MU], p[V_SLIP]
    root = math.sqrt(vx * vx + vs * vs)
    slip = vx / root
    fx = -mu * fz * slip
    return fx, fz, -mu * slip * dfz_dz, -mu * fz * vs * vs / root ** 3, -mu * slip * dfz_dvz, dfz_dz, dfz_dvz


@kernel
def _limit_torque(p: np.ndarray, joint: int, q: float, qd: float) -> tuple[float, float, float]:
    """End-stop torque (N m) on joint `joint` (index into `biped.JOINTS`) at angle q
    (rad), rate qd (rad/s), and its derivatives d/dq (N m/rad), d/dqd (N m s/rad)."""
    k, b = p[K_LIMIT], p[B_LIMIT]
    hi, lo = p[Q_MAX + joint], p[Q_MIN + joint]
    if q > hi:
        tau = -k * (q - hi) - b * qd
        if tau < 0.0:
            return tau, -k, -b
    elif q < lo:
        tau = k * (lo - q) - b * qd
        if tau > 0.0:
            return tau, -k, -b
    return 0.0, 0.0, 0.0


@kernel
def _stored_energy(p: np.ndarray, frame: np.ndarray, q: np.ndarray) -> float:
    """Elastic energy (J) in the ground contacts, k d^(n+1) / (n+1), and the end stops,
    k_s e^2 / 2 (e the angle beyond the limit)."""
    k, n = p[K_CONTACT], p[N_CONTACT]
    out = 0.0
    for point in CONTACT_POINTS:
        d = -_point(p, frame, point)[1]
        if d > 0.0:
            out += k * d ** (n + 1.0) / (n + 1.0)
    for j in range(6):
        e = max(q[3 + j] - p[Q_MAX + j], p[Q_MIN + j] - q[3 + j], 0.0)
        out += 0.5 * p[K_LIMIT] * e * e
    return out


def contact_force(p: BipedParameters, z: float, vx: float, vz: float) -> np.ndarray:
    """Ground force (F_x, F_z) (N) on a contact point at height z (m), velocity (vx, vz) (m/s)."""
    return np.array(_contact_force(p.packed, float(z), float(vx), float(vz))[:2])


def limit_torque(p: BipedParameters, joint: int, q: float, qd: float) -> float:
    """End-stop torque (N m) on joint index `joint` (`biped.JOINTS`) at q (rad), qd (rad/s)."""
    return _limit_torque(p.packed, int(joint), float(q), float(qd))[0]


def stored_energy(p: BipedParameters, q) -> float:
    """Elastic energy (J) stored in the ground contacts and the end stops at q."""
    q = np.ascontiguousarray(q, dtype=float)
    frame, s = np.empty((N_DOF, FRAME_SIZE)), np.empty((N_DOF, 3))
    _frames(p.packed, q, frame, s)
    return float(_stored_energy(p.packed, frame, q))
