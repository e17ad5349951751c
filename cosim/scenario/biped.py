"""The walking leg component (`leg: walking`): the biped plant (`leg.BipedSimulator`) moved
by the 18 muscle forces, and its controller (`leg.BipedController`).

Every variable is a column of a declared layout, and `self.values` is those layouts one
after the other (`blocks`), so the kernels write into views of it and the names, units,
offsets and default recorded outputs all come from the layouts:

  INPUTS       F_ext_x, F_ext_z (N, set by engine events); per side f_<m> (N, muscle forces of
               the leg's muscles: all nine, or six for `actuation: monoarticular`)
  BODY         hip_x, hip_z, hip_vx, hip_vz, pitch_rate, F_known_x, F_known_z, hip_deviation
  OBSERVATION  the plant's: fx_L, fz_L, cop_L, friction_demand_L, ... (`leg.OBSERVATION`)
  ROBOT        the controller's robot row: hip_x_planned, ..., cop_predicted, stance_leg, ...
  LEG_BODY     per side: q_<joint>, qd_<joint>, x_joint_<m>, v_joint_<m>, tau_<joint>_muscles,
               knee_x, knee_z, ankle_x, ankle_z
  LEG          per side: the controller's leg row: q_<joint>_planned, tau_<joint>, T1..T5,
               f_ref_<m>, x_ref_<m>, v_ref_<m>, torque_error, ...
Sides are left (leg 0, stands first) and right; per-leg names are prefixed ``<side>_``.
"""

from __future__ import annotations

import numpy as np

from cosim.engine import PythonComponent, Variable
from cosim.engine.variables import Causality
from cosim.leg import (
    MUSCLES,
    OBSERVATION,
    BipedControlParameters,
    BipedController,
    BipedParameters,
    BipedSimulator,
    ContactParameters,
    GaitParameters,
    LegParameters,
    MuscleParameters,
    moment_arms,
)
from cosim.leg.biped import POINT_INDEX, _frames, _point
from cosim.leg.biped_control import LEG, ROBOT
from cosim.leg.params import JOINT_NAMES
from cosim.leg.distribution import DistributionParameters
from cosim.leg.layout import Field, Layout

from .schema import Scenario

SIDES = ("left", "right")
"""Leg 0 and leg 1, the prefixes of their variables."""

INPUTS = Layout([Field("F_ext_x", "N"), Field("F_ext_z", "N")])
BODY = Layout([Field("hip_x", "m"), Field("hip_z", "m"), Field("hip_vx", "m/s"), Field("hip_vz", "m/s"),
               Field("pitch_rate", "rad/s"), Field("F_known_x", "N"), Field("F_known_z", "N"),
               Field("hip_deviation", "m", description="distance of the hip from the controller's plan")])
LEG_BODY = Layout([
    *[Field(f"q_{j}", "rad") for j in JOINT_NAMES], *[Field(f"qd_{j}", "rad/s") for j in JOINT_NAMES],
    Field("x_joint", "m", labels=MUSCLES), Field("v_joint", "m/s", labels=MUSCLES),
    *[Field(f"tau_{j}_muscles", "N.m", description="joint torque of the muscle forces") for j in JOINT_NAMES],
    Field("knee_x", "m"), Field("knee_z", "m"), Field("ankle_x", "m"), Field("ankle_z", "m"),
])
_run = lambda layout, first, n: slice(layout.offset(first), layout.offset(first) + n)  # noqa: E731
Q, QD, TAU_MUSCLES = _run(LEG_BODY, "q_hip", 3), _run(LEG_BODY, "qd_hip", 3), _run(LEG_BODY, "tau_hip_muscles", 3)
X_JOINT, V_JOINT = LEG_BODY.slice("x_joint"), LEG_BODY.slice("v_joint")
KNEE, ANKLE = _run(LEG_BODY, "knee_x", 2), _run(LEG_BODY, "ankle_x", 2)
HIP, HIP_V, PITCH_RATE, F_KNOWN = _run(BODY, "hip_x", 2), _run(BODY, "hip_vx", 2), BODY.offset("pitch_rate"), \
    _run(BODY, "F_known_x", 2)
HIP_DEVIATION, HIP_PLANNED = BODY.offset("hip_deviation"), _run(ROBOT, "hip_x_planned", 2)



def blocks(muscles: tuple[str, ...]) -> tuple:
    """(layout, per side, causality) in the order of the values, for legs with `muscles`."""
    forces = Layout([Field("f", "N", labels=muscles, description="muscle force on the joint side")])
    return ((INPUTS, False, Causality.INPUT), (forces, True, Causality.INPUT),
            (BODY, False, Causality.OUTPUT), (OBSERVATION, False, Causality.OUTPUT), (ROBOT, False, Causality.OUTPUT),
            (LEG_BODY, True, Causality.OUTPUT), (LEG, True, Causality.OUTPUT))


def biped_variables(muscles: tuple[str, ...]) -> tuple[Variable, ...]:
    """Every variable of the walking leg component, in the order of its values."""
    out = []
    for layout, per_side, causality in blocks(muscles):
        for prefix in (f"{s}_" for s in SIDES) if per_side else ("",):
            out += [Variable(prefix + c, causality, unit=u) for c, u in zip(layout.columns, layout.units)]
    return tuple(out)


def _offsets(muscles: tuple[str, ...]) -> list[int]:
    """Start of each block (by position in `blocks`) in the values."""
    out, at = [], 0
    for layout, per_side, _ in blocks(muscles):
        out.append(at)
        at += layout.size * (2 if per_side else 1)
    return out


def biped_models(s: Scenario, muscle_defaults: dict[str, float]) -> tuple[BipedParameters, GaitParameters,
                                                                         BipedControlParameters]:
    """The biped, its gait and its controller's parameters from the scenario; the static
    muscle law takes the Muscle FMU's own parameter values under the overrides."""
    lp, b = s.leg_parameters, s.biped
    leg = LegParameters(m1=lp.m1, m2=lp.m2, l1=lp.l1, l2=lp.l2, r=lp.r, gravity=lp.gravity)
    c = b.contact
    biped = BipedParameters(
        leg=leg, trunk_mass=b.trunk_mass, trunk_inertia=b.trunk_inertia, trunk_com=b.trunk_com,
        trunk_height=b.trunk_height, foot_mass=b.foot_mass, foot_inertia=b.foot_inertia, heel=b.heel, toe=b.toe,
        ankle_height=b.ankle_height,
        contact=ContactParameters(stiffness=c.stiffness, exponent=c.exponent, dissipation=c.dissipation,
                                  friction=c.friction, slip_speed=c.slip_speed))
    g = s.gait
    gait = GaitParameters(step_length=s.step_length, step_period=s.step_period, clearance=g.clearance,
                          hip_height=s.hip_height, n_steps=s.n_steps)
    muscle = {**muscle_defaults, **s.muscle}
    w = s.walking_control
    control = BipedControlParameters(
        **w.model_dump(), rate_step=s.control.rate_step,
        distribution=DistributionParameters(method="qp", pretension=tuple(s.co_contraction),
                                            force_limit=s.control.force_limit),
        muscle=MuscleParameters(K=muscle["K"], K3=muscle["K3"], K_tendon=muscle["K_tendon"],
                                rest_length=s.control.rest_length),
        muscles=s.used_muscles)
    return biped, gait, control


class BipedComponent(PythonComponent):
    """The biped (`leg.BipedSimulator`, joint torques tau = M f of the muscle forces held over
    each communication step) and its controller (`leg.BipedController`), evaluated at the end
    of each step for the next one. The controller compensates the scenario's `compensated`
    pushes as a known force on the hip; the force that acts is the F_ext_x/z input."""

    def __init__(self, scenario: Scenario, muscle_defaults: dict[str, float], known_force, name: str = "leg") -> None:
        used = scenario.used_muscles
        super().__init__(name, variables=biped_variables(used))
        self.scenario, self._known_force = scenario, known_force
        self.biped, self.gait, self.control = biped_models(scenario, muscle_defaults)
        self._M = moment_arms(self.biped.leg.r)
        self._at = at = _offsets(used)
        v = self.values
        self._F = v[at[0]:at[0] + 2]
        self._inputs = v[at[1]:at[1] + 2 * len(used)].reshape(2, len(used))
        self._used = np.array([MUSCLES.index(m) for m in used], dtype=np.intp)
        self._forces = np.zeros((2, 9))
        self._body = v[at[2]:at[2] + BODY.size]
        self._observation = v[at[3]:at[3] + OBSERVATION.size]
        self._robot = v[at[4]:at[4] + ROBOT.size]
        self._leg_body = v[at[5]:at[5] + 2 * LEG_BODY.size].reshape(2, LEG_BODY.size)
        self._commands = v[at[6]:at[6] + 2 * LEG.size].reshape(2, LEG.size)
        self._tau = np.zeros(6)
        self._frame, self._s = np.empty((9, 3)), np.empty((9, 3))
        self._fz = OBSERVATION.slice("fz")
        self._reset(scenario.simulation.start_time)

    def _reset(self, t0: float) -> None:
        self.values.fill(0.0)
        self.controller = BipedController(self.biped, self.gait, self.control)
        c = self.biped.contact
        depth = (self.biped.total_mass * self.biped.leg.gravity / (4 * c.stiffness)) ** (1 / c.exponent)
        q0, qd0 = self.controller.initial_state(depth)
        self.simulator = BipedSimulator(self.biped, q0, qd0, substeps=self.scenario.biped.substeps)
        self.simulator.time = t0
        self._publish(t0)
        self._start = self.values.copy()

    def initial(self, name: str) -> float:
        """The value of output `name` at the start time (the controller's first command)."""
        return float(self._start[self.index(name)])

    def initial_cable_positions(self) -> np.ndarray:
        """Motor cable references x0 (m) at the start time, shape (2, 9)."""
        x_ref = self._start[self._at[6]:][: 2 * LEG.size].reshape(2, LEG.size)[:, LEG.slice("x_ref")]
        return x_ref[:, self._used].copy()

    def setup(self, start_time: float, stop_time: float) -> None:
        self._reset(start_time)
        super().setup(start_time, stop_time)
        np.copyto(self.values, self._start)

    def _publish(self, t: float) -> None:
        """Observe the plant, run the controller at time t, write every output."""
        sim = self.simulator
        q, qd = sim.q, sim.qd
        self._observation[:] = sim.observation
        known = self._known_force(t)
        b = self._body
        b[HIP], b[HIP_V], b[PITCH_RATE], b[F_KNOWN] = q[0:2], qd[0:2], qd[2], known
        _frames(self.biped.packed, q, self._frame, self._s)
        for leg in range(2):
            row, j = self._leg_body[leg], 3 + 3 * leg
            row[Q], row[QD] = q[j:j + 3], qd[j:j + 3]
            row[X_JOINT], row[V_JOINT] = self._M.T @ q[j:j + 3], self._M.T @ qd[j:j + 3]
            row[TAU_MUSCLES] = self._M @ self._forces[leg]
            side = "LR"[leg]
            row[KNEE] = _point(self.biped.packed, self._frame, POINT_INDEX[f"knee_{side}"])
            row[ANKLE] = _point(self.biped.packed, self._frame, POINT_INDEX[f"ankle_{side}"])
        self.controller.commands_into(t, q, qd, sim.observation[self._fz], known, self._robot, self._commands)
        planned = self._robot[HIP_PLANNED]
        b[HIP_DEVIATION] = np.hypot(q[0] - planned[0], q[1] - planned[1])

    def step(self, time: float, step_size: float) -> None:
        self._forces[:, self._used] = self._inputs
        for leg in range(2):
            self._tau[3 * leg:3 * leg + 3] = self._M @ self._forces[leg]
        self.simulator.step(step_size, self._tau, (self._F[0], self._F[1]))
        self._publish(time + step_size)

    # The plant and the controller keep state outside self.values: save and restore it too.
    def get_state(self, reuse=None):
        s = self.simulator
        return self.values.copy(), s.y.copy(), s.time, self.controller.state.copy()

    def set_state(self, state) -> None:
        values, y, t, memory = state
        super().set_state(values)
        self.simulator.y[:], self.simulator.time = y, t
        self.controller.state[:] = memory
        self.simulator.observe()


def biped_default_outputs(s: Scenario, muscle_tag) -> tuple[str, ...]:
    """Recorded by default when walking: the body, the plant's ground reaction per foot
    (force, centre of pressure, friction demand), contact states, lowest point, pitch and
    energy, the controller's plan and prediction, per leg the joint angles and torques
    (asked, delivered), T1..T5 and the force references; per muscle its force, the drive's
    cable position, voltage and current, and slack."""
    skip = ("point_fx", "point_fz", "penetration")
    out = [f"leg.{c}" for c in INPUTS.columns + BODY.columns]
    out += [f"leg.{c}" for f in OBSERVATION.fields if f.name not in skip for c in f.columns]
    out += [f"leg.{c}" for c in ROBOT.columns]
    keep_body = [c for f in LEG_BODY.fields if f.name not in ("x_joint", "v_joint") for c in f.columns]
    keep_leg = [c for f in LEG.fields if f.name not in ("x_ref", "v_ref", "over_stretch") for c in f.columns]
    for leg, side in enumerate(SIDES):
        out += [f"leg.{side}_{c}" for c in keep_body + keep_leg]
        for m in s.used_muscles:
            tag = muscle_tag(s, leg, m)
            out += [f"muscle_{tag}.f", f"drive_{tag}.x", f"drive_{tag}.V", f"drive_{tag}.i", f"muscle_{tag}.slack"]
    return tuple(out)
