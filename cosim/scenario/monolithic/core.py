"""What every monolithic system shares: the MotorDrive and Muscle equations of the scenario's
muscles (`Actuators`), the coupled state and right-hand side (`CoupledSystem`, the leg side
given by a subclass) and the piecewise integration with scipy's Radau (`integrate`), which
stops at the external force's breakpoints and at the controller's mode switches."""

from __future__ import annotations

import ctypes
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.integrate import Radau
from threadpoolctl import threadpool_limits

from cosim import progress
from cosim.cache import cache_dir
from cosim.engine.errors import CosimError
from cosim.engine.group import build
from cosim.errors import UserError
from cosim.toolchain import frontend, symbolic
from cosim.toolchain.builder import modelica_dir

from ..schema import Scenario
from ..system import drive_start_values, push_breakpoints

RELAXATIONS = (1.0, 10.0, 100.0)
"""A segment whose step size collapses goes on with the tolerances loosened by these factors."""
JAC_FACTOR = 1e-3
"""Largest difference step of the numerical Jacobian, relative to a state's scale (scipy's
grows tenfold per Jacobian for a state nothing depends on, such as an unspent i^2 t budget,
until it overflows)."""
SWITCH_RESOLUTION = 1e-12
"""Width (s) of the bracket a mode switch is located in."""


class MonolithicError(UserError):
    """A scenario the monolithic reference cannot integrate (exit code 1: the integration failed)."""

    exit_code = 1


class TimeSwitch(Exception):
    """The right-hand side found the controller leaving its mode at `time` (s): a switch that
    depends on time alone (the state held), located by `CoupledSystem.time_switch`."""

    def __init__(self, time: float) -> None:
        super().__init__(time)
        self.time = time


@dataclass(frozen=True)
class _Model:
    """One Modelica model as vectorised CasADi functions."""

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

MANY = """
/* {name} on n instances: instance k's input i at in[i] + k * in_size[i] (0: one for all),
   its output j at out[j] + k * out_size[j]. */
int {name}_many(long long int n, const double **in, const long long int *in_size, double **out,
                const long long int *out_size, long long int *iw, double *w) {{
    const double *arg[{n_in}];
    double *res[{n_out}];
    for (long long int k = 0; k < n; k++) {{
        for (int i = 0; i < {n_in}; i++) arg[i] = in[i] + k * in_size[i];
        for (int j = 0; j < {n_out}; j++) res[j] = out[j] + k * out_size[j];
        if ({name}(arg, res, iw, w, 0)) return 1;
    }}
    return 0;
}}
"""
"""The C loop that evaluates a generated CasADi function on many instances at once."""
FLAGS = ("-O2", "-std=c99", "-fPIC", "-shared")


class _Compiled:
    """A CasADi function generated as C (CasADi's code generator, as the FMUs' equations),
    compiled into the user cache (`cosim.engine.group.build`: once per source, flags and
    compiler) and called on many instances in one call (`MANY`): the CasADi virtual machine
    takes ~60 ns an instruction, the compiled code a few."""

    def __init__(self, function: ca.Function) -> None:
        name = function.name()
        self.n_in, self.n_out = function.n_in(), function.n_out()
        self.out_sizes = [function.numel_out(j) for j in range(self.n_out)]
        with tempfile.TemporaryDirectory(prefix="cosim-monolithic-") as scratch:
            generator = ca.CodeGenerator(f"{name}.c", {"with_header": False, "casadi_int": "long long int",
                                                       "casadi_real": "double"})
            generator.add(function)
            generator.generate(scratch + "/")
            source = Path(scratch) / f"{name}.c"
            source.write_text(source.read_text() + MANY.format(name=name, n_in=self.n_in, n_out=self.n_out))
            try:
                library = ctypes.CDLL(str(build(os.environ.get("CC", "gcc"), cache_dir(), source, FLAGS)))
            except (CosimError, OSError) as error:
                raise MonolithicError(f"compiling the drive and muscle equations: {error}") from None
        self._many = getattr(library, f"{name}_many")
        self._many.restype = ctypes.c_int
        self._iw = np.zeros(max(function.sz_iw(), 1), dtype=np.int64)
        self._w = np.zeros(max(function.sz_w(), 1))

    def __call__(self, n: int, inputs: Sequence[np.ndarray]) -> list[np.ndarray]:
        """The outputs (n, size) of n instances of the inputs (n, size) each (C order), or
        (size,) for one input of all."""
        inputs = [np.ascontiguousarray(a, dtype=float) for a in inputs]
        outputs = [np.empty((n, size)) for size in self.out_sizes]
        pointers = lambda arrays: (ctypes.c_void_p * len(arrays))(*[a.ctypes.data for a in arrays])  # noqa: E731
        sizes = lambda values: (ctypes.c_longlong * len(values))(*values)  # noqa: E731
        failed = self._many(ctypes.c_longlong(n), pointers(inputs), sizes([a.shape[1] if a.ndim == 2 else 0
                                                                           for a in inputs]),
                            pointers(outputs), sizes(self.out_sizes), self._iw.ctypes.data_as(ctypes.c_void_p),
                            self._w.ctypes.data_as(ctypes.c_void_p))
        if failed:
            raise MonolithicError("the drive and muscle equations failed to evaluate")
        return outputs


class Actuators:
    """The MotorDrive and the Muscle of each of n muscles, from the project's Modelica sources
    through the toolchain's front end (`symbolic.discretize`, their `derivatives` mapped over
    the muscles), with the parameter values the scenario gives the FMUs. Their states X are
    the drive states of every muscle, then the muscle states of every muscle (one muscle's
    together); each method takes them as columns (size, m), m states at once."""

    def __init__(self, scenario: Scenario) -> None:
        if scenario.fmus.drive is not None or scenario.fmus.muscle is not None:
            raise MonolithicError("the monolithic reference integrates the project's Modelica models; "
                                  "it cannot use explicit FMU files (fmus:)")
        self.scenario = scenario
        self.drive, self.muscle = _Model.load("MotorDrive"), _Model.load("Muscle")
        self.muscle_defaults = {v.name: v.start for v in self.muscle.numerics.model.variables}
        """The Muscle model's start values (the leg controller's static muscle law starts from them)."""
        d, mu = self.drive.numerics, self.muscle.numerics
        self.n_xd, self.n_xm = len(d.states), len(mu.states)
        self._function = self._coupled()
        self._compiled = _Compiled(self._function)
        self._parameters: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _coupled(self) -> ca.Function:
        """One drive and its muscle: (drive states, muscle states, (x_ref, v_ref), (x_joint,
        v_joint), drive parameters, muscle parameters, t) -> (their derivatives, the muscle's
        force f, the cable's position x and velocity v), the drive's x, v into the muscle, its
        f_motor back."""
        d, mu = self.drive.numerics, self.muscle.numerics
        ix, im = self.drive.names, self.muscle.names
        xd, xm = ca.SX.sym("xd", self.n_xd), ca.SX.sym("xm", self.n_xm)
        refs, joint, t = ca.SX.sym("refs", 2), ca.SX.sym("joint", 2), ca.SX.sym("t")
        pd, pm = ca.SX.sym("pd", len(d.parameters)), ca.SX.sym("pm", len(mu.parameters))
        u_d = [ca.SX(0)] * len(d.inputs)
        u_d[ix["x_ref"]], u_d[ix["v_ref"]] = refs[0], refs[1]
        z_d = d.derivatives(xd, ca.vertcat(*u_d), pd, t)[1]  # x, v depend on the states only
        u_m = [ca.SX(0)] * len(mu.inputs)
        u_m[im["x_motor"]], u_m[im["v_motor"]], u_m[im["x_joint"]], u_m[im["v_joint"]] = \
            z_d[ix["x"]], z_d[ix["v"]], joint[0], joint[1]
        dxm, z_m = mu.derivatives(xm, ca.vertcat(*u_m), pm, t)
        u_d[ix["f_load"]] = z_m[im["f_motor"]]
        dxd = d.derivatives(xd, ca.vertcat(*u_d), pd, t)[0]
        return ca.Function("actuator", [xd, xm, refs, joint, pd, pm, t], [dxd, dxm, z_m[im["f"]], z_d[[ix["x"], ix["v"]]]])

    def start(self, muscles: Sequence[str], x0: np.ndarray, joint: np.ndarray, t0: float) -> np.ndarray:
        """Initial states (size) of the drives of `muscles` (names, for their gains) with their
        cables at x0 (m, the FMUs' x_start), and of the muscles in equilibrium with them and
        with the joint-side motion `joint` (2, n: x_joint m, v_joint m/s), as the FMUs start."""
        d, mu = self.drive.numerics, self.muscle.numerics
        values = [drive_start_values(self.scenario, m, float(x)) for m, x in zip(muscles, x0)]
        self.n = n = len(values)
        self.size = n * (self.n_xd + self.n_xm)
        self.p_drive = np.column_stack([self.drive.vector(d.parameters, v) for v in values])
        self.p_muscle = np.column_stack([self.muscle.vector(mu.parameters, dict(self.scenario.muscle))] * n)
        xd = np.column_stack([self.drive.consistent_start(self.drive.vector(d.states, v), np.zeros(len(d.inputs)),
                                                          self.p_drive[:, k]) for k, v in enumerate(values)])
        cables = np.column_stack([np.array(self._function(xd[:, k], np.zeros(self.n_xm), np.zeros(2), np.zeros(2),
                                                          self.p_drive[:, k], self.p_muscle[:, k], t0)[3]).ravel()
                                  for k in range(n)])
        u_m = np.zeros((len(mu.inputs), n))
        im = self.muscle.names
        u_m[[im["x_motor"], im["v_motor"], im["x_joint"], im["v_joint"]]] = np.vstack([cables, joint])
        xm = np.column_stack([self.muscle.consistent_start(self.muscle.vector(mu.states, {}), u_m[:, k],
                                                           self.p_muscle[:, k]) for k in range(n)])
        return np.concatenate([xd.ravel(order="F"), xm.ravel(order="F")])

    def evaluate(self, t: float, X: np.ndarray, refs: np.ndarray, joint: np.ndarray):
        """(dX/dt (size, m), muscle forces f (N, (n, m)), drive cable positions x (m, (n, m)))
        at the states X (size, m) under the cable references `refs` (2, n, m: x_ref m, v_ref
        m/s) and the joint-side motion `joint` (2, n, m: x_joint m, v_joint m/s)."""
        n, m, a = self.n, X.shape[1], self.n * self.n_xd
        if m not in self._parameters:
            self._parameters[m] = np.repeat(self.p_drive.T, m, axis=0), np.repeat(self.p_muscle.T, m, axis=0)
        # instance k m + j: muscle k in state j
        instances = lambda A, size: A.reshape(n, size, m).transpose(0, 2, 1).reshape(n * m, size)  # noqa: E731
        dxd, dxm, forces, cables = self._compiled(n * m, [
            instances(X[:a], self.n_xd), instances(X[a:], self.n_xm), refs.reshape(2, n * m).T,
            joint.reshape(2, n * m).T, *self._parameters[m], np.array([t])])
        columns = lambda A, size: A.reshape(n, m, size).transpose(0, 2, 1).reshape(n * size, m)  # noqa: E731
        dX = np.concatenate([columns(dxd, self.n_xd), columns(dxm, self.n_xm)])
        return dX, forces.reshape(n, m), cables[:, 0].reshape(n, m)


class CoupledSystem:
    """State Y = [leg state (n_leg) | actuator states (`Actuators`)]. A subclass gives the leg
    side: `leg_inputs` (the controller's cable references and the joint-side motion of a leg
    state) and `leg_derivative` (the leg's dynamics under the muscle forces), `leg_signals`,
    and, if its controller has modes, `switch_within`, `time_switch` and `take_switch`."""

    RTOL = 1e-10
    """The relative tolerance of the reference by default (README "Accuracy and speed": the
    reference's own convergence)."""

    def __init__(self, scenario: Scenario, actuators: Actuators, y_leg: np.ndarray, tags: Sequence[str],
                 muscles: Sequence[str], x0: np.ndarray) -> None:
        """`tags`: each muscle's suffix of its drive_/muscle_ component names; `muscles`: its
        name; x0: its cable's start position (m)."""
        self.scenario, self.actuators, self.tags = scenario, actuators, tuple(tags)
        self.n_leg = len(y_leg)
        t0 = scenario.simulation.start_time
        joint = self.leg_inputs(t0, y_leg)[1]
        self.y0 = np.concatenate([y_leg, actuators.start(muscles, x0, joint, t0)])

    def leg_inputs(self, t: float, y_leg: np.ndarray, check: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(cable references (2, n: x_ref m, v_ref m/s), joint-side motion (2, n: x_joint m,
        v_joint m/s)) at time t (s) and leg state y_leg; `check`: raise TimeSwitch if the
        controller leaves its mode there."""
        raise NotImplementedError

    def leg_derivative(self, t: float, y_leg: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """d y_leg / dt under the muscle forces (N, n)."""
        raise NotImplementedError

    def leg_signals(self, t: float, y_leg: np.ndarray) -> dict[str, float]:
        """The leg's recorded signals, named like the co-simulation's columns."""
        raise NotImplementedError

    def breakpoints(self) -> list[float]:
        """Times (s) the right-hand side jumps or kinks at, whatever the state."""
        return push_breakpoints(self.scenario)

    def switch_within(self, t0: float, t1: float, y_of: Callable[[float], np.ndarray]) -> tuple[float, float] | None:
        """A switch of the controller's mode in (t0, t1] (s) along the solution y_of(t): the
        bracket (t_a, t_b) it lies in, SWITCH_RESOLUTION wide, or None. No modes here."""
        return None

    def time_switch(self, t0: float, t1: float, y: np.ndarray) -> tuple[float, float]:
        """The bracket of the TimeSwitch between t0 (none yet) and t1 (s) at the state y."""
        raise NotImplementedError

    def take_switch(self, t_a: float, y_a: np.ndarray, t_b: float, y_b: np.ndarray) -> None:
        """Enter the controller's next mode across the bracket [t_a, t_b]."""
        raise NotImplementedError

    def split(self, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return Y[:self.n_leg], Y[self.n_leg:]

    def evaluate(self, t: float, Y: np.ndarray, check: bool = True):
        """(dY/dt, muscle forces f (N, n per column), drive cable positions (m, n per column))
        at time t (s) for the state Y (one, or m as the columns of (size, m)). The controller
        runs once per distinct leg state (a numerical Jacobian perturbs most columns in the
        actuators only)."""
        columns = Y.reshape(len(Y), -1)
        legs, X = self.split(columns)
        m, n = columns.shape[1], self.actuators.n
        refs, joint = np.empty((2, n, m)), np.empty((2, n, m))
        seen: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        for j in range(m):
            key = legs[:, j].tobytes()
            if key not in seen:
                seen[key] = self.leg_inputs(t, legs[:, j], check)
            refs[:, :, j], joint[:, :, j] = seen[key]
        dX, forces, cables = self.actuators.evaluate(t, X, refs, joint)
        d_legs = np.column_stack([self.leg_derivative(t, legs[:, j], forces[:, j]) for j in range(m)])
        dY = np.concatenate([d_legs, dX])
        return (dY.ravel() if Y.ndim == 1 else dY), forces, cables

    def signals(self, t: float, y: np.ndarray) -> dict[str, float]:
        _, forces, cables = self.evaluate(t, y, check=False)
        out = self.leg_signals(t, self.split(y)[0])
        for k, tag in enumerate(self.tags):
            out[f"muscle_{tag}.f"] = float(forces[k, 0])
            out[f"drive_{tag}.x"] = float(cables[k, 0])
        return out


def bisect(t0: float, t1: float, changed: Callable[[float], bool]) -> tuple[float, float]:
    """(t_a, t_b), SWITCH_RESOLUTION apart, with changed(t_a) false and changed(t_b) true,
    from changed(t0) false and changed(t1) true."""
    while t1 - t0 > SWITCH_RESOLUTION:
        middle = 0.5 * (t0 + t1)
        if changed(middle):
            t1 = middle
        else:
            t0 = middle
    return t0, t1


class _Integration:
    """Radau over one segment after another (`advance`), recording the signals at `times`."""

    def __init__(self, system: CoupledSystem, times: np.ndarray, rtol: float, atol: float, bar) -> None:
        self.system, self.times, self.rtol, self.atol, self.bar = system, times, rtol, atol, bar
        self.start = system.scenario.simulation.start_time
        self.rows: list[dict] = []
        self.loosest = rtol  # the loosest relative tolerance a segment needed

    def rhs(self, t: float, Y: np.ndarray) -> np.ndarray:
        bar = self.bar
        if t - self.start - bar.n > 1e-3 * bar.total:
            bar.update(t - self.start - bar.n)
        return self.system.evaluate(t, Y)[0]

    def record(self, stop: float, y_of: Callable[[float], np.ndarray]) -> None:
        """Rows at the times before `stop` (s) not recorded yet, from the solution y_of."""
        while len(self.rows) < len(self.times) and self.times[len(self.rows)] < stop:
            t = float(self.times[len(self.rows)])
            self.rows.append({"time": t, **self.system.signals(t, y_of(t))})

    def advance(self, t: float, y: np.ndarray, end: float) -> tuple[float, np.ndarray]:
        """From (t, y) to `end` (s) or past the controller's first mode switch: (time, state)."""
        system, relax, due = self.system, 0, None
        while True:
            factor = RELAXATIONS[relax]
            solver = Radau(self.rhs, t, y, due[0] if due else end, rtol=self.rtol * factor,
                           atol=self.atol * factor, vectorized=True)
            try:
                while solver.status == "running":
                    t_old = solver.t
                    message = solver.step()
                    if solver.status == "failed":
                        break
                    if solver.jac_factor is not None:  # scipy's difference steps grow without bound for a
                        np.minimum(solver.jac_factor, JAC_FACTOR, out=solver.jac_factor)  # state nothing reads
                    dense = solver.dense_output()
                    bracket = system.switch_within(t_old, solver.t, dense)
                    self.record(bracket[0] if bracket else solver.t, dense)
                    if bracket:
                        self.loosest = max(self.loosest, self.rtol * factor)
                        t_a, t_b = bracket
                        system.take_switch(t_a, dense(t_a), t_b, dense(t_b))
                        return t_b, dense(t_b)
            except TimeSwitch as switch:
                due = system.time_switch(solver.t, switch.time, solver.y)
                t, y = solver.t, solver.y
                continue
            if solver.status == "finished":
                self.loosest = max(self.loosest, self.rtol * factor)
                if due:  # integrated up to the time switch: take it
                    system.take_switch(due[0], solver.y, due[1], solver.y)
                    return due[1], solver.y
                return end, solver.y
            t, y, relax = solver.t, solver.y, relax + 1  # the step size collapsed: loosen from here
            if relax == len(RELAXATIONS):
                raise MonolithicError(f"the monolithic integration failed at {t:.6g} s: {message}")


def integrate(system: CoupledSystem, times: np.ndarray, rtol: float, atol: float) -> tuple[list[dict], float]:
    """(rows of `system.signals` at `times` (s, increasing, within the run), the loosest
    relative tolerance a segment needed): piecewise between the system's breakpoints, each
    piece cut again at the controller's mode switches; its progress (`cosim.progress.bar`)
    follows the integrator's time."""
    sim = system.scenario.simulation
    inner = sorted(t for t in set(system.breakpoints()) if sim.start_time < t < sim.stop_time)
    pieces = [sim.start_time, *inner, sim.stop_time]
    y = system.y0
    # One BLAS thread: the factorisations are small, and OpenBLAS's threads spin on a busy machine.
    with progress.bar(sim.stop_time - sim.start_time, "monolithic", "s simulated") as bar, threadpool_limits(1, "blas"):
        run = _Integration(system, np.asarray(times, dtype=float), rtol, atol, bar)
        for a, b in zip(pieces[:-1], pieces[1:]):
            t = a
            while t < b:
                t, y = run.advance(t, y, b)
        run.record(np.inf, lambda _: y)
    return run.rows, run.loosest
