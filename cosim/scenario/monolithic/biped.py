"""The biped walking (`leg: walking`) as a monolithic system: the plant's continuous dynamics
(`BipedSimulator.derivative`: the body tree, Hunt-Crossley heel and toe contact with friction,
end stops) under the joint torques of the muscle forces (tau = M f per leg, as the
co-simulation's `BipedComponent`), and the `BipedController` evaluated continuously.

The controller's memory (`BipedController.state`, layout `STATE`) has modes: touchdown and
lift-off switch it, from the feet's measured normal forces or on time (the end of the double
support), and the next foothold follows the capture point until 60 % of the swing and is held
from there. Within a segment of the integration the memory is held (set back before every
evaluation of the controller), and the right-hand side passes the controller normal forces
that cannot switch it (the swing foot unloaded in single support, the trailing foot loaded in
double support; the commands depend on the forces through the switches only), so it stays
smooth across a touchdown. After each accepted step the controller is evaluated on the
measured forces, and a switch is bisected in time on the step's dense output. A switch those
forces cannot prevent (the end of the double support, the foothold's hold) depends on time
alone: the right-hand side raises TimeSwitch, and the switch is bisected with the state held.
The next mode is entered by evaluating the controller from the held memory just before the
switch's bracket and then just after it, as the co-simulation's component evaluates it once
per communication step."""

from __future__ import annotations

import numpy as np

from cosim.leg import MUSCLES, OBSERVATION, moment_arms
from cosim.leg.biped_control import LEG, ROBOT, STATE
from cosim.leg.params import JOINT_NAMES

from ..biped import SIDES, BipedComponent
from ..schema import Scenario
from ..system import muscle_tag, push_force
from .core import Actuators, CoupledSystem, TimeSwitch, bisect

FOOTHOLD, STANCE, DOUBLE, STEP = (STATE.offset(n) for n in ("foothold", "stance_leg", "double", "step"))
UNLOADED, LOADED = 0.0, 1e9
"""Normal forces (N) no touchdown and no lift-off can be measured from."""
X_REF, V_REF, FZ = LEG.slice("x_ref"), LEG.slice("v_ref"), OBSERVATION.slice("fz")


class BipedSystem(CoupledSystem):
    """Y = [plant state (q, qd: `BipedSimulator.y`) | drives and muscles, left leg's then right's]."""

    RTOL = 1e-4
    """18 muscles that go slack and tense (their pull-only forces jump) and 36 current-limited
    drives: a tighter solve costs far more (at 1e-5 one crawled for minutes through 2 ms of the
    walk), for differences far below the co-simulation's errors (README)."""

    def __init__(self, scenario: Scenario) -> None:
        self.scenario, actuators = scenario, Actuators(scenario)
        component = BipedComponent(scenario, actuators.muscle_defaults, self.known_force)
        self.plant, self.controller = component.simulator, component.controller
        self.arms = moment_arms(component.biped.leg.r)
        self.used = np.array([MUSCLES.index(m) for m in scenario.used_muscles], dtype=np.intp)
        self.robot, self.commands = np.zeros(ROBOT.size), np.zeros((2, LEG.size))
        self._probe_robot, self._probe_commands = np.zeros(ROBOT.size), np.zeros((2, LEG.size))
        self._held = np.arange(STATE.size) != FOOTHOLD  # the fields a switch changes
        y0, t0 = self.plant.y.copy(), scenario.simulation.start_time
        self._enter(self.controller.state.copy(), t0, y0)
        super().__init__(scenario, actuators, y0, [muscle_tag(scenario, leg, m) for leg in range(2)
                                                   for m in scenario.used_muscles],
                         list(scenario.used_muscles) * 2, component.initial_cable_positions().ravel())

    def known_force(self, t: float) -> tuple[float, float]:
        """The pushes the controller compensates (N)."""
        return push_force(self.scenario, t, compensated_only=True)

    def _measured(self, y_leg: np.ndarray) -> np.ndarray:
        """The feet's normal forces (N, left and right) at the plant state y_leg."""
        self.plant.y[:] = y_leg
        return self.plant.observe()[FZ].copy()

    def _command(self, t: float, y_leg: np.ndarray, forces: np.ndarray, memory: np.ndarray, robot, commands) -> None:
        """The controller at time t (s) from `memory`, into robot and commands (its memory
        after it in `controller.state`)."""
        self.controller.state[:] = memory
        self.controller.commands_into(t, y_leg[:9], y_leg[9:], forces, self.known_force(t), robot, commands)

    def _tracks(self, t: float, y_leg: np.ndarray, forces: np.ndarray, moved: bool) -> bool:
        """Whether the controller sets the foothold at (t, y_leg) whatever it held (`moved`:
        it changed the held one)."""
        if moved:
            return True
        probe = self.memory.copy()
        probe[FOOTHOLD] += 1.0
        self._command(t, y_leg, forces, probe, self._probe_robot, self._probe_commands)
        return self.controller.state[FOOTHOLD] == self.memory[FOOTHOLD]

    def _leaves_mode(self, t: float, y_leg: np.ndarray, forces: np.ndarray) -> bool:
        """Whether the controller at (t, y_leg) under these normal forces leaves the held
        mode: a switch (a memory field but the foothold changes), or the foothold starts or
        stops following the capture point. Its commands are left in robot, commands."""
        self._command(t, y_leg, forces, self.memory, self.robot, self.commands)
        moved = self.controller.state != self.memory
        if moved[self._held].any():
            return True
        if not self.tracking:  # held: it starts following only through a switch
            return bool(moved[FOOTHOLD])
        return not self._tracks(t, y_leg, forces, bool(moved[FOOTHOLD]))

    def _enter(self, memory: np.ndarray, t: float, y_leg: np.ndarray) -> None:
        """Hold `memory` from time t (s) on."""
        self.memory = memory
        self.neutral = np.zeros(2)
        swing = 1 - int(memory[STANCE])
        self.neutral[swing] = LOADED if memory[DOUBLE] > 0.0 else UNLOADED
        self._command(t, y_leg, self.neutral, memory, self.robot, self.commands)
        self.tracking = self._tracks(t, y_leg, self.neutral, bool(self.controller.state[FOOTHOLD] != memory[FOOTHOLD]))

    def leg_inputs(self, t: float, y_leg: np.ndarray, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        if self._leaves_mode(t, y_leg, self.neutral) and check:
            raise TimeSwitch(t)
        c, u = self.commands, self.used
        refs = np.vstack([c[:, X_REF][:, u].ravel(), c[:, V_REF][:, u].ravel()])
        q, qd = y_leg[3:9].reshape(2, 3), y_leg[12:18].reshape(2, 3)
        return refs, np.vstack([(q @ self.arms)[:, u].ravel(), (qd @ self.arms)[:, u].ravel()])

    def leg_derivative(self, t: float, y_leg: np.ndarray, forces: np.ndarray) -> np.ndarray:
        per_muscle = np.zeros((2, 9))
        per_muscle[:, self.used] = forces.reshape(2, -1)
        tau = (per_muscle @ self.arms.T).ravel()
        return self.plant.derivative(y_leg, tau, push_force(self.scenario, t))

    def switch_within(self, t0, t1, y_of):
        def changed(t: float) -> bool:
            y = y_of(t)[:self.n_leg]
            return self._leaves_mode(t, y, self._measured(y))

        return bisect(t0, t1, changed) if changed(t1) else None

    def time_switch(self, t0, t1, y):
        return bisect(t0, t1, lambda t: self._leaves_mode(t, y[:self.n_leg], self.neutral))

    def take_switch(self, t_a, y_a, t_b, y_b) -> None:
        memory = self.memory
        for t, y in ((t_a, y_a[:self.n_leg]), (t_b, y_b[:self.n_leg])):
            self._command(t, y, self._measured(y), memory, self.robot, self.commands)
            memory = self.controller.state.copy()
        self._enter(memory, t_b, y_b[:self.n_leg])

    def leg_signals(self, t: float, y_leg: np.ndarray) -> dict[str, float]:
        fz = self._measured(y_leg)
        out = {"leg.hip_x": float(y_leg[0]), "leg.hip_z": float(y_leg[1]), "leg.pitch": float(y_leg[2])}
        for leg, side in enumerate(SIDES):
            out.update({f"leg.{side}_q_{j}": float(y_leg[3 + 3 * leg + i]) for i, j in enumerate(JOINT_NAMES)})
        out.update({"leg.fz_L": float(fz[0]), "leg.fz_R": float(fz[1]), "leg.step": float(self.memory[STEP])})
        return out
