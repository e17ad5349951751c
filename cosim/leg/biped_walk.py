"""The biped walk as one co-simulation component's arithmetic: the plant (`biped_simulator`)
moved by the muscle forces and its controller (`biped_control`), one compiled call per
communication step.

The component's values are the layouts of `blocks` one after another (per side: left, then
right): the external hip force and the muscle forces (inputs), then the body row, the
plant's observation, the controller's robot row, per side the leg's body row and its
command row (outputs). `BipedWalk.step` reads the inputs, advances the plant with the joint
torques tau = M f of the forces held over the step and the hip force, and writes every
output at the step's end: the joint-side muscle displacements M^T q and rates M^T qd
(`muscles._joint_side`, the sum the controller's cable references use), tau, the knee and
ankle points, the controller's commands for the next step and the hip's distance from its
plan.
"""

from __future__ import annotations

import math

import numpy as np

from .biped import PARAMETERS, POINT_INDEX, _point
from .biped_control import GAINS, LEG, ROBOT, BipedController, _commands
from .biped_simulator import METHODS, OBSERVATION, BipedSimulator, _advance, _observe, _views
from .distribution import SPLIT3
from .jit import kernel
from .kinematics import CHAIN
from .layout import Field, Layout
from .muscles import LAW, MUSCLES, TORQUES, _joint_side, force_inputs
from .simulator import HIP, OBSERVED
from .trajectory import GAIT

SIDES = ("left", "right")
"""Leg 0 and leg 1, the prefixes of their per-side values."""

INPUTS = Layout([Field("F_ext_x", "N"), Field("F_ext_z", "N")])
"""The external force on the hip (world)."""
BODY = Layout([*HIP.fields, Field("pitch_rate", "rad/s"), Field("F_known_x", "N"), Field("F_known_z", "N"),
               Field("hip_deviation", "m", description="distance of the hip from the controller's plan")])
"""The body row: hip position and velocity (`simulator.HIP`, world), trunk pitch rate, the
known (compensated) force and the hip's distance from the plan."""
_KNEE = OBSERVED.names.index("knee_x")
LEG_BODY = Layout([*OBSERVED.fields[:_KNEE], *TORQUES.fields, *OBSERVED.fields[_KNEE:]])
"""One leg's body row: the stance leg's observation row (`simulator.OBSERVED`: joint angles
and rates, joint-side muscle displacements and rates, knee and ankle, world) with the muscle
forces' joint torques (`muscles.TORQUES`) before the knee."""

HIP_X, HIP_VX, PITCH_RATE, F_KNOWN, HIP_DEVIATION = (BODY.offset(n) for n in (
    "hip_x", "hip_vx", "pitch_rate", "F_known_x", "hip_deviation"))
Q, QD, X_JOINT, V_JOINT, TAU_MUSCLES, KNEE, ANKLE = (LEG_BODY.offset(n) for n in (
    "q_hip", "qd_hip", "x_joint", "v_joint", "tau_hip_muscles", "knee_x", "ankle_x"))
HIP_PLANNED, O_FZ = ROBOT.offset("hip_x_planned"), OBSERVATION.offset("fz")
LEG_BODY_SIZE, LEG_SIZE, CHAIN_SIZE = LEG_BODY.size, LEG.size, CHAIN.size
CONSTANTS = Layout([
    Field("biped", "mixed", size=PARAMETERS.size, description="BipedParameters.packed"),
    Field("chains", "mixed", size=2 * CHAIN.size, description="the controller's stance and swing chains"),
    Field("gait", "mixed", size=GAIT.size), Field("gains", "mixed", size=GAINS.size, description="the controller's"),
    Field("muscle", "mixed", size=LAW.size, description="the static muscle law"),
    Field("split", "mixed", size=SPLIT3.size, description="the three-joint split"),
    Field("moment_arms", "m", size=27, description="M, 3x9 row-major"),
])
"""Layout of the walk's parameters in one array (one kernel argument instead of seven)."""
C_BIPED, C_CHAINS, C_GAIT, C_GAINS, C_MUSCLE, C_SPLIT, C_MOMENT_ARMS = (CONSTANTS.offset(n) for n in CONSTANTS.names)
HELD = Layout([Field("forces", "N", size=18, description="each leg's nine muscle forces (0 for one it has not)"),
               Field("tau", "N m", size=6, description="their joint torques, tau = M f")])
"""Layout of what the walk holds over a step."""
KNEES = (POINT_INDEX["knee_L"], POINT_INDEX["knee_R"])
ANKLES = (POINT_INDEX["ankle_L"], POINT_INDEX["ankle_R"])
INPUT_BLOCKS = ("inputs", "forces")
"""The blocks a step reads; it writes the others."""


BLOCKS = ("inputs", "forces", "body", "observation", "robot", "leg_body", "legs")
"""The blocks of the values, in order."""
N_BLOCKS = len(BLOCKS)


def blocks(muscles: tuple[str, ...]) -> tuple[tuple[str, Layout, bool], ...]:
    """(name, layout, per side) of the values in order, for legs with `muscles`."""
    layouts = (INPUTS, force_inputs(muscles), BODY, OBSERVATION, ROBOT, LEG_BODY, LEG)
    return tuple(zip(BLOCKS, layouts, (False, True, False, False, False, True, True)))


def block_offsets(muscles: tuple[str, ...]) -> dict[str, int]:
    """Start of each block (by name) in the values."""
    out, at = {}, 0
    for name, layout, per_side in blocks(muscles):
        out[name] = at
        at += layout.size * (2 if per_side else 1)
    return out


class BipedWalk:
    """The plant and its controller writing into `values` (the layouts of `blocks` for legs
    with `muscles`, one after another): `publish` at the start, `step` for each
    communication step. The plant and the controller keep their own state (`simulator.y`,
    `controller.state`: arrays updated in place, as restoring a saved state does)."""

    def __init__(self, simulator: BipedSimulator, controller: BipedController, muscles: tuple[str, ...],
                 values: np.ndarray) -> None:
        self.simulator, self.controller = simulator, controller
        at = block_offsets(muscles)
        self.offsets = at
        """Start of each block (by name) in `values`."""
        sim, ctl = simulator, controller
        constants = CONSTANTS.pack({"biped": sim.params.packed, "chains": ctl._chains, "gait": ctl.gait.packed,
                                    "gains": ctl._gains, "muscle": ctl.control.muscle.packed,
                                    "split": ctl._distribution, "moment_arms": ctl._M}, out=np.empty(CONSTANTS.size))
        indices = np.array([*(at[name] for name, _, _ in blocks(muscles)), *(MUSCLES.index(m) for m in muscles)],
                           dtype=np.int64)
        self._arrays = (constants, sim.y, sim._work, sim._pivot, sim.observation, sim.substeps,
                        METHODS.index(sim.method), ctl.state, ctl._work, indices, np.zeros(HELD.size), values)
        """`_walk`'s arguments that stay (arrays it reads or writes in place)."""

    def publish(self, t: float, known_force: tuple[float, float]) -> None:
        """Write every output at time t (s) from the plant's state, under the known force (N)."""
        _walk(*self._arrays, 0.0, False, t, float(known_force[0]), float(known_force[1]))

    def step(self, h: float, t: float, known_force: tuple[float, float]) -> None:
        """Advance the plant by h (s) under the input forces, then `publish` at the step's end
        t (s) under the known force (N) there."""
        _walk(*self._arrays, h, True, t, float(known_force[0]), float(known_force[1]))
        self.simulator.time += h


@kernel
def _walk(constants, y, work, pivot, observation, substeps, method, state, control_work, indices, held, values,
          h, advance, t, known_x, known_z) -> None:
    """`BipedWalk`'s step (`advance`) or publication: forces and tau from the inputs, the
    plant advanced by h (s), its observation, the body and leg rows, the controller's commands
    at time t (s) under the known force (N), the hip's deviation from the plan. constants:
    layout CONSTANTS; indices: the blocks' offsets in `values`, then the legs' muscles (their
    index in MUSCLES); held: layout HELD."""
    c = constants
    p, g, k_, mp, d = (c[C_BIPED:C_CHAINS], c[C_GAIT:C_GAINS], c[C_GAINS:C_MUSCLE], c[C_MUSCLE:C_SPLIT],
                       c[C_SPLIT:C_MOMENT_ARMS])
    chains, M = c[C_CHAINS:C_GAIT].reshape((2, CHAIN_SIZE)), c[C_MOMENT_ARMS:].reshape((3, 9))
    at, used = indices[:N_BLOCKS], indices[N_BLOCKS:]
    forces, tau = held[:18].reshape((2, 9)), held[18:]
    n = len(used)
    w = _views(work, pivot)
    if advance:
        for leg in range(2):
            for i in range(n):
                forces[leg, used[i]] = values[at[1] + leg * n + i]
            for r in range(3):
                acc = 0.0
                for m in range(9):
                    acc += M[r, m] * forces[leg, m]
                tau[3 * leg + r] = acc
        _advance(p, y, tau, values[at[0]], values[at[0] + 1], h, substeps, method, w)
    _observe(p, y, w, observation)  # and the bodies' frames at y
    q, qd = y[:9], y[9:]
    body, out = values[at[2]:at[3]], values[at[3]:at[4]]
    out[:] = observation
    body[HIP_X], body[HIP_X + 1], body[HIP_VX], body[HIP_VX + 1] = q[0], q[1], qd[0], qd[1]
    body[PITCH_RATE], body[F_KNOWN], body[F_KNOWN + 1] = qd[2], known_x, known_z
    rows = values[at[5]:at[6]].reshape((2, LEG_BODY_SIZE))
    for leg in range(2):
        row, j = rows[leg], 3 + 3 * leg
        qleg, qdleg = q[j:j + 3], qd[j:j + 3]
        for i in range(3):
            row[Q + i], row[QD + i], row[TAU_MUSCLES + i] = qleg[i], qdleg[i], tau[3 * leg + i]
        for m in range(9):
            row[X_JOINT + m], row[V_JOINT + m] = _joint_side(M, qleg, m), _joint_side(M, qdleg, m)
        row[KNEE], row[KNEE + 1] = _point(p, w.frame, KNEES[leg])
        row[ANKLE], row[ANKLE + 1] = _point(p, w.frame, ANKLES[leg])
    robot = values[at[4]:at[5]]
    legs = values[at[6]:at[6] + 2 * LEG_SIZE].reshape((2, LEG_SIZE))
    _commands(p, chains, g, k_, mp, d, M, state, t, q, qd, observation[O_FZ], observation[O_FZ + 1], known_x,
              known_z, robot, legs, control_work)
    body[HIP_DEVIATION] = math.hypot(q[0] - robot[HIP_PLANNED], q[1] - robot[HIP_PLANNED + 1])

