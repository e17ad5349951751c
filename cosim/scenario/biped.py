"""The walking leg component (`leg: walking`): the biped plant (`leg.BipedSimulator`) moved
by the 18 muscle forces, and its controller (`leg.BipedController`).

Every variable is a column of a declared layout, and `self.values` is those layouts one
after the other (`leg.biped_walk.blocks`), so the names, units, offsets and default recorded
outputs all come from the layouts, and one kernel call per step (`leg.biped_walk.BipedWalk`)
reads the inputs from and writes the outputs into `self.values`:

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
    DistributionParameters,
    GaitParameters,
    LegParameters,
    MuscleParameters,
)
from cosim.leg.biped_control import LEG, ROBOT
from cosim.leg.biped_walk import BODY, INPUT_BLOCKS, INPUTS, LEG_BODY, SIDES, BipedWalk, blocks

from .schema import Scenario


def biped_variables(muscles: tuple[str, ...]) -> tuple[Variable, ...]:
    """Every variable of the walking leg component, in the order of its values
    (`leg.biped_walk.blocks`)."""
    out = []
    for name, layout, per_side in blocks(muscles):
        causality = Causality.INPUT if name in INPUT_BLOCKS else Causality.OUTPUT
        for prefix in (f"{s}_" for s in SIDES) if per_side else ("",):
            out += [Variable(prefix + c, causality, unit=u) for c, u in zip(layout.columns, layout.units)]
    return tuple(out)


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
        self._muscles = scenario.used_muscles
        super().__init__(name, variables=biped_variables(self._muscles))
        self.scenario, self._known_force = scenario, known_force
        self.biped, self.gait, self.control = biped_models(scenario, muscle_defaults)
        self._reset(scenario.simulation.start_time)

    def _reset(self, t0: float) -> None:
        self.values.fill(0.0)
        self.controller = BipedController(self.biped, self.gait, self.control)
        c = self.biped.contact
        depth = (self.biped.total_mass * self.biped.leg.gravity / (4 * c.stiffness)) ** (1 / c.exponent)
        q0, qd0 = self.controller.initial_state(depth)
        self.simulator = BipedSimulator(self.biped, q0, qd0, substeps=self.scenario.biped.substeps)
        self.simulator.time = t0
        self.walk = BipedWalk(self.simulator, self.controller, self._muscles, self.values)
        self.walk.publish(t0, self._known_force(t0))
        self._start = self.values.copy()

    def initial(self, name: str) -> float:
        """The value of output `name` at the start time (the controller's first command)."""
        return float(self._start[self.index(name)])

    def initial_cable_positions(self) -> np.ndarray:
        """Motor cable references x0 (m) at the start time, shape (2, used muscles)."""
        at = self.walk.offsets["legs"]
        x_ref = self._start[at:at + 2 * LEG.size].reshape(2, LEG.size)[:, LEG.slice("x_ref")]
        return x_ref[:, [MUSCLES.index(m) for m in self._muscles]].copy()

    def setup(self, start_time: float, stop_time: float) -> None:
        self._reset(start_time)
        super().setup(start_time, stop_time)
        np.copyto(self.values, self._start)

    def step(self, time: float, step_size: float) -> None:
        end = time + step_size
        self.walk.step(step_size, end, self._known_force(end))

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
