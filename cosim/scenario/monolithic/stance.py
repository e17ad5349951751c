"""The paper's stance leg as a monolithic system: the leg's own dynamics
(`leg.Simulator.derivative`) and its controller (`leg.Controller`, one stance leg, no phase
switches) evaluated continuously."""

from __future__ import annotations

import numpy as np

from cosim.leg import MUSCLES
from cosim.leg.params import JOINT_NAMES

from ..schema import Scenario
from ..system import LegComponent, muscle_tag, push_breakpoints, push_force
from .core import Actuators, CoupledSystem


class StanceSystem(CoupledSystem):
    """Y = [leg state (`leg.Simulator.y`) | drives and muscles of the used muscles]."""

    def __init__(self, scenario: Scenario) -> None:
        actuators = Actuators(scenario)
        leg = LegComponent(scenario, actuators.muscle_defaults)
        self.simulator, self.controller = leg.simulator, leg.controller
        self.used = [MUSCLES.index(m) for m in scenario.used_muscles]
        super().__init__(scenario, actuators, self.simulator.y.copy(),
                         [muscle_tag(scenario, 0, m) for m in scenario.used_muscles], scenario.used_muscles,
                         leg.initial_cable_positions()[0])

    def breakpoints(self) -> list[float]:
        """The force's breakpoints, and one rate_step before and after each: there the
        controller's force-rate estimate (a central difference over rate_step) jumps."""
        rate = self.controller.control.rate_step
        return [t + d for t in push_breakpoints(self.scenario) for d in (-rate, 0.0, rate)]

    def leg_inputs(self, t: float, y_leg: np.ndarray, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        self.simulator.y = y_leg
        command = self.controller(t, self.simulator.legs)[0]
        x_joint, v_joint = self.simulator.muscle_displacement()
        refs = np.vstack([command.motor_position[self.used], command.motor_velocity[self.used]])
        return refs, np.vstack([x_joint[0][self.used], v_joint[0][self.used]])

    def leg_derivative(self, t: float, y_leg: np.ndarray, forces: np.ndarray) -> np.ndarray:
        per_muscle = np.zeros((1, 9))
        per_muscle[0, self.used] = forces
        return self.simulator.derivative(y_leg, per_muscle, push_force(self.scenario, t))

    def leg_signals(self, t: float, y_leg: np.ndarray) -> dict[str, float]:
        self.simulator.y = y_leg
        hip, q = self.simulator.hip[0], self.simulator.legs[0].q
        return {"leg.hip_x": float(hip[0]), "leg.hip_z": float(hip[1]),
                **{f"leg.q_{j}": float(q[i]) for i, j in enumerate(JOINT_NAMES)}}
