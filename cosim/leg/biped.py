"""The planar biped: trunk, and per leg thigh, shank and foot; 9 degrees of freedom.

Conventions (world x forward, z up, gravity -z; absolute angles counter-clockwise from +x):
- q = (x, z, pitch, hip_L, knee_L, ankle_L, hip_R, knee_R, ankle_R) (m, m, rad...), qd
  likewise. (x, z) is the hip joint (world), pitch the trunk's angle from upright (> 0:
  leaning forward). Leg 0 = left, 1 = right, both in one sagittal plane.
- Joint angles mean what they mean for the paper's leg (`cosim.leg` docstring): hip > 0 =
  extension (thigh against the trunk), knee > 0 = flexion (thigh against the shank: the
  thigh's knee->hip direction has the shank's absolute angle + knee), ankle = shank
  absolute angle - foot absolute angle (the paper's theta3 for a flat foot). So every
  joint turns its child body clockwise, and the foot's absolute angle is
  pi/2 - pitch - hip - knee - ankle (0 = flat): hip + knee + ankle = pi/2 is "trunk
  upright and foot flat", the controller's aim, not a constraint.
- Joint torques tau = (hip_L, knee_L, ankle_L, hip_R, knee_R, ankle_R) (N m) act between
  the two bodies of their joint, positive increasing the angle; generalised force S^T tau,
  S = [0_{6x3} I_6]. Point forces F (N, world) enter as J^T F:
  M(q) qdd + h(q, qd) = S^T tau + sum_i J_i(q)^T F_i,  h = C qd + g.

The equations come from the body tree, not from hand-joined chains: bodies 0 and 1 are
massless slides (x, then z), body 2 the trunk (hinge `pitch` at the hip), then thigh,
shank, foot per leg (`PARENT`). Everything is in world coordinates about the world origin
(planar spatial vectors (omega, v_x, v_z) and forces (n, f_x, f_z), Featherstone's
"Rigid Body Dynamics Algorithms", 2008, in the plane): M by the composite rigid body
algorithm, h by recursive Newton-Euler with qdd = 0 and gravity as an upward acceleration
of the base. The float kernels take the packed parameters `BipedParameters.packed`
(layout `PARAMETERS`); the numpy functions below wrap them.

Parameter values are decided for a robot of the paper's leg (0.4 m, 2 kg links) by
scaling the planar gait model gait2d (van den Bogert et al., "Implicit methods for
efficient musculoskeletal simulation and optimal control", Procedia IUTAM 2, 2011; 9
degrees of freedom, heel and toe contact points), see README "The biped".
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .jit import kernel
from .layout import Field, Layout
from .params import JOINT_NAMES, LegParameters

LEGS = ("L", "R")
JOINTS = tuple(f"{j}_{leg}" for leg in LEGS for j in JOINT_NAMES)
"""Joint names in the order of tau and of q[3:]."""
COORDINATES = ("x", "z", "pitch", *JOINTS)
"""Generalised coordinates q (m, m, rad, then the joints, rad)."""
N_DOF = 9
FRAME_SIZE = 5
"""Columns of a body frame row: x, z (m), absolute angle (rad), its cosine and sine."""

BODIES = ("slide_x", "slide_z", "trunk", "thigh_L", "shank_L", "foot_L", "thigh_R", "shank_R", "foot_R")
"""Body i is moved by coordinate i relative to its parent PARENT[i] (-1 = the world)."""
PARENT = np.array([-1, 0, 1, 2, 3, 4, 2, 6, 7], dtype=np.int64)
SLIDE_X, SLIDE_Z, HINGE = 0, 1, 2
JOINT_TYPE = np.array([SLIDE_X, SLIDE_Z] + [HINGE] * 7, dtype=np.int64)
"""A slide moves its body along its parent's x (z) axis; a hinge turns it clockwise
(absolute angle of the child = parent's - coordinate + `joint_offset`)."""

POINTS = ("hip", "trunk_com", "trunk_top") + tuple(
    f"{name}_{leg}" for leg in LEGS for name in ("thigh_com", "knee", "shank_com", "ankle", "foot_com", "heel", "toe"))
"""Named points of the bodies (`points`, `point_jacobian`)."""
POINT_INDEX = {name: i for i, name in enumerate(POINTS)}
POINT_BODY = np.array([2, 2, 2] + [b for leg in (3, 6) for b in (leg, leg, leg + 1, leg + 1, leg + 2, leg + 2, leg + 2)],
                      dtype=np.int64)
CONTACT_POINTS = np.array([POINT_INDEX[n] for n in ("heel_L", "toe_L", "heel_R", "toe_R")], dtype=np.int64)
"""The points that touch the ground (heel, toe of the left, then the right foot)."""

PARAMETERS = Layout([
    Field("gravity", "m/s^2", description="magnitude of gravity, along -z"),
    Field("body_mass", "kg", labels=BODIES),
    Field("body_com_x", "m", labels=BODIES, description="centre of mass in the body frame"),
    Field("body_com_z", "m", labels=BODIES),
    Field("body_inertia", "kg m^2", labels=BODIES, description="about the centre of mass"),
    Field("joint_x", "m", labels=BODIES, description="joint position in the parent's frame"),
    Field("joint_z", "m", labels=BODIES),
    Field("joint_offset", "rad", labels=BODIES, description="child angle - parent angle at coordinate 0"),
    Field("point_x", "m", labels=POINTS, description="named point in its body's frame"),
    Field("point_z", "m", labels=POINTS),
    Field("contact_stiffness", "N/m^n"),
    Field("contact_exponent", "1"),
    Field("contact_dissipation", "s/m"),
    Field("friction", "1"),
    Field("slip_speed", "m/s"),
    Field("limit_min", "rad", labels=JOINTS),
    Field("limit_max", "rad", labels=JOINTS),
    Field("limit_stiffness", "N m/rad"),
    Field("limit_damping", "N m s/rad"),
])
"""Layout of `BipedParameters.packed`: the body tree and the force laws, SI units.

Body frames: trunk x axis from the hip up the trunk; thigh x axis hip -> knee; shank x
axis knee -> ankle; foot x axis along the sole, forward (z up from the sole when flat),
origin at the ankle."""
GRAVITY = PARAMETERS.offset("gravity")
MASS = PARAMETERS.offset("body_mass")
COM_X, COM_Z = PARAMETERS.offset("body_com_x"), PARAMETERS.offset("body_com_z")
INERTIA = PARAMETERS.offset("body_inertia")
JOINT_X, JOINT_Z = PARAMETERS.offset("joint_x"), PARAMETERS.offset("joint_z")
JOINT_OFFSET = PARAMETERS.offset("joint_offset")
POINT_X, POINT_Z = PARAMETERS.offset("point_x"), PARAMETERS.offset("point_z")


def _positive(cls: str, name: str, value: float) -> None:
    if not value > 0:
        raise ValueError(f"{cls}.{name} must be > 0, got {value}")


def _non_negative(cls: str, name: str, value: float) -> None:
    if not value >= 0:
        raise ValueError(f"{cls}.{name} must be >= 0, got {value}")


@dataclass(frozen=True)
class ContactParameters:
    """Ground contact of each heel and toe point, ground plane z = 0.

    Normal force (Hunt and Crossley, J. Appl. Mech. 42, 1975; OpenSim's
    HuntCrossleyForce): F_n = max(0, k d^n (1 + c d')), d = -z the penetration (m).
    stiffness k (N/m^n): 1.5e6 puts a 17 kg biped standing on both feet (41.7 N per point)
    0.92 mm deep, on one foot 1.46 mm. exponent n (1): 1.5, Hertz's sphere-on-plane.
    dissipation c (s/m): 1.0, OpenSim's and gait2d's order (restitution about 1 - 2/3 c v
    at impact speed v). Friction: regularised Coulomb F_t = -mu F_n v / sqrt(v^2 + v_s^2)
    at slip speed v (m/s): friction mu (1) 0.8 (rubber sole on floor), slip_speed v_s
    (m/s), the speed at which 71 % of mu F_n is reached; a tangential load r mu F_n (r < 1)
    creeps at v_s r / sqrt(1 - r^2).
    """

    stiffness: float = 1.5e6
    exponent: float = 1.5
    dissipation: float = 1.0
    friction: float = 0.8
    slip_speed: float = 0.01

    def __post_init__(self) -> None:
        for name in ("stiffness", "exponent", "slip_speed"):
            _positive("ContactParameters", name, getattr(self, name))
        for name in ("dissipation", "friction"):
            _non_negative("ContactParameters", name, getattr(self, name))
        if self.exponent < 1:
            raise ValueError(f"ContactParameters.exponent must be >= 1 (force smooth at touchdown), got {self.exponent}")


@dataclass(frozen=True)
class JointLimits:
    """Range of motion per joint (rad), both legs alike, as stiff damped end stops.

    Beyond a limit the joint gets tau = -k (q - q_limit) - b qd, clipped so that the stop
    only pushes back (never holds the joint at the limit). Ranges: the normal ranges of
    motion of the human joints (American Academy of Orthopaedic Surgeons, "Joint Motion:
    Method of Measuring and Recording", 1965: hip flexion 120 deg / extension 30 deg, knee
    flexion 135 deg / extension 0 deg, ankle dorsiflexion 20 deg / plantar flexion 50 deg),
    in this model's angles: hip in [-120, 30] deg (> 0 extension), knee in [0, 135] deg (no
    hyperextension), ankle in [70, 140] deg (90 deg = shank perpendicular to the foot).
    stiffness (N m/rad) 1000: 17.5 N m per degree beyond the stop; damping (N m s/rad) 10.
    """

    hip: tuple[float, float] = (math.radians(-120.0), math.radians(30.0))
    knee: tuple[float, float] = (0.0, math.radians(135.0))
    ankle: tuple[float, float] = (math.radians(70.0), math.radians(140.0))
    stiffness: float = 1000.0
    damping: float = 10.0

    def __post_init__(self) -> None:
        for name in JOINT_NAMES:
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"JointLimits.{name} must be (min, max) with min < max, got {(lo, hi)}")
        _positive("JointLimits", "stiffness", self.stiffness)
        _non_negative("JointLimits", "damping", self.damping)

    @property
    def minimum(self) -> np.ndarray:
        """Lower limits (rad) in the order of `JOINTS`."""
        return np.array([self.hip[0], self.knee[0], self.ankle[0]] * 2)

    @property
    def maximum(self) -> np.ndarray:
        """Upper limits (rad) in the order of `JOINTS`."""
        return np.array([self.hip[1], self.knee[1], self.ankle[1]] * 2)


@dataclass(frozen=True)
class BipedParameters:
    """The biped, SI units (values and sources: README "The biped").

    leg: the paper's thigh and shank (m1, m2, l1, l2, centres of mass, inertias; uniform
    rods by default); its `body_mass` must be 0 (the trunk is a body of its own).
    trunk_mass (kg) 8, trunk_inertia (kg m^2, about its centre of mass) 0.11 (a 0.35 x 0.2
    m box), trunk_com (m) 0.14 above the hip along the trunk, trunk_height (m) 0.35: the
    trunk's top point, for the lowest-point check.
    foot_mass (kg) 0.5, foot_inertia (kg m^2) 8.7e-4 (a 0.14 x 0.035 m plate), foot_com (m)
    (forward, up) from the ankle in the foot frame; heel (m) 0.04 behind and toe (m) 0.10
    ahead of the ankle; ankle_height (m) 0.035 above the sole: the contact points sit at
    (-heel, -ankle_height) and (toe, -ankle_height) in the foot frame.
    """

    leg: LegParameters = LegParameters()
    trunk_mass: float = 8.0
    trunk_inertia: float = 0.11
    trunk_com: float = 0.14
    trunk_height: float = 0.35
    foot_mass: float = 0.5
    foot_inertia: float = 8.7e-4
    foot_com: tuple[float, float] = (0.03, -0.0175)
    heel: float = 0.04
    toe: float = 0.10
    ankle_height: float = 0.035
    contact: ContactParameters = ContactParameters()
    limits: JointLimits = JointLimits()
    packed: np.ndarray = field(init=False, repr=False, compare=False)
    """The biped for the kernels (layout `PARAMETERS`)."""

    def __post_init__(self) -> None:
        if self.leg.body_mass != 0:
            raise ValueError(f"BipedParameters.leg.body_mass must be 0 (the trunk carries the body), got {self.leg.body_mass}")
        for name in ("trunk_mass", "trunk_inertia", "trunk_height", "foot_mass", "foot_inertia", "toe", "ankle_height"):
            _positive("BipedParameters", name, getattr(self, name))
        _non_negative("BipedParameters", "heel", self.heel)
        if not 0 <= self.trunk_com <= self.trunk_height:
            raise ValueError(f"BipedParameters.trunk_com must lie in [0, trunk_height], got {self.trunk_com}")
        object.__setattr__(self, "packed", PARAMETERS.pack(self._tree()))

    @property
    def total_mass(self) -> float:
        """Mass of the whole biped (kg)."""
        return self.trunk_mass + 2 * (self.leg.m1 + self.leg.m2 + self.foot_mass)

    @property
    def foot_length(self) -> float:
        """Heel to toe (m)."""
        return self.heel + self.toe

    def _tree(self) -> dict[str, object]:
        """The values of `PARAMETERS` (body frames: see there)."""
        leg, c, lim = self.leg, self.contact, self.limits
        fx, fz = self.foot_com
        per_leg = lambda thigh, shank, foot: (thigh, shank, foot) * 2  # noqa: E731
        points = {"hip": (0.0, 0.0), "trunk_com": (self.trunk_com, 0.0), "trunk_top": (self.trunk_height, 0.0)}
        for s in LEGS:
            points |= {f"thigh_com_{s}": (leg.lc1, 0.0), f"knee_{s}": (leg.l1, 0.0),
                       f"shank_com_{s}": (leg.lc2, 0.0), f"ankle_{s}": (leg.l2, 0.0),
                       f"foot_com_{s}": (fx, fz), f"heel_{s}": (-self.heel, -self.ankle_height),
                       f"toe_{s}": (self.toe, -self.ankle_height)}
        return {
            "gravity": leg.gravity,
            "body_mass": (0.0, 0.0, self.trunk_mass, *per_leg(leg.m1, leg.m2, self.foot_mass)),
            "body_com_x": (0.0, 0.0, self.trunk_com, *per_leg(leg.lc1, leg.lc2, fx)),
            "body_com_z": (0.0, 0.0, 0.0, *per_leg(0.0, 0.0, fz)),
            "body_inertia": (0.0, 0.0, self.trunk_inertia, *per_leg(leg.I1, leg.I2, self.foot_inertia)),
            "joint_x": (0.0, 0.0, 0.0, *per_leg(0.0, leg.l1, leg.l2)),
            "joint_z": (0.0,) * 9,
            # trunk axis up at pitch 0; thigh hip->knee down; shank knee->ankle along the
            # thigh; foot turned back by pi (its x axis forward when hip+knee+ankle = pi/2)
            "joint_offset": (0.0, 0.0, np.pi / 2, *per_leg(-np.pi, 0.0, np.pi)),
            "point_x": [points[n][0] for n in POINTS],
            "point_z": [points[n][1] for n in POINTS],
            "contact_stiffness": c.stiffness, "contact_exponent": c.exponent,
            "contact_dissipation": c.dissipation, "friction": c.friction, "slip_speed": c.slip_speed,
            "limit_min": lim.minimum, "limit_max": lim.maximum,
            "limit_stiffness": lim.stiffness, "limit_damping": lim.damping,
        }


# -- float kernels ----------------------------------------------------------------------
# p = BipedParameters.packed. Frames: origin (m), absolute angle (rad) and its cosine and
# sine of every body, frame[i] = (x, z, angle, cos, sin) (FRAME_SIZE columns: the points,
# centres of mass and Jacobians read the cosine and sine instead of recomputing them).
# Motion subspaces s[i] = (omega, v_x, v_z) of coordinate i about the world origin. Spatial
# inertia about the origin of a body of mass m, centre c, inertia I_c:
# [[I_c + m |c|^2, -m c_z, m c_x], [-m c_z, m, 0], [m c_x, 0, m]].


@kernel
def _frames(p: np.ndarray, q: np.ndarray, frame: np.ndarray, s: np.ndarray) -> None:
    """Body frames (9 x FRAME_SIZE: x, z, angle, cos angle, sin angle) and motion subspaces
    (9 x 3) at q."""
    if frame.shape[1] != FRAME_SIZE:  # a kernel does not check its bounds: refuse the old 9 x 3
        raise ValueError("_frames: frame must have FRAME_SIZE (5) columns: x, z, angle, cos, sin")
    for i in range(N_DOF):
        j = PARENT[i]
        px, pz, pa, c, sn = (0.0, 0.0, 0.0, 1.0, 0.0) if j < 0 else (
            frame[j, 0], frame[j, 1], frame[j, 2], frame[j, 3], frame[j, 4])
        lx, lz = p[JOINT_X + i], p[JOINT_Z + i]
        kind = JOINT_TYPE[i]
        if kind == SLIDE_X:
            lx += q[i]
        elif kind == SLIDE_Z:
            lz += q[i]
        x, z = px + c * lx - sn * lz, pz + sn * lx + c * lz
        frame[i, 0], frame[i, 1] = x, z
        if kind == HINGE:
            frame[i, 2] = pa - q[i] + p[JOINT_OFFSET + i]
            s[i, 0], s[i, 1], s[i, 2] = -1.0, -z, x  # clockwise about (x, z)
        else:
            frame[i, 2] = pa + p[JOINT_OFFSET + i]
            s[i, 0] = 0.0
            s[i, 1], s[i, 2] = (c, sn) if kind == SLIDE_X else (-sn, c)
        frame[i, 3], frame[i, 4] = math.cos(frame[i, 2]), math.sin(frame[i, 2])


@kernel
def _local_to_world(frame: np.ndarray, body: int, lx: float, lz: float) -> tuple[float, float]:
    """World position (m) of the point (lx, lz) of `body`'s frame."""
    c, s = frame[body, 3], frame[body, 4]
    return frame[body, 0] + c * lx - s * lz, frame[body, 1] + s * lx + c * lz


@kernel
def _com(p: np.ndarray, frame: np.ndarray, i: int) -> tuple[float, float]:
    """World position (m) of body i's centre of mass."""
    return _local_to_world(frame, i, p[COM_X + i], p[COM_Z + i])


@kernel
def _inertia_times(p: np.ndarray, frame: np.ndarray, i: int, w: float, vx: float, vz: float) -> tuple[float, float, float]:
    """Spatial inertia of body i about the origin times the motion (w, vx, vz)."""
    m = p[MASS + i]
    cx, cz = _com(p, frame, i)
    return ((p[INERTIA + i] + m * (cx * cx + cz * cz)) * w - m * cz * vx + m * cx * vz,
            m * (vx - cz * w), m * (vz + cx * w))


@kernel
def _mass_matrix(p: np.ndarray, frame: np.ndarray, s: np.ndarray, M: np.ndarray) -> None:
    """M(q) (9 x 9) into M by the composite rigid body algorithm (world coordinates)."""
    # composite inertia per body as (I_O, m c_x, m c_z, m): sums of the subtree
    comp = np.zeros((N_DOF, 4))
    for i in range(N_DOF):
        m = p[MASS + i]
        cx, cz = _com(p, frame, i)
        comp[i, 0], comp[i, 1], comp[i, 2], comp[i, 3] = p[INERTIA + i] + m * (cx * cx + cz * cz), m * cx, m * cz, m
    M[:, :] = 0.0  # bodies on different branches do not couple
    for i in range(N_DOF - 1, 0, -1):
        for k in range(4):
            comp[PARENT[i], k] += comp[i, k]
    for i in range(N_DOF):
        io, mcx, mcz, m = comp[i, 0], comp[i, 1], comp[i, 2], comp[i, 3]
        w, vx, vz = s[i, 0], s[i, 1], s[i, 2]
        fn, fx, fz = io * w - mcz * vx + mcx * vz, m * vx - mcz * w, m * vz + mcx * w
        j = i
        while j >= 0:
            M[i, j] = M[j, i] = s[j, 0] * fn + s[j, 1] * fx + s[j, 2] * fz
            j = PARENT[j]


@kernel
def _motion_cross(w: float, vx: float, vz: float, b: tuple[float, float, float]) -> tuple[float, float, float]:
    """(w, vx, vz) x_motion b: the rate of a motion vector b carried by the velocity."""
    return 0.0, -w * b[2] + b[0] * vz, w * b[1] - b[0] * vx


@kernel
def _bias_forces(p: np.ndarray, frame: np.ndarray, s: np.ndarray, qd: np.ndarray, gravity: float,
                 acc: np.ndarray, h: np.ndarray) -> None:
    """h = C qd + g (9) into h by recursive Newton-Euler at qdd = 0, gravity (m/s^2) as an
    upward acceleration of the base; acc (9 x 3) receives the bodies' spatial
    accelerations at qdd = 0 (gravity included)."""
    vel = np.zeros((N_DOF, 3))
    force = np.zeros((N_DOF, 3))
    for i in range(N_DOF):
        j = PARENT[i]
        si = (s[i, 0], s[i, 1], s[i, 2])
        if j < 0:
            v0, v1, v2, a0, a1, a2 = 0.0, 0.0, 0.0, 0.0, 0.0, gravity
        else:
            v0, v1, v2, a0, a1, a2 = vel[j, 0], vel[j, 1], vel[j, 2], acc[j, 0], acc[j, 1], acc[j, 2]
        v0, v1, v2 = v0 + si[0] * qd[i], v1 + si[1] * qd[i], v2 + si[2] * qd[i]
        sd = _motion_cross(v0, v1, v2, si)
        a0, a1, a2 = a0 + sd[0] * qd[i], a1 + sd[1] * qd[i], a2 + sd[2] * qd[i]
        vel[i, 0], vel[i, 1], vel[i, 2] = v0, v1, v2
        acc[i, 0], acc[i, 1], acc[i, 2] = a0, a1, a2
        ia = _inertia_times(p, frame, i, a0, a1, a2)
        iv = _inertia_times(p, frame, i, v0, v1, v2)
        # f = I a + v x_force (I v), v x_force (n, fx, fz) = (vx fz - vz fx, -w fz, w fx)
        force[i, 0] = ia[0] + v1 * iv[2] - v2 * iv[1]
        force[i, 1] = ia[1] - v0 * iv[2]
        force[i, 2] = ia[2] + v0 * iv[1]
    for i in range(N_DOF - 1, -1, -1):
        h[i] = s[i, 0] * force[i, 0] + s[i, 1] * force[i, 1] + s[i, 2] * force[i, 2]
        j = PARENT[i]
        if j >= 0:
            for k in range(3):
                force[j, k] += force[i, k]


@kernel
def _point(p: np.ndarray, frame: np.ndarray, k: int) -> tuple[float, float]:
    """World position (m) of named point k (`POINTS`)."""
    return _local_to_world(frame, POINT_BODY[k], p[POINT_X + k], p[POINT_Z + k])


@kernel
def _point_jacobian(p: np.ndarray, frame: np.ndarray, s: np.ndarray, k: int, J: np.ndarray) -> None:
    """d position / d q (2 x 9, m per unit coordinate) of named point k into J."""
    x, z = _point(p, frame, k)
    J[:, :] = 0.0
    j = POINT_BODY[k]
    while j >= 0:
        J[0, j] = s[j, 1] - s[j, 0] * z
        J[1, j] = s[j, 2] + s[j, 0] * x
        j = PARENT[j]


@kernel
def _point_bias_acceleration(p: np.ndarray, frame: np.ndarray, s: np.ndarray, qd: np.ndarray,
                             k: int) -> tuple[float, float]:
    """Jdot qd (m/s^2) of named point k: its acceleration at qdd = 0 without gravity."""
    x, z = _point(p, frame, k)
    w, vx, vz, ax, az = 0.0, 0.0, 0.0, 0.0, 0.0  # body velocity and linear bias acceleration at the origin
    path = np.empty(N_DOF, dtype=np.int64)
    n = 0
    j = POINT_BODY[k]
    while j >= 0:
        path[n] = j
        n += 1
        j = PARENT[j]
    for m in range(n - 1, -1, -1):
        i = path[m]
        si = (s[i, 0], s[i, 1], s[i, 2])
        w, vx, vz = w + si[0] * qd[i], vx + si[1] * qd[i], vz + si[2] * qd[i]
        sd = _motion_cross(w, vx, vz, si)
        ax, az = ax + sd[1] * qd[i], az + sd[2] * qd[i]
    # classical acceleration of the point: a_O + alpha x r + w x v_r (alpha = 0 here)
    px, pz = vx - w * z, vz + w * x
    return ax - w * pz, az + w * px


@kernel
def _energy(p: np.ndarray, frame: np.ndarray, s: np.ndarray, qd: np.ndarray) -> tuple[float, float]:
    """Kinetic and gravitational potential energy (J; potential 0 at z = 0)."""
    kinetic, potential = 0.0, 0.0
    w, vx, vz = np.zeros(N_DOF), np.zeros(N_DOF), np.zeros(N_DOF)
    for i in range(N_DOF):
        j = PARENT[i]
        w[i] = s[i, 0] * qd[i] + (w[j] if j >= 0 else 0.0)
        vx[i] = s[i, 1] * qd[i] + (vx[j] if j >= 0 else 0.0)
        vz[i] = s[i, 2] * qd[i] + (vz[j] if j >= 0 else 0.0)
        iv = _inertia_times(p, frame, i, w[i], vx[i], vz[i])
        kinetic += 0.5 * (w[i] * iv[0] + vx[i] * iv[1] + vz[i] * iv[2])
        potential += p[MASS + i] * p[GRAVITY] * _com(p, frame, i)[1]
    return kinetic, potential


# -- numpy interface ------------------------------------------------------------------------


def _state(q) -> np.ndarray:
    q = np.ascontiguousarray(q, dtype=float)
    if q.shape != (N_DOF,):
        raise ValueError(f"expected {N_DOF} generalised coordinates {COORDINATES}, got shape {q.shape}")
    return q


def _kinematics(p: BipedParameters, q) -> tuple[np.ndarray, np.ndarray]:
    frame, s = np.empty((N_DOF, FRAME_SIZE)), np.empty((N_DOF, 3))
    _frames(p.packed, _state(q), frame, s)
    return frame, s


def mass_matrix(p: BipedParameters, q) -> np.ndarray:
    """M(q) (9 x 9; kg, kg m, kg m^2 by coordinate pair), symmetric positive definite."""
    frame, s = _kinematics(p, q)
    M = np.empty((N_DOF, N_DOF))
    _mass_matrix(p.packed, frame, s, M)
    return M


def bias_forces(p: BipedParameters, q, qd) -> np.ndarray:
    """h(q, qd) = C qd + g (N, N, N m, then N m per joint): M qdd + h = S^T tau + sum J^T F."""
    frame, s = _kinematics(p, q)
    h, acc = np.empty(N_DOF), np.empty((N_DOF, 3))
    _bias_forces(p.packed, frame, s, _state(qd), p.packed[GRAVITY], acc, h)
    return h


def points(p: BipedParameters, q) -> dict[str, np.ndarray]:
    """World position (m) of every named point (`POINTS`): hip, trunk_com, trunk_top and
    per leg (suffix _L, _R) thigh_com, knee, shank_com, ankle, foot_com, heel, toe."""
    frame, _ = _kinematics(p, q)
    return {name: np.array(_point(p.packed, frame, k)) for k, name in enumerate(POINTS)}


def point_index(name: str) -> int:
    """Index of a named point in `POINTS` (KeyError listing them otherwise)."""
    try:
        return POINT_INDEX[name]
    except KeyError:
        raise KeyError(f"no point {name!r}; points are {', '.join(POINTS)}") from None


def point_jacobian(p: BipedParameters, q, name: str) -> np.ndarray:
    """d position / d q (2 x 9) of a named point: its velocity is J qd."""
    frame, s = _kinematics(p, q)
    J = np.empty((2, N_DOF))
    _point_jacobian(p.packed, frame, s, point_index(name), J)
    return J


def point_bias_acceleration(p: BipedParameters, q, qd, name: str) -> np.ndarray:
    """Jdot qd (m/s^2) of a named point: its acceleration is J qdd + Jdot qd."""
    frame, s = _kinematics(p, q)
    return np.array(_point_bias_acceleration(p.packed, frame, s, _state(qd), point_index(name)))


def foot_angle(q, leg: int) -> float:
    """Absolute angle (rad) of a foot (leg 0 = left, 1 = right), 0 = flat, > 0 = toe up:
    pi/2 - pitch - hip - knee - ankle."""
    j = 3 + 3 * leg
    return float(np.pi / 2 - q[2] - q[j] - q[j + 1] - q[j + 2])


def foot_angle_jacobian(leg: int) -> np.ndarray:
    """d foot_angle / d q (9), constant: -1 on pitch and the leg's three joints."""
    row = np.zeros(N_DOF)
    row[2] = -1.0
    row[3 + 3 * leg: 6 + 3 * leg] = -1.0
    return row


def energy(p: BipedParameters, q, qd) -> float:
    """Kinetic plus gravitational potential energy (J), potential 0 at z = 0 (the
    elastic energy of contact and end stops is `contact.stored_energy`)."""
    frame, s = _kinematics(p, q)
    return float(sum(_energy(p.packed, frame, s, _state(qd))))


def centre_of_mass(p: BipedParameters, q) -> np.ndarray:
    """Centre of mass of the whole biped (m, world)."""
    frame, _ = _kinematics(p, q)
    masses = p.packed[PARAMETERS.slice("body_mass")]
    coms = np.array([_com(p.packed, frame, i) for i in range(N_DOF)])
    return masses @ coms / masses.sum()


def standing_pose(p: BipedParameters, knee: float = 0.0, x: float = 0.0) -> np.ndarray:
    """q of the biped standing still on both feet side by side: trunk upright, the ankles
    under the hip (hip = -knee/2, ankle = pi/2 + knee/2 - knee - tilt), the hip at x (m).
    The height and the small foot tilt (rad, from the ankle) are solved (Newton) so that
    the static heel and toe forces k d^n carry the weight with the centre of pressure
    under the centre of mass: at rest, the state is an equilibrium of the joint torques
    that hold its joints."""
    c = p.contact
    weight = p.total_mass * p.leg.gravity
    heel, toe = POINT_INDEX["heel_L"], POINT_INDEX["toe_L"]

    def pose(z: float, tilt: float) -> np.ndarray:
        hip, ankle = -knee / 2, np.pi / 2 + knee / 2 - knee - tilt
        return np.array([x, z, 0.0, hip, knee, ankle, hip, knee, ankle])

    def residual(u: np.ndarray) -> np.ndarray:
        q = pose(*u)
        pts = points(p, q)
        force = [2 * c.stiffness * max(-pts[POINTS[k]][1], 0.0) ** c.exponent for k in (heel, toe)]
        xs = [pts[POINTS[k]][0] for k in (heel, toe)]
        return np.array([(sum(force) - weight) / weight,
                         (force[0] * xs[0] + force[1] * xs[1]) / weight - centre_of_mass(p, q)[0]])

    depth = (weight / (4 * c.stiffness)) ** (1 / c.exponent)
    u = np.array([-points(p, pose(0.0, 0.0))["heel_L"][1] - depth, 0.0])
    for _ in range(50):
        r = residual(u)
        if np.abs(r).max() < 1e-13:
            break
        eps = 1e-9
        J = np.column_stack([(residual(u + eps * e) - r) / eps for e in np.eye(2)])
        u = u - np.linalg.solve(J, r)
    return pose(*u)


def selection() -> np.ndarray:
    """S (6 x 9) = [0 I]: generalised force S^T tau of the joint torques."""
    return np.eye(N_DOF)[3:]
