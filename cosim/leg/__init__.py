"""Python model of the biarticular robot leg: kinematics, dynamics, muscle mapping,
torque distribution, gait plan, controller and forward simulator (numpy, with the float
kernels compiled by numba, see `jit`).

Conventions (equation numbers are the paper's):
- World frame x forward, z up, gravity along -z. SI units throughout.
- Link 1 = thigh (hip-knee, l1), link 2 = shank (knee-ankle, l2), as in eq. (5). Uniform
  rods by default: centres of mass at mid-link, inertia m l^2/12 (`LegParameters`).
- Joint angles q = (hip, knee, ankle), rad. Ankle = absolute shank angle from the
  ground (+x), the paper's theta3 (90 deg = upright, larger = plantar flexion). Knee =
  thigh relative to shank, theta2 (> 0: flexed, knee ahead). Hip = thigh relative to
  the upright trunk, > 0 = extension. Trunk upright and foot flat, so
  hip + knee + ankle = pi/2: a phase integrates two angles, the third follows.
- Stance (legon): base = ankle, coordinates (theta3, theta2), eqs. (5)-(13) as printed,
  the link attached to the base being the shank. Swing (legoff): base = hip,
  coordinates (theta1, theta2). Both phases are one chain implementation
  (`kinematics.Chain`, `dynamics`) with gravity from the world-frame potential energy;
  a moving hip enters the swing leg as effective gravity (0, -g) - a_hip.
- Muscles MUSCLES = (e1, f1, e2, f2, e3, f3, e4, f4, e5); tau = M f with
  M = TORQUE_MAP @ pair_matrix(r) (eqs. 1, 3, 4). x_joint = M^T q; the stretch of a
  muscle is x_motor - x_joint, so it slackens when its joint turns the way it pulls;
  f . xdot_joint = tau . qdot. With these angle signs e3 extends the hip and flexes the
  knee (hamstrings), e5 flexes the knee and plantar-flexes the ankle (gastrocnemius).
- Distribution: stance drives (ankle, knee) with (T4, T2, T5), swing (hip, knee) with
  (T1, T2, T3); the other pairs hold only their pretension (`distribution`).
- The biped (`biped`, `biped_simulator`, `contact`): one planar tree of trunk, thighs,
  shanks and feet, 9 coordinates, compliant heel/toe ground contact and joint end stops.
- The paper's stance leg: `Controller` and `Simulator` (ankle pinned, RK4). Walking: the
  biped and its controller (`biped_control`), stepped together by `biped_walk`.
"""

from .biped import (
    COORDINATES,
    JOINTS,
    POINTS,
    BipedParameters,
    ContactParameters,
    JointLimits,
    bias_forces,
    energy,
    foot_angle,
    foot_angle_jacobian,
    point_bias_acceleration,
    point_jacobian,
    points,
    standing_pose,
)
from .biped import mass_matrix as biped_mass_matrix
from .biped_control import BipedControlParameters, BipedController
from .biped_simulator import OBSERVATION, BipedSimulator
from .controller import ControlParameters, Controller, LegCommand, Report
from .distribution import METHODS, Distribution, DistributionParameters, distribute, distribute3
from .dynamics import (
    base_reaction,
    coriolis_matrix,
    forward_dynamics,
    gravity_torque,
    inverse_dynamics,
    mass_matrix,
    mechanical_energy,
)
from .kinematics import (
    ANKLE,
    HIP,
    KNEE,
    Chain,
    LegState,
    Phase,
    UnreachableError,
    chain,
    full_angles,
    inverse_kinematics,
    jacobian,
    joint_reference,
    tip_position,
)
from .muscles import (
    MUSCLES,
    TORQUE_MAP,
    MuscleParameters,
    moment_arms,
    motor_reference,
    spring_stretch,
    total_stretch,
)
from .params import LegParameters, Push
from .simulator import Simulator
from .trajectory import GaitParameters, PathPoint, hip, stance_target, step_index, swing_foot

__all__ = [
    "COORDINATES", "JOINTS", "OBSERVATION", "POINTS", "BipedParameters", "BipedSimulator",
    "ContactParameters", "JointLimits", "bias_forces", "biped_mass_matrix", "energy", "foot_angle",
    "foot_angle_jacobian", "point_bias_acceleration", "point_jacobian", "points", "standing_pose",
    "BipedControlParameters", "BipedController", "distribute3",
    "ANKLE", "HIP", "KNEE", "METHODS", "MUSCLES", "TORQUE_MAP",
    "Chain", "ControlParameters", "Controller", "Distribution", "DistributionParameters",
    "GaitParameters", "LegCommand", "LegParameters", "LegState", "MuscleParameters",
    "PathPoint", "Phase", "Push", "Report", "Simulator", "UnreachableError",
    "base_reaction", "chain", "coriolis_matrix", "distribute", "forward_dynamics", "full_angles",
    "gravity_torque", "hip", "inverse_dynamics", "inverse_kinematics", "jacobian",
    "joint_reference", "mass_matrix", "mechanical_energy", "moment_arms", "motor_reference",
    "spring_stretch", "stance_target", "step_index", "swing_foot",
    "tip_position", "total_stretch",
]
