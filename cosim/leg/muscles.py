"""Muscle geometry (eqs. 1, 3, 4) and the static force -> motor position relation.

Muscles are ordered MUSCLES; muscle torques T = (T1..T5), eq. (1):
T_i = (e_i - f_i) r for the pairs i = 1..4, T5 = e5 r. Joint torques over
(hip, knee, ankle) are tau = TORQUE_MAP @ T, so tau = moment_arms(r) @ f.
Sign convention: the joint-side cable displacement is x_joint = M^T q; a muscle's
stretch is x_motor - x_joint, so a muscle whose torque turns a joint positively
slackens when the joint turns that way, and sum(f * xdot_joint) = tau . qdot.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .jit import kernel
from .layout import Field, Layout
from .params import JOINT_NAMES

MUSCLES = ("e1", "f1", "e2", "f2", "e3", "f3", "e4", "f4", "e5")

# Rows hip, knee, ankle; columns T1..T5 (eqs. 3 and 4 merged over the shared knee).
TORQUE_MAP = np.array(
    [
        [1, 0, 1, 0, 0],
        [0, 1, 1, 0, 1],
        [0, 0, 0, 1, 1],
    ],
    dtype=float,
)


def pair_matrix(r: float) -> np.ndarray:
    """5x9 map from muscle forces (N) to muscle torques T (N m), eq. (1)."""
    E = np.zeros((5, 9))
    for i in range(4):
        E[i, 2 * i], E[i, 2 * i + 1] = r, -r
    E[4, 8] = r
    return E


def moment_arms(r: float) -> np.ndarray:
    """Signed 3x9 moment-arm matrix M (m): tau = M @ f, x_joint = M.T @ q."""
    return TORQUE_MAP @ pair_matrix(r)


TORQUES = Layout([Field(f"tau_{j}_muscles", "N.m", description="joint torque of the muscle forces")
                  for j in JOINT_NAMES])
"""Layout of the joint torques tau = M f of a leg's muscle forces, over (hip, knee, ankle)."""


def force_inputs(muscles: tuple[str, ...]) -> Layout:
    """Layout of the forces (N) of a leg's `muscles` (in MUSCLES order), on the joint side."""
    return Layout([Field("f", "N", labels=muscles, description="muscle force on the joint side")])


@kernel
def _joint_side(M: np.ndarray, q: np.ndarray, m: int) -> float:
    """Row m of M^T q: muscle m's joint-side displacement (m) or rate (m/s) at joint angles
    (rad) or rates (rad/s) q. The one sum both the controller's references and the
    simulator's observation use, so a muscle asked for zero force gets exactly zero
    stretch at the muscle FMU."""
    return M[0, m] * q[0] + M[1, m] * q[1] + M[2, m] * q[2]


def forces_from_torques(T: np.ndarray, r: float, pretension: np.ndarray) -> np.ndarray:
    """Muscle forces (N) realising muscle torques T (N m): each pair's slack side carries
    its pretension (N, 4 pairs), the other side pretension + |T|/r; e5 = T5 / r."""
    out = np.zeros(9)
    _forces(np.asarray(T, dtype=float), r, np.asarray(pretension, dtype=float), out)
    return out


@kernel
def _forces(T: np.ndarray, r: float, pretension: np.ndarray, out: np.ndarray) -> None:
    """Kernel of `forces_from_torques`: the 9 forces (MUSCLES order) into out."""
    for i in range(4):
        p = pretension[i]
        if T[i] > 0:
            out[2 * i], out[2 * i + 1] = p + T[i] / r, p
        else:
            out[2 * i], out[2 * i + 1] = p, p - T[i] / r
    out[8] = T[4] / r


@dataclass(frozen=True)
class MuscleParameters:
    """Static muscle model of the FMU: motor cable -> spring K (N/m) with progressive
    cubic term K3 (N/m^3) -> mass -> tendon K_tendon (N/m) -> joint side. Pull-only.
    rest_length (m): the muscle's own length; a spring stretch beyond it is reported."""

    K: float = 3000.0
    K3: float = 0.0
    K_tendon: float = 1e5
    rest_length: float = 0.1
    packed: np.ndarray = field(init=False, repr=False, compare=False)
    """The parameters for the kernels (layout `LAW`)."""

    def __post_init__(self) -> None:
        if not (self.K > 0 and self.K3 >= 0 and self.K_tendon > 0 and self.rest_length > 0):
            raise ValueError(f"invalid MuscleParameters {self}")
        object.__setattr__(self, "packed", LAW.pack(self))


LAW = Layout([Field("K", "N/m"), Field("K3", "N/m^3"), Field("K_tendon", "N/m"), Field("rest_length", "m")])
"""Layout of `MuscleParameters.packed`."""
K, K3, K_TENDON, REST_LENGTH = (LAW.offset(n) for n in LAW.names)


@kernel
def _spring_stretch(force: float, mp: np.ndarray) -> float:
    """Spring stretch s >= 0 (m) with K s + K3 s^3 = max(f, 0) (N). Newton from f/K,
    which lies above the root of this convex function, so it decreases monotonically
    (and f/K is the root itself when K3 = 0)."""
    f = max(force, 0.0)
    s = f / mp[K]
    if mp[K3] == 0.0:
        return s
    for _ in range(50):
        step = (mp[K] * s + mp[K3] * s**3 - f) / (mp[K] + 3 * mp[K3] * s**2)
        s -= step
        if abs(step) <= 1e-15 + 1e-13 * s:
            break
    return s


@kernel
def _static(force: float, mp: np.ndarray) -> tuple[float, float, float]:
    """(spring stretch s (m), total stretch s + f / K_tendon (m), compliance
    d total / df (m/N)) at force f (N); a push (f < 0) is slack: (0, 0, 0)."""
    s = _spring_stretch(force, mp)
    if force < 0:
        return s, s, 0.0
    return s, s + force / mp[K_TENDON], 1.0 / (mp[K] + 3 * mp[K3] * s**2) + 1.0 / mp[K_TENDON]


def _map(force, mp: MuscleParameters, which: int) -> np.ndarray:
    f = np.asarray(force, dtype=float)
    return np.array([_static(x, mp.packed)[which] for x in f.ravel().tolist()]).reshape(f.shape)


def spring_stretch(force: np.ndarray, mp: MuscleParameters) -> np.ndarray:
    """Spring stretch s >= 0 (m) with K s + K3 s^3 = max(f, 0) (N), elementwise."""
    return _map(force, mp, 0)


def total_stretch(force: np.ndarray, mp: MuscleParameters) -> np.ndarray:
    """Static cable stretch x_motor - x_joint (m) at force f (N): s(f) + f / K_tendon."""
    return _map(force, mp, 1)


def stretch_compliance(force: np.ndarray, mp: MuscleParameters) -> np.ndarray:
    """d total_stretch / df (m/N): 1 / (K + 3 K3 s^2) + 1 / K_tendon (0 where f < 0)."""
    return _map(force, mp, 2)


def motor_reference(
    force: np.ndarray,
    force_rate: np.ndarray,
    x_joint: np.ndarray,
    xd_joint: np.ndarray,
    mp: MuscleParameters,
) -> tuple[np.ndarray, np.ndarray]:
    """Motor cable position (m) and velocity (m/s) references for muscle force references
    f (N) with rate fdot (N/s): x_motor = x_joint + total_stretch(f),
    xdot_motor = xdot_joint + total_stretch'(f) fdot. A push (f < 0) can at best be slack."""
    x = np.asarray(x_joint) + total_stretch(force, mp)
    xd = np.asarray(xd_joint) + stretch_compliance(force, mp) * np.asarray(force_rate)
    return x, xd
