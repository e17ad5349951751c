"""Monolithic reference: the whole coupled system of a scenario integrated as ONE stiff ODE.

Same equations as the co-simulation: the leg's own dynamics (`leg.Simulator.derivative`),
its controller (`leg.Controller`, evaluated continuously instead of once per communication
step), and the MotorDrive and Muscle equations compiled from the same Modelica sources by
the same front end (`cosim.toolchain.symbolic`, their `derivatives` functions), with the
parameter values the scenario gives the FMUs. scipy's Radau integrates it with tight
tolerances, piecewise between the jumps of the external force. As the communication step h
goes to zero a co-simulation converges to this solution, which makes it the yardstick of
`cosim convergence`.

Only the stance leg (one leg, no phase switches) is supported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from cosim import progress
from cosim.errors import UserError
from cosim.leg import MUSCLES
from cosim.toolchain import frontend, symbolic
from cosim.toolchain.builder import modelica_dir

from .schema import Scenario
from .system import LegComponent, drive_start_values, muscle_tag, push_breakpoints, push_force

# A piece whose solve stalls is retried with the tolerances loosened by these factors.
RELAXATIONS = (1.0, 10.0, 100.0)

# Signals the reference provides, named like the co-simulation's columns.
LEG_SIGNALS = ("hip_x", "hip_z", "q_hip", "q_knee", "q_ankle")


class MonolithicError(UserError):
    """A scenario the monolithic reference cannot integrate (exit code 1: the integration failed)."""

    exit_code = 1


@dataclass(frozen=True)
class _Model:
    """One Modelica model as vectorised CasADi functions over all muscles."""

    numerics: symbolic.ModelNumerics
    names: dict[str, int]  # variable name -> position in its kind's vector

    @classmethod
    def load(cls, name: str) -> "_Model":
        numerics = symbolic.discretize(frontend.load(modelica_dir() / f"{name}.mo"))
        if numerics.derivatives is None:
            raise MonolithicError(f"{name}: its equations are not affine in the derivatives")
        variables = numerics.model.variables
        names = {}
        for group in (numerics.states, numerics.algebraics, numerics.inputs, numerics.parameters):
            names.update({variables[index].name: position for position, index in enumerate(group)})
        return cls(numerics, names)

    def vector(self, group: tuple[int, ...], values: dict[str, float]) -> np.ndarray:
        """Start values of a variable group with ``values`` overriding them by name."""
        variables = self.numerics.model.variables
        return np.array([values.get(variables[i].name, variables[i].start) for i in group])

    def consistent_start(self, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """States after initialisation: free states solved from the initial equations (Newton)."""
        numerics = self.numerics
        n_x, n_zr = len(numerics.states), len(numerics.implicit)
        v = np.zeros(n_x + n_zr + len(numerics.free_states))
        v[n_x + n_zr:] = x[list(numerics.free_states)]
        for _ in range(50):
            residual, jacobian = (np.array(a, dtype=float) for a in numerics.init(v, x, u, p, 0.0))
            delta = np.linalg.solve(jacobian, -residual.ravel())
            v += delta
            if np.max(np.abs(delta)) <= 1e-14 * (1.0 + np.max(np.abs(v))):
                break
        x = x.copy()
        x[list(numerics.free_states)] = v[n_x + n_zr:]
        return x


class MonolithicSystem:
    """State Y = [leg state | drive states of every muscle | muscle states of every muscle]."""

    def __init__(self, scenario: Scenario):
        if scenario.legs != 1:
            raise MonolithicError("the monolithic reference supports the stance leg only (leg: stance)")
        if scenario.fmus.drive is not None or scenario.fmus.muscle is not None:
            raise MonolithicError("the monolithic reference integrates the project's Modelica models; "
                                  "it cannot use explicit FMU files (fmus:)")
        self.scenario = scenario
        self.drive, self.muscle = _Model.load("MotorDrive"), _Model.load("Muscle")
        self.leg = LegComponent(scenario, {v.name: v.start for v in self.muscle.numerics.model.variables})
        self.simulator, self.controller = self.leg.simulator, self.leg.controller
        self.used = [MUSCLES.index(m) for m in scenario.used_muscles]
        n = len(self.used)
        x0 = self.leg.initial_cable_positions()[0]
        drive_values = [drive_start_values(scenario, m, float(x0[k])) for k, m in enumerate(scenario.used_muscles)]
        d, mu = self.drive.numerics, self.muscle.numerics
        self.p_drive = np.column_stack([self.drive.vector(d.parameters, v) for v in drive_values])
        self.p_muscle = np.column_stack([self.muscle.vector(mu.parameters, dict(scenario.muscle))] * n)
        self.drive_fn = d.derivatives.map(n)
        self.muscle_fn = mu.derivatives.map(n)
        self.n, self.n_leg = n, len(self.simulator.y)
        self.n_xd, self.n_xm = len(d.states), len(mu.states)
        ix = self.drive.names
        self.drive_inputs = [ix["x_ref"], ix["v_ref"], ix["f_load"]]
        self.drive_x, self.drive_v = ix["x"], ix["v"]
        im = self.muscle.names
        self.muscle_inputs = [im["x_motor"], im["v_motor"], im["x_joint"], im["v_joint"]]
        self.muscle_f, self.muscle_f_motor = im["f"], im["f_motor"]
        self.y0 = self._initial_state(drive_values)

    def _initial_state(self, drive_values: list[dict]) -> np.ndarray:
        t0 = self.scenario.simulation.start_time
        _, joint, _ = self._leg_side(t0, self.simulator.y)
        d, mu = self.drive.numerics, self.muscle.numerics
        u_d = np.zeros(len(d.inputs))
        xd = np.column_stack([self.drive.consistent_start(self.drive.vector(d.states, v), u_d, self.p_drive[:, k])
                              for k, v in enumerate(drive_values)])
        z_d = np.array(self.drive_fn(xd, np.zeros((len(d.inputs), self.n)), self.p_drive, t0)[1])
        u_m = np.zeros((len(mu.inputs), self.n))
        u_m[self.muscle_inputs] = np.vstack([z_d[self.drive_x], z_d[self.drive_v], joint])
        x_m = np.column_stack([self.muscle.consistent_start(self.muscle.vector(mu.states, {}), u_m[:, k],
                                                            self.p_muscle[:, k]) for k in range(self.n)])
        return np.concatenate([self.simulator.y, xd.ravel(order="F"), x_m.ravel(order="F")])

    def _leg_side(self, t: float, y_leg: np.ndarray):
        """Controller references (x_ref, v_ref per muscle), joint-side motion, leg states."""
        self.simulator.y = y_leg
        legs = self.simulator.legs
        command = self.controller(t, legs)[0]
        x_joint, v_joint = self.simulator.muscle_displacement()
        refs = np.vstack([command.motor_position[self.used], command.motor_velocity[self.used]])
        return refs, np.vstack([x_joint[0][self.used], v_joint[0][self.used]]), legs

    def split(self, y: np.ndarray):
        a, b = self.n_leg, self.n_leg + self.n_xd * self.n
        return y[:a], y[a:b].reshape(self.n_xd, self.n, order="F"), y[b:].reshape(self.n_xm, self.n, order="F")

    def evaluate(self, t: float, y: np.ndarray):
        """(dY/dt, muscle forces f (N), drive cable positions (m)) at time t."""
        y_leg, xd, xm = self.split(y)
        refs, joint, _ = self._leg_side(t, y_leg)
        d, mu = self.drive.numerics, self.muscle.numerics
        u_d = np.zeros((len(d.inputs), self.n))
        u_d[self.drive_inputs[:2]] = refs
        z_d = np.array(self.drive_fn(xd, u_d, self.p_drive, t)[1])       # x, v depend on states only
        u_m = np.zeros((len(mu.inputs), self.n))
        u_m[self.muscle_inputs] = np.vstack([z_d[self.drive_x], z_d[self.drive_v], joint])
        dxm, z_m = (np.array(a) for a in self.muscle_fn(xm, u_m, self.p_muscle, t))
        u_d[self.drive_inputs[2]] = z_m[self.muscle_f_motor]
        dxd = np.array(self.drive_fn(xd, u_d, self.p_drive, t)[0])
        forces = np.zeros((1, 9))
        forces[0, self.used] = z_m[self.muscle_f]
        dy_leg = self.simulator.derivative(y_leg, forces, push_force(self.scenario, t))
        return np.concatenate([dy_leg, dxd.ravel(order="F"), dxm.ravel(order="F")]), z_m[self.muscle_f], z_d[self.drive_x]

    def signals(self, t: float, y: np.ndarray) -> dict[str, np.ndarray | float]:
        _, forces, cables = self.evaluate(t, y)
        self.simulator.y = self.split(y)[0]
        state = self.simulator.legs[0]
        hip = self.simulator.hip[0]
        out = {"leg.hip_x": hip[0], "leg.hip_z": hip[1]}
        out.update({f"leg.q_{j}": state.q[i] for i, j in enumerate(("hip", "knee", "ankle"))})
        for k, m in enumerate(self.scenario.used_muscles):
            tag = muscle_tag(self.scenario, 0, m)
            out[f"muscle_{tag}.f"] = forces[k]
            out[f"drive_{tag}.x"] = cables[k]
        return out


def grid(scenario: Scenario, step: float) -> np.ndarray:
    """The times start + k * step up to the stop time, s."""
    sim = scenario.simulation
    return sim.start_time + step * np.arange(round((sim.stop_time - sim.start_time) / step) + 1)


def simulate(scenario: Scenario, times: np.ndarray, rtol: float = 1e-10, atol: float = 1e-12) -> pd.DataFrame:
    """The monolithic solution at ``times`` (s, increasing, within the run), as a results
    table; its progress (`cosim.progress.bar`) follows the integrator's time."""
    system = MonolithicSystem(scenario)
    sim = scenario.simulation
    times = np.asarray(times, dtype=float)
    # The force jumps at its breakpoints; the controller's force-rate estimate (a central
    # difference over rate_step) jumps one rate_step before and after them.
    rate = system.controller.control.rate_step
    jumps = {t + d for t in push_breakpoints(scenario) for d in (-rate, 0.0, rate)}
    pieces = [sim.start_time] + sorted(t for t in jumps if sim.start_time < t < sim.stop_time) + [sim.stop_time]
    y, rows, loosest = system.y0, [], rtol
    bar = progress.bar(sim.stop_time - sim.start_time, "monolithic", "s simulated")

    def rhs(t, yy):
        if t - sim.start_time - bar.n > 1e-3 * bar.total:
            bar.update(t - sim.start_time - bar.n)
        return system.evaluate(t, yy)[0]

    with bar:
        for a, b in zip(pieces[:-1], pieces[1:]):
            inside = times[(times >= a) & (times < b)]
            t_eval = np.append(inside, b)
            for relax in RELAXATIONS:  # the distribution's active-set switches can stall a tight solve
                solution = solve_ivp(rhs, (a, b), y, method="Radau",
                                     t_eval=t_eval, rtol=rtol * relax, atol=atol * relax)
                if solution.success:
                    loosest = max(loosest, rtol * relax)
                    break
            else:
                raise MonolithicError(f"the monolithic integration failed in [{a:.6g}, {b:.6g}] s: {solution.message}")
            for k, t in enumerate(solution.t[:-1]):
                rows.append({"time": t, **system.signals(t, solution.y[:, k])})
            y = solution.y[:, -1]
    if times[-1] == sim.stop_time:
        rows.append({"time": sim.stop_time, **system.signals(sim.stop_time, y)})
    table = pd.DataFrame(rows)
    table.attrs["rtol"] = loosest  # the loosest relative tolerance a piece needed
    return table
