"""Walking controller of the biped (`biped`): plan -> desired 9-dof state -> computed
torque on the floating-base model with the stance foot fixed -> three-joint muscle
distribution -> motor cable references, one kernel call per communication step.

What the robot knows is its own model (`biped` equations, the same parameters) with the
stance foot bolted to the ground: the constraint J_c qdd + Jdot_c qd = 0 on the stance
ankle's position (2 rows) and the foot's angle (1 row), whose multiplier lambda =
(F_x, F_z at the ankle, ground couple about it) is the foot's ground wrench. Given

  base accelerations   qdd_b  = a_plan + kp (p_plan - p) + kd (v_plan - v), (x, z) = hip,
                                pitch: -kp_pitch pitch - kd_pitch pitch' (trunk upright),
  swing joints         qdd_sw = qdd_plan + kp_joint e + kd_joint e',

the stance joints' accelerations follow from the constraint, lambda from the three
unactuated (base) rows of M qdd + h = S^T tau + J_c^T lambda + J_hip^T F_known, and the six
joint torques from the other rows: the stance hip torque is what holds the trunk upright
(it reacts on the trunk), the stance ankle torque what puts the centre of pressure
x_cop = x_ankle + (lambda_3 - z_ankle lambda_1) / lambda_2. lambda is affine in the hip's
horizontal acceleration, so the controller picks the one nearest its demand that keeps the
predicted CoP within the sole (`cop_margin` from heel and toe) and |F_x| <= friction F_z:
the ankle torque is limited, the hip yields (reported as `cop_limited`).

The plant differs: its feet stand on compliant Hunt-Crossley contacts (they sink about
1.5 mm, may roll onto heel or toe, slip), double support carries load on both feet while the
controller models one, and the torques come from muscles whose forces lag their
references. Feedback on the measured 9-dof state (the base and the measured stance ankle
position) absorbs this; the predicted ground wrench is recorded next to the plant's.

Gait (`trajectory`): the hip follows the plan at height hip_height above the ankle
(ankle_height above the ground), the swing ankle a minimum-jerk path with a clearance bump
from its lift-off point to the next foothold, the feet flat, the trunk upright. The swing
leg's joint targets reach that path from the measured hip x and trunk pitch
(`world_footholds`), so the foot lands on its foothold in the world whatever the hip's
distance from its plan; the height is the planned hip's. Steps switch on contact: after
mid-swing a swing-foot normal force above `touchdown_force`, or any contact once the swing
is `touchdown_progress` done, makes that foot the stance foot; a foot not yet down at the
planned end keeps descending at `landing_speed`. Both feet are then held (double support)
while the load moves to the leading foot (the CoP and friction limits then hold for the net
wrench, between the trailing heel and the leading toe); the trailing foot lifts off when its
load is gone or the double support's time is up. With capture_gain > 0 the foothold of a
swing follows the capture point while the swing is in its first 60 %: shift = capture_gain
((x - x_plan) + (v - v_plan) / omega), omega = sqrt(g / z_hip), within +-max_step_shift
(off by default: it makes this walk worse, README "Push recovery").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .biped import (
    FRAME_SIZE, GRAVITY, POINT_INDEX, BipedParameters, _bias_forces, _frames, _mass_matrix, _point,
    _point_bias_acceleration, _point_jacobian,
)
from .controller import COMMAND
from .distribution import A3, PINV3, PRETENSION3, R3, DistributionParameters, _split3, distributor3
from .jit import kernel
from .kinematics import A_LENGTH, B_LENGTH, Phase, UnreachableError, _joint_reference, _reachable, chain, unreachable
from .layout import Field, Layout
from .muscles import MUSCLES, REST_LENGTH, MuscleParameters, _forces, _joint_side, _static, moment_arms
from .trajectory import N_STEPS, STEP_LENGTH, STEP_PERIOD, GaitParameters, _foot_path, _hip, _swing_foot, step_index



@dataclass(frozen=True)
class BipedControlParameters:
    """Gains and limits of the biped controller (see the module docstring), SI units."""

    kp_base: float = 400.0
    """Hip position gain (1/s^2)."""
    kd_base: float = 40.0
    """Hip velocity gain (1/s)."""
    kp_pitch: float = 200.0
    """Trunk pitch gain (1/s^2)."""
    kd_pitch: float = 30.0
    """Trunk pitch rate gain (1/s)."""
    kp_joint: float = 400.0
    """Swing-leg joint gain (1/s^2)."""
    kd_joint: float = 40.0
    """Swing-leg joint rate gain (1/s)."""
    cop_margin: float = 0.01
    """Distance the predicted centre of pressure keeps from heel and toe (m)."""
    friction: float = 0.6
    """Friction the controller may ask of the ground, |F_x| / F_z (below the contact's mu 0.8)."""
    double_support: float = 0.05
    """Duration of the double support at the start of each step (s): both feet held, the
    load moving from the trailing to the leading foot."""
    foot_stiffness: float = 300.0
    """Ankle torque per rad of a held foot's roll (N m/rad): the model holds the foot flat,
    the compliant contact lets it roll; this turns it back."""
    foot_damping: float = 1.0
    """Ankle torque per rad/s of a held foot's roll (N m s/rad); the foot's small inertia
    (1.5e-3 kg m^2 about the ankle) sampled at 1 ms bounds it (h b / I < 2)."""
    touchdown_force: float = 20.0
    """Swing-foot normal force that ends a swing after mid-swing (N)."""
    touchdown_progress: float = 0.8
    """Swing progress (planned, 0..1) from which any contact of the swing foot ends the
    swing (1), so that a light touch near the end is a touchdown and not a bounce."""
    world_footholds: bool = True
    """The swing leg's joint targets from the measured hip x and trunk pitch: the ankle lands
    on its foothold in the world (False: from the planned hip, upright: it lands off by the
    hip's distance from the plan)."""
    capture_gain: float = 0.0
    """Foothold shift per metre of capture-point error (1); 0: footholds on the plan."""
    max_step_shift: float = 0.05
    """Largest foothold shift from the plan (m)."""
    landing_speed: float = 0.05
    """Descent of a swing foot not down at the planned end of its step (m/s)."""
    rate_step: float = 1e-3
    stance_offset: float = 0.015
    """Footholds sit this far behind the plan's x = k L (m), so that the body passes over
    the middle of the sole (heel 0.04 m behind, toe 0.10 m ahead of the ankle), within the
    reach and the ankle's 20 deg of dorsiflexion of the trailing leg."""
    """Central-difference step of the feedforward force rate (s)."""
    distribution: DistributionParameters = field(default_factory=DistributionParameters)
    muscle: MuscleParameters = field(default_factory=MuscleParameters)
    muscles: tuple[str, ...] = MUSCLES
    """The muscles each leg has; a muscle torque T_i without its muscles stays 0."""


GAINS = Layout([Field(name, unit) for name, unit in (
    ("kp_base", "1/s^2"), ("kd_base", "1/s"), ("kp_pitch", "1/s^2"), ("kd_pitch", "1/s"), ("kp_joint", "1/s^2"),
    ("kd_joint", "1/s"), ("cop_margin", "m"), ("friction", "1"), ("double_support", "s"), ("foot_stiffness", "N m/rad"), ("foot_damping", "N m s/rad"), ("touchdown_force", "N"), ("touchdown_progress", "1"), ("world_footholds", "1"), ("capture_gain", "1"),
    ("max_step_shift", "m"), ("landing_speed", "m/s"), ("rate_step", "s"), ("stance_offset", "m"), ("ankle_height", "m"), ("ankle_min", "rad"))])
"""Layout of the packed gains (`BipedControlParameters`, the foot's ankle height, and the
ankle's range end in dorsiflexion plus 2 deg, where a swing foot stops being kept flat)."""
KP_BASE, KD_BASE, KP_PITCH, KD_PITCH, KP_JOINT, KD_JOINT, COP_MARGIN, FRICTION, DOUBLE_SUPPORT, FOOT_STIFFNESS, FOOT_DAMPING, TOUCHDOWN, \
    TOUCHDOWN_PROGRESS, WORLD_FOOTHOLDS, CAPTURE_GAIN, \
    MAX_SHIFT, LANDING_SPEED, RATE_STEP, STANCE_OFFSET, ANKLE_HEIGHT, ANKLE_MIN = (GAINS.offset(n) for n in GAINS.names)

STATE = Layout([Field("step", "1"), Field("stance_leg", "1"), Field("step_start", "s"), Field("lift_off_x", "m"),
                Field("foothold", "m"), Field("trail_load", "1"), Field("double", "1"), Field("swing_start", "s")])
"""The controller's memory: step index, stance leg (0 left, 1 right), start time of the
step (touchdown), where the swing foot lifted off and where it is to land (ankle x, world),
the trailing foot's share of the measured load when the double support began, 1 during the
double support, and the time the trailing foot lifted off (the swing's start)."""
STEP, STANCE, STEP_START, LIFT_OFF_X, FOOTHOLD, TRAIL_LOAD, DOUBLE, SWING_START = (
    STATE.offset(n) for n in STATE.names)

ROBOT = Layout([
    Field("hip_x_planned", "m"), Field("hip_z_planned", "m"), Field("pitch_planned", "rad"),
    Field("swing_x_planned", "m", description="swing ankle target"), Field("swing_z_planned", "m"),
    Field("grf_x_predicted", "N", description="stance foot's ground force, controller's model"),
    Field("grf_z_predicted", "N"), Field("cop_predicted", "m", description="centre of pressure, world x"),
    Field("friction_predicted", "1", description="|F_x| / F_z asked of the stance foot"),
    Field("cop_limited", "1", description="1 when the hip's acceleration was cut to keep CoP and friction"),
    Field("stance_leg", "1"), Field("step", "1"), Field("foothold", "m", description="next foothold, ankle x"),
    Field("double_support", "1", description="1 while both feet are held"),
])
"""Layout of the robot-level command row."""
ROBOT_SIZE = ROBOT.size
HIP_PLANNED, PITCH_PLANNED, SWING_PLANNED, GRF_PREDICTED, COP_PREDICTED, FRICTION_PREDICTED, COP_LIMITED, \
    STANCE_OUT, STEP_OUT, FOOTHOLD_OUT, DOUBLE_OUT = (ROBOT.offset(n) for n in (
        "hip_x_planned", "pitch_planned", "swing_x_planned", "grf_x_predicted", "cop_predicted",
        "friction_predicted", "cop_limited", "stance_leg", "step", "foothold", "double_support"))

LEG = COMMAND
"""Layout of one leg's command row: the stance controller's (`controller.COMMAND`)."""
Q_PLANNED, QD_PLANNED, TAU, T_MUSCLE, F_REF, X_REF, V_REF, TORQUE_ERROR, OVER_STRETCH, PHASE = (LEG.offset(n) for n in (
    "q_hip_planned", "qd_hip_planned", "tau_hip", "T1", "f_ref", "x_ref", "v_ref", "torque_error", "over_stretch",
    "phase"))

ANKLES = (POINT_INDEX["ankle_L"], POINT_INDEX["ankle_R"])
HEELS, TOES = (POINT_INDEX["heel_L"], POINT_INDEX["heel_R"]), (POINT_INDEX["toe_L"], POINT_INDEX["toe_R"])


class BipedController:
    """The controller of the biped walking `gait` (see the module docstring).
    `known_force(t)` (N, world) is the push on the hip it compensates through J^T F."""

    def __init__(self, biped: BipedParameters, gait: GaitParameters,
                 control: BipedControlParameters = BipedControlParameters(),
                 known_force: Callable[[float], tuple[float, float]] | None = None) -> None:
        self.biped, self.gait, self.control = biped, gait, control
        self.known_force = known_force or (lambda t: (0.0, 0.0))
        foot = {"ankle_height": biped.ankle_height, "ankle_min": biped.limits.ankle[0] + math.radians(2.0)}
        self._gains = GAINS.pack({n: foot[n] if n in foot else getattr(control, n) for n in GAINS.names})
        self._chains = np.stack([chain(biped.leg, Phase.STANCE).packed, chain(biped.leg, Phase.SWING).packed])
        pairs = [(f"e{i}", f"f{i}") for i in range(1, 5)] + [("e5",)]
        available = tuple(all(m in control.muscles for m in pair) for pair in pairs)
        self._distribution = distributor3(biped.leg, control.distribution, available)
        self._M = moment_arms(biped.leg.r)
        self._work = np.zeros(WORKSPACE.size)
        self.state = np.zeros(STATE.size)
        c = control.stance_offset
        self.state[LIFT_OFF_X] = -gait.step_length - c
        self.state[FOOTHOLD] = gait.step_length - c
        self.state[TRAIL_LOAD] = 0.5  # both feet start equally loaded
        self.state[DOUBLE] = 1.0
        self.state[SWING_START] = control.double_support

    def initial_state(self, penetration: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of the plan at t = 0: hip on its path, trunk upright, both feet flat on
        their footholds (left at -c, right at -step_length - c, c = stance_offset), sunk
        `penetration` (m)."""
        q, qd, qdd, robot = np.zeros(9), np.zeros(9), np.zeros(9), np.zeros(ROBOT.size)
        hip = _hip(self.gait.packed, 0.0)
        _desired(self._chains, self.gait.packed, self._gains, self.state, 0.0, -self._gains[STANCE_OFFSET],
                 self.biped.ankle_height, (hip[0], 0.0, hip[2], 0.0), q, qd, qdd, robot)
        q[1] -= penetration
        return q, qd

    def first_unreachable(self, stop_time: float, per_step: int = 200) -> tuple[float, UnreachableError] | None:
        """The first time t (s) in [0, stop_time] at which the nominal plan (footholds k L -
        stance_offset, on time) puts an ankle target outside a leg's reach from the hip, and
        the error, or None (running, the controller pulls such a target into reach)."""
        g, c = self.gait, self.control.stance_offset
        stance, swing = (chain(self.biped.leg, phase) for phase in (Phase.STANCE, Phase.SWING))
        for t in np.linspace(0.0, stop_time, max(math.ceil(stop_time / g.step_period * per_step), 1) + 1):
            k = step_index(g, t)
            hip, foot = _hip(g.packed, float(t)), _swing_foot(g.packed, k, float(t))
            for ch, x, z in ((stance, hip[0] - (k * g.step_length - c), hip[1]),
                             (swing, foot[0] - c - hip[0], foot[1] - hip[1])):
                if not _reachable(ch.packed, x, z):
                    return float(t), unreachable(ch, x, z)
        return None

    def commands_into(self, t: float, q: np.ndarray, qd: np.ndarray, normal_force: np.ndarray,
                      known_force: tuple[float, float], robot: np.ndarray, legs: np.ndarray) -> None:
        """Commands at time t (s) from the measured state q, qd (9) and the feet's normal
        forces (N, left and right): the robot row (layout ROBOT) and one row per leg
        (layout LEG) under the known force (N) on the hip. Switches steps on contact."""
        _commands(self.biped.packed, self._chains, self.gait.packed, self._gains, self.control.muscle.packed,
                  self._distribution, self._M, self.state, t, q, qd, float(normal_force[0]), float(normal_force[1]),
                  float(known_force[0]), float(known_force[1]), robot, legs, self._work)


# -- kernels ---------------------------------------------------------------------------------


@kernel
def _reach(c: np.ndarray, x: float, z: float) -> tuple[float, float]:
    """(x, z) (m) pulled inside the chain's reach (99.5 % of the stretched leg)."""
    d, top = math.hypot(x, z), 0.995 * (c[A_LENGTH] + c[B_LENGTH])
    return (x, z) if d <= top else (x * top / d, z * top / d)


@kernel
def _timing(g, k_, state, t) -> tuple[float, float, float, float]:
    """(start, planned end of the swing (s), trailing foot's load weight in double support
    (0 in single support), swing progress) of the running step at time t (s)."""
    T, t0, t_swing = g[STEP_PERIOD], state[STEP_START], state[SWING_START]
    t_end = max((state[STEP] + 1) * T, t_swing + 0.5 * (T - k_[DOUBLE_SUPPORT]))
    w_trail = 0.0
    if state[DOUBLE] > 0.0:
        sigma = min((t - t0) / k_[DOUBLE_SUPPORT], 1.0) if k_[DOUBLE_SUPPORT] > 0 else 1.0
        w_trail = max(state[TRAIL_LOAD] * (1.0 - sigma * sigma * (3.0 - 2.0 * sigma)), 1e-3)  # smoothstep
    return t_swing, t_end, w_trail, (t - t_swing) / (t_end - t_swing)


@kernel
def _desired(chains, g, k_, state, t, ankle_x, ankle_z, body, q, qd, qdd, robot) -> None:
    """Desired q, qd, qdd (9) at time t (s) for the stance ankle at (ankle_x, ankle_z) (m)
    and the measured body = (hip x (m), pitch (rad), hip x rate (m/s), pitch rate (rad/s)):
    hip on the plan, trunk upright, stance leg by inverse kinematics from its ankle, swing
    leg from the hip (measured x and pitch with `world_footholds`, else planned) to its
    ankle target; both feet flat. Writes the planned points to robot."""
    stance = int(state[STANCE])
    h = _hip(g, t)
    hx, hz, hvx, hax = h[0], h[1] + k_[ANKLE_HEIGHT], h[2], h[4]
    t_swing, t_end, _, _ = _timing(g, k_, state, t)
    f = _foot_path(g, min(max(t, t_swing), t_end), t_swing, t_end - t_swing, state[LIFT_OFF_X], state[FOOTHOLD])
    fz = f[1] + k_[ANKLE_HEIGHT] - k_[LANDING_SPEED] * max(t - t_end, 0.0)
    q[0], q[1], q[2] = hx, hz, 0.0
    qd[0], qd[1], qd[2] = hvx, 0.0, 0.0
    qdd[0], qdd[1], qdd[2] = hax, 0.0, 0.0
    robot[HIP_PLANNED], robot[HIP_PLANNED + 1], robot[PITCH_PLANNED] = hx, hz, 0.0
    robot[SWING_PLANNED], robot[SWING_PLANNED + 1] = f[0], fz
    for leg in range(2):
        j = 3 + 3 * leg
        if leg == stance:  # chain from the ankle: (ankle, knee)
            c = chains[0]
            x, z = _reach(c, hx - ankle_x, hz - ankle_z)
            a, ad, add, _ = _joint_reference(c, (x, z), (hvx, 0.0), (hax, 0.0))
            q[j + 2], q[j + 1], q[j] = a[0], a[1], math.pi / 2 - a[0] - a[1]
            qd[j + 2], qd[j + 1], qd[j] = ad[0], ad[1], -(ad[0] + ad[1])
            qdd[j + 2], qdd[j + 1], qdd[j] = add[0], add[1], -(add[0] + add[1])
        else:  # chain from the hip: (hip, knee); the thigh's world angle is pitch + hip
            c = chains[1]
            bx, pitch, bvx, pitch_rate = body if k_[WORLD_FOOTHOLDS] > 0.0 else (hx, 0.0, hvx, 0.0)
            x, z = _reach(c, f[0] - bx, fz - hz)
            a, ad, add, _ = _joint_reference(c, (x, z), (f[2] - bvx, f[3]), (f[4] - hax, f[5]))
            q[j], q[j + 1], q[j + 2] = a[0] - pitch, a[1], math.pi / 2 - a[0] - a[1]
            qd[j], qd[j + 1], qd[j + 2] = ad[0] - pitch_rate, ad[1], -(ad[0] + ad[1])
            qdd[j], qdd[j + 1], qdd[j + 2] = add[0], add[1], -(add[0] + add[1])
            if q[j + 2] < k_[ANKLE_MIN]:  # flat would need more dorsiflexion than the ankle has: toe down
                q[j + 2], qd[j + 2], qdd[j + 2] = k_[ANKLE_MIN], 0.0, 0.0


@kernel
def _det3(a00, a01, a02, a10, a11, a12, a20, a21, a22) -> float:
    """Determinant of a 3x3 matrix (expansion along the first row)."""
    return a00 * (a11 * a22 - a12 * a21) - a01 * (a10 * a22 - a12 * a20) + a02 * (a10 * a21 - a11 * a20)


@kernel
def _solve3(A: np.ndarray, b0: float, b1: float, b2: float, x: np.ndarray) -> None:
    """x (3) with A x = b for a 3x3 A (Cramer's rule)."""
    det = (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[2, 1]) + A[0, 1] * (A[1, 2] * A[2, 0] - A[1, 0] * A[2, 2])
           + A[0, 2] * (A[1, 0] * A[2, 1] - A[1, 1] * A[2, 0]))
    x[0] = _det3(b0, A[0, 1], A[0, 2], b1, A[1, 1], A[1, 2], b2, A[2, 1], A[2, 2]) / det
    x[1] = _det3(A[0, 0], b0, A[0, 2], A[1, 0], b1, A[1, 2], A[2, 0], b2, A[2, 2]) / det
    x[2] = _det3(A[0, 0], A[0, 1], b0, A[1, 0], A[1, 1], b1, A[2, 0], A[2, 1], b2) / det


class _Workspace(NamedTuple):
    """Views of the controller's float scratch buffer (layout `WORKSPACE`), reused by every
    evaluation of the computed torque: body frames and motion subspaces, body accelerations,
    M, h, the held feet's J_c and Jdot_c qd, one point Jacobian, qdd, the residual r = M qdd
    + h - J_hip^T F, the 3x3 system of the feet's wrenches, its right side and solution, and
    the wrenches and torques of the shifted hip acceleration (CoP limit)."""

    frame: np.ndarray
    s: np.ndarray
    acc: np.ndarray
    M: np.ndarray
    h: np.ndarray
    Jc: np.ndarray
    bc: np.ndarray
    J: np.ndarray
    qdd: np.ndarray
    r: np.ndarray
    A: np.ndarray
    x: np.ndarray
    shifted: np.ndarray
    lam1: np.ndarray
    tau1: np.ndarray


_SHAPES = {"frame": (9, FRAME_SIZE), "s": (9, 3), "acc": (9, 3), "M": (9, 9), "h": (9,), "Jc": (6, 9), "bc": (6,),
           "J": (2, 9), "qdd": (9,), "r": (9,), "A": (3, 3), "x": (3,), "shifted": (3,), "lam1": (6,), "tau1": (6,)}
WORKSPACE = Layout([Field(name, "mixed", size=int(np.prod(shape))) for name, shape in _SHAPES.items()])
"""Layout of the controller's scratch buffer (`_Workspace`)."""
_AT = {name: WORKSPACE.offset(name) for name in _SHAPES}
W_FRAME, W_S, W_ACC, W_M, W_H, W_JC, W_BC, W_J, W_QDD, W_R, W_A, W_X, W_SHIFTED, W_LAM1, W_TAU1 = _AT.values()


@kernel
def _views(work: np.ndarray) -> _Workspace:
    """The workspace's arrays as views of `work` (layout WORKSPACE)."""
    return _Workspace(work[W_FRAME:W_FRAME + 9 * FRAME_SIZE].reshape((9, FRAME_SIZE)),
                      work[W_S:W_S + 27].reshape((9, 3)), work[W_ACC:W_ACC + 27].reshape((9, 3)), work[W_M:W_M + 81].reshape((9, 9)), work[W_H:W_H + 9],
                      work[W_JC:W_JC + 54].reshape((6, 9)), work[W_BC:W_BC + 6], work[W_J:W_J + 18].reshape((2, 9)),
                      work[W_QDD:W_QDD + 9], work[W_R:W_R + 9], work[W_A:W_A + 9].reshape((3, 3)), work[W_X:W_X + 3],
                      work[W_SHIFTED:W_SHIFTED + 3], work[W_LAM1:W_LAM1 + 6], work[W_TAU1:W_TAU1 + 6])


@kernel
def _foot_constraint(p, frame, s, qd, leg, J, Jc, bc) -> None:
    """Rows of J_c (3 x 9) and Jdot_c qd (3) holding `leg`'s foot: ankle position, foot angle
    (J: scratch for the ankle's point Jacobian)."""
    k = ANKLES[leg]
    _point_jacobian(p, frame, s, k, J)
    j = 3 + 3 * leg
    for c in range(9):
        Jc[0, c], Jc[1, c], Jc[2, c] = J[0, c], J[1, c], 0.0
    Jc[2, 2] = Jc[2, j] = Jc[2, j + 1] = Jc[2, j + 2] = -1.0  # foot angle pi/2 - pitch - hip - knee - ankle
    bc[0], bc[1] = _point_bias_acceleration(p, frame, s, qd, k)
    bc[2] = 0.0


@kernel
def _constrained(w, stance, w_trail, qdd_base, qdd_swing, fx, fz, lam, tau) -> None:
    """Feet-fixed inverse dynamics on the workspace's M, h, J_c (rows 0-2 the stance foot,
    3-5 the other one) and Jdot_c qd. qdd (9, into w.qdd) from the base accelerations and
    J_c qdd = -Jdot_c qd of every held foot (the other leg takes qdd_swing in single support,
    w_trail = 0); lam (6: stance foot, other foot) from the base rows of M qdd + h = S^T tau
    + J_c^T lam + J_hip^T (fx, fz), split in double support by the weighted least norm with
    weights (1 - w_trail, w_trail); tau (6) from the joint rows."""
    Jc, bc, qdd, r, A, x = w.Jc, w.bc, w.qdd, w.r, w.A, w.x
    qdd[0], qdd[1], qdd[2] = qdd_base[0], qdd_base[1], qdd_base[2]
    double = w_trail > 0.0
    for foot in range(2):
        leg = stance if foot == 0 else 1 - stance
        j = 3 + 3 * leg
        if foot == 1 and not double:
            qdd[j], qdd[j + 1], qdd[j + 2] = qdd_swing[0], qdd_swing[1], qdd_swing[2]
            continue
        for i in range(3):  # J_c,joints qdd_joints = -Jdot_c qd - J_c,base qdd_base
            row = 3 * foot + i
            A[i, 0], A[i, 1], A[i, 2] = Jc[row, j], Jc[row, j + 1], Jc[row, j + 2]
            x[i] = -bc[row] - (Jc[row, 0] * qdd_base[0] + Jc[row, 1] * qdd_base[1] + Jc[row, 2] * qdd_base[2])
        _solve3(A, x[0], x[1], x[2], qdd[j:j + 3])
    for i in range(9):
        acc = 0.0
        for c in range(9):
            acc += w.M[i, c] * qdd[c]
        r[i] = acc + w.h[i]
    r[0] -= fx
    r[1] -= fz
    if double:  # lam = W B^T (B W B^T)^-1 r_b, B = J_c,base^T (3 x 6), W = diag(weights)
        w_stance, w_other = max(1.0 - w_trail, 1e-6), max(w_trail, 1e-6)
        for a in range(3):
            for b in range(3):
                acc = 0.0
                for k in range(6):
                    acc += Jc[k, a] * (w_stance if k < 3 else w_other) * Jc[k, b]
                A[a, b] = acc
        _solve3(A, r[0], r[1], r[2], x)
        for k in range(6):
            wk = w_stance if k < 3 else w_other
            lam[k] = Jc[k, 0] * wk * x[0] + Jc[k, 1] * wk * x[1] + Jc[k, 2] * wk * x[2]
    else:
        for a in range(3):
            for b in range(3):
                A[a, b] = Jc[b, a]
        _solve3(A, r[0], r[1], r[2], lam)
        lam[3], lam[4], lam[5] = 0.0, 0.0, 0.0
    for i in range(6):
        acc = 0.0
        for k in range(6):
            acc += Jc[k, 3 + i] * lam[k]
        tau[i] = r[3 + i] - acc


@kernel
def _computed_torque(p, k_, q, qd, stance, w_trail, qdd_base, qdd_swing, fx, fz, tau, lam, limit, w):
    """Joint torques tau (6, N m) and the feet's ground wrenches lam (6: stance foot, other
    foot, each (F_x, F_z, couple) at the ankle) for the desired base and swing
    accelerations, single (w_trail = 0) or double support; w: scratch (`_views`). With
    `limit`, the hip's horizontal acceleration is moved (least) so that the predicted net CoP
    stays `cop_margin` inside the support (the stance sole; in double support from the
    trailing heel to the leading toe) and the net |F_x| <= friction F_z. Returns (net CoP x
    (m), 1.0 if limited else 0.0)."""
    frame, s = w.frame, w.s
    _frames(p, q, frame, s)
    _mass_matrix(p, frame, s, w.M)
    _bias_forces(p, frame, s, qd, p[GRAVITY], w.acc, w.h)
    _foot_constraint(p, frame, s, qd, stance, w.J, w.Jc[0:3], w.bc[0:3])
    _foot_constraint(p, frame, s, qd, 1 - stance, w.J, w.Jc[3:6], w.bc[3:6])
    _constrained(w, stance, w_trail, qdd_base, qdd_swing, fx, fz, lam, tau)
    limited = 0.0
    if limit:
        heel = _point(p, frame, HEELS[stance if w_trail == 0.0 else 1 - stance])[0] + k_[COP_MARGIN]
        toe = _point(p, frame, TOES[stance])[0] - k_[COP_MARGIN]
        lam1, shifted = w.lam1, w.shifted
        shifted[0], shifted[1], shifted[2] = qdd_base[0] + 1.0, qdd_base[1], qdd_base[2]
        _constrained(w, stance, w_trail, shifted, qdd_swing, fx, fz, lam1, w.tau1)
        fx0, fz0, m0 = _net_wrench(p, frame, stance, lam)
        fx1, fz1, m1 = _net_wrench(p, frame, stance, lam1)
        mu = k_[FRICTION]
        lo, hi = -math.inf, math.inf
        # each constraint c(u) = c0 + (c1 - c0) u <= 0 on the change u of the horizontal acceleration
        for which in range(4):
            if which == 0:  # CoP <= toe
                c0, c1 = m0 - toe * fz0, m1 - toe * fz1
            elif which == 1:  # CoP >= heel
                c0, c1 = heel * fz0 - m0, heel * fz1 - m1
            elif which == 2:  # F_x <= mu F_z
                c0, c1 = fx0 - mu * fz0, fx1 - mu * fz1
            else:  # -F_x <= mu F_z
                c0, c1 = -fx0 - mu * fz0, -fx1 - mu * fz1
            a0, a1 = c0, c1 - c0
            lo_new, hi_new = lo, hi
            if a1 > 1e-12:
                hi_new = min(hi, -a0 / a1)
            elif a1 < -1e-12:
                lo_new = max(lo, -a0 / a1)
            if lo_new <= hi_new:  # the CoP bounds (first) win over friction
                lo, hi = lo_new, hi_new
        u = min(max(0.0, lo), hi)
        if u != 0.0:
            limited = 1.0
            shifted[0] = qdd_base[0] + u
            _constrained(w, stance, w_trail, shifted, qdd_swing, fx, fz, lam, tau)
    _, vertical, moment = _net_wrench(p, frame, stance, lam)
    cop = moment / vertical if vertical > 1e-9 else math.nan
    return cop, limited


@kernel
def _net_wrench(p, frame, stance, lam) -> tuple[float, float, float]:
    """(F_x, F_z (N), moment about the world origin (N m)) of the feet's ground wrenches lam
    (6: stance foot, other foot, each (F_x, F_z, couple) at its ankle)."""
    fx, fz, moment = 0.0, 0.0, 0.0
    for foot in range(2):
        xf, zf = _point(p, frame, ANKLES[stance if foot == 0 else 1 - stance])
        l0, l1, l2 = lam[3 * foot], lam[3 * foot + 1], lam[3 * foot + 2]
        fx, fz, moment = fx + l0, fz + l1, moment + xf * l1 + l2 - zf * l0
    return fx, fz, moment


@kernel
def _feedforward_forces(p, chains, g, k_, d, state, t, ankle_x, ankle_z, body, stance, fx, fz, forces, w) -> None:
    """Muscle forces (N, 2 x 9) of the plan alone at time t (s): computed torque at the
    desired state and accelerations (body: as for `_desired`), no feedback, no CoP limit
    (w: scratch, `_views`)."""
    q, qd, qdd, robot = np.empty(9), np.empty(9), np.empty(9), np.empty(ROBOT_SIZE)
    _desired(chains, g, k_, state, t, ankle_x, ankle_z, body, q, qd, qdd, robot)
    w_trail = _timing(g, k_, state, t)[2]
    tau, lam, T = np.empty(6), np.empty(6), np.empty(5)
    sw = 3 + 3 * (1 - stance)
    _computed_torque(p, k_, q, qd, stance, w_trail, qdd[0:3], qdd[sw:sw + 3], fx, fz, tau, lam, False, w)
    for leg in range(2):
        _split3(d, tau[3 * leg], tau[3 * leg + 1], tau[3 * leg + 2], T)
        _forces(T, d[R3], d[PRETENSION3:], forces[leg])


@kernel
def _commands(p, chains, g, k_, mp, d, M, state, t, q, qd, n_left, n_right, fx, fz, robot, legs, work) -> None:
    """Every output of one control step (module docstring) into robot (ROBOT) and legs
    (2 x LEG); steps switch on contact first (state, layout STATE); work: scratch
    (layout WORKSPACE)."""
    w = _views(work)
    L = g[STEP_LENGTH]
    stance = int(state[STANCE])
    swing = 1 - stance
    k = int(state[STEP])
    progress = _timing(g, k_, state, t)[3]
    normal = n_right if swing == 1 else n_left
    frame, s = np.empty((9, FRAME_SIZE)), np.empty((9, 3))
    _frames(p, q, frame, s)
    landed = (progress > 0.5 and normal > k_[TOUCHDOWN]) or (progress >= k_[TOUCHDOWN_PROGRESS] and normal > 0.0)
    if state[DOUBLE] == 0.0 and k < g[N_STEPS] - 1 and landed:  # touchdown: loaded after mid-swing, or down near the end
        state[STEP], state[STANCE], state[STEP_START] = k + 1, swing, t
        state[TRAIL_LOAD] = (n_right + n_left - normal) / (n_right + n_left)
        state[LIFT_OFF_X] = _point(p, frame, ANKLES[stance])[0]
        state[FOOTHOLD] = (k + 2) * L - k_[STANCE_OFFSET]
        state[DOUBLE], state[SWING_START] = 1.0, t + k_[DOUBLE_SUPPORT]
        stance, swing, k = swing, stance, k + 1
        normal = n_right if swing == 1 else n_left
    if state[DOUBLE] > 0.0 and (t >= state[STEP_START] + k_[DOUBLE_SUPPORT] or normal < 0.5 * k_[TOUCHDOWN]):
        state[DOUBLE], state[SWING_START] = 0.0, t  # lift-off: planned, or the load has left the trailing foot
        state[LIFT_OFF_X] = _point(p, frame, ANKLES[swing])[0]
    t_swing, t_end, w_trail, progress = _timing(g, k_, state, t)
    h = _hip(g, t)
    if progress < 0.6:  # capture point: step where the body will come to rest
        omega = math.sqrt(p[GRAVITY] / max(q[1], 0.1))
        shift = k_[CAPTURE_GAIN] * ((q[0] - h[0]) + (qd[0] - h[2]) / omega)
        state[FOOTHOLD] = ((k + 1) * L - k_[STANCE_OFFSET]
                           + min(max(shift, -k_[MAX_SHIFT]), k_[MAX_SHIFT]))
    ankle_x, ankle_z = _point(p, frame, ANKLES[stance])
    q_d, qd_d, qdd_d = np.empty(9), np.empty(9), np.empty(9)
    body = (q[0], q[2], qd[0], qd[2])
    _desired(chains, g, k_, state, t, ankle_x, ankle_z, body, q_d, qd_d, qdd_d, robot)
    qdd_base = np.empty(3)
    for i in range(2):
        qdd_base[i] = qdd_d[i] + k_[KP_BASE] * (q_d[i] - q[i]) + k_[KD_BASE] * (qd_d[i] - qd[i])
    qdd_base[2] = k_[KP_PITCH] * (q_d[2] - q[2]) + k_[KD_PITCH] * (qd_d[2] - qd[2])
    sw = 3 + 3 * swing
    qdd_swing = np.empty(3)
    for i in range(3):
        qdd_swing[i] = qdd_d[sw + i] + k_[KP_JOINT] * (q_d[sw + i] - q[sw + i]) + k_[KD_JOINT] * (qd_d[sw + i] - qd[sw + i])
    tau, lam = np.empty(6), np.empty(6)
    cop, limited = _computed_torque(p, k_, q, qd, stance, w_trail, qdd_base, qdd_swing, fx, fz, tau, lam, True, w)
    for leg in range(2):  # a held foot rolled on the compliant contact is turned back flat by its ankle
        if leg == stance or w_trail > 0.0:  # (the model's feet cannot roll: this is not in its prediction)
            j = 3 + 3 * leg
            roll = math.pi / 2 - q[2] - q[j] - q[j + 1] - q[j + 2]
            tau[3 * leg + 2] += k_[FOOT_STIFFNESS] * roll - k_[FOOT_DAMPING] * (qd[2] + qd[j] + qd[j + 1] + qd[j + 2])
    robot[GRF_PREDICTED], robot[GRF_PREDICTED + 1] = lam[0] + lam[3], lam[1] + lam[4]
    robot[COP_PREDICTED] = cop
    robot[FRICTION_PREDICTED] = abs(lam[0]) / lam[1] if lam[1] > 1e-9 else math.inf
    robot[COP_LIMITED], robot[STANCE_OUT], robot[STEP_OUT], robot[FOOTHOLD_OUT] = limited, stance, k, state[FOOTHOLD]
    robot[DOUBLE_OUT] = 1.0 if w_trail > 0.0 else 0.0
    dt = k_[RATE_STEP]
    ahead, behind = np.empty((2, 9)), np.empty((2, 9))
    _feedforward_forces(p, chains, g, k_, d, state, t + dt, ankle_x, ankle_z, body, stance, fx, fz, ahead, w)
    _feedforward_forces(p, chains, g, k_, d, state, t - dt, ankle_x, ankle_z, body, stance, fx, fz, behind, w)
    A = d[A3:PINV3].reshape(3, 5)
    for leg in range(2):
        row = legs[leg]
        j = 3 + 3 * leg
        for i in range(3):
            row[Q_PLANNED + i], row[QD_PLANNED + i], row[TAU + i] = q_d[j + i], qd_d[j + i], tau[3 * leg + i]
        Tm, f = row[T_MUSCLE:T_MUSCLE + 5], row[F_REF:F_REF + 9]
        _split3(d, tau[3 * leg], tau[3 * leg + 1], tau[3 * leg + 2], Tm)
        _forces(Tm, d[R3], d[PRETENSION3:], f)
        err = 0.0
        for i in range(3):
            e = A[i, 0] * Tm[0] + A[i, 1] * Tm[1] + A[i, 2] * Tm[2] + A[i, 3] * Tm[3] + A[i, 4] * Tm[4] - tau[3 * leg + i]
            err += e * e
        row[TORQUE_ERROR] = math.sqrt(err)
        row[PHASE] = 1.0 if leg == stance or w_trail > 0.0 else 0.0
        qleg, qdleg = q[j:j + 3], qd[j:j + 3]
        for m in range(9):
            stretch, total, compliance = _static(f[m], mp)
            row[X_REF + m] = _joint_side(M, qleg, m) + total
            row[V_REF + m] = _joint_side(M, qdleg, m) + compliance * (ahead[leg, m] - behind[leg, m]) / (2 * dt)
            row[OVER_STRETCH + m] = 1.0 if stretch > mp[REST_LENGTH] else 0.0
