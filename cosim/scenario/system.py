"""Scenario -> engine System: the leg (Python) and one MotorDrive + one Muscle FMU per muscle.

Component names: ``leg``; ``drive_<m>`` and ``muscle_<m>`` (stance) or
``drive_<side>_<m>`` / ``muscle_<side>_<m>`` (walking, side = left | right; leg 0 = left
stands first). Leg variables: stance names as listed in ``LegComponent``; walking prefixes
every per-leg name with ``<side>_`` (``left_q_knee``, ``right_x_ref_e5``).

Connections, per muscle m:
  leg.x_ref_m, leg.v_ref_m -> drive_m.x_ref, drive_m.v_ref   (controller -> motor reference)
  drive_m.x, drive_m.v     -> muscle_m.x_motor, v_motor        (cable take-up)
  leg.x_joint_m, v_joint_m -> muscle_m.x_joint, v_joint        (M^T q, M^T qdot)
  muscle_m.f               -> leg.f_m                          (force on the joint side)
  muscle_m.f_motor         -> drive_m.f_load                   (cable tension on the drum)
The external force inputs leg.F_ext_x / F_ext_z are driven by engine events only.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from cosim.engine import (
    ConnectionCheckError,
    Connection,
    FmuComponent,
    FmuFileError,
    PythonComponent,
    Ramp,
    SetValue,
    System,
    Variable,
)
from cosim.engine.variables import Causality
from cosim.errors import UserError
from cosim.leg import (
    MUSCLES,
    ControlParameters,
    Controller,
    DistributionParameters,
    GaitParameters,
    LegParameters,
    MuscleParameters,
    Phase,
    Simulator,
    UnreachableError,
    base_reaction,
    chain,
    moment_arms,
)
from cosim.leg.biped_walk import INPUTS, SIDES
from cosim.leg.controller import COMMAND
from cosim.leg.kinematics import JOINTS
from cosim.leg.layout import Field, Layout
from cosim.leg.muscles import TORQUES, force_inputs
from cosim.leg.params import JOINT_NAMES
from cosim.leg.simulator import HIP, OBSERVED
from cosim.leg.stiffness_control import StiffnessControl, StiffnessControlParameters
from cosim.leg.trajectory import hip_position as planned_hip_position

from .biped import BipedComponent, biped_default_outputs
from .numerics import numerical_warnings
from .quantities import UnitMismatch, magnitude, pint_unit
from .schema import GAIN_SI, Scenario
from .systems import engine_algorithm



class ModelError(UserError):
    """A scenario entry that does not fit the models; `path` is its YAML key path."""

    exit_code = 2

    def __init__(self, path: tuple, message: str) -> None:
        super().__init__(message)
        self.path = path
        self.message = message


# -- names -----------------------------------------------------------------------------------


def leg_prefix(scenario: Scenario, leg: int) -> str:
    return "" if scenario.legs == 1 else f"{SIDES[leg]}_"


def muscle_tag(scenario: Scenario, leg: int, muscle: str) -> str:
    """'e2' (stance) or 'left_e2' (walking): the suffix of drive_/muscle_ component names."""
    return f"{leg_prefix(scenario, leg)}{muscle}"


def driven_joints(scenario: Scenario) -> tuple[str, ...]:
    """The joints with a JointDrive of their own (actuation: conventional): the stance
    chain's (ankle, knee); none for muscle actuations."""
    if scenario.actuation != "conventional":
        return ()
    return tuple(JOINT_NAMES[j] for j in JOINTS[Phase.STANCE])


STANCE_BODY = Layout([
    *HIP.fields, Field("hip_x_planned", "m"), Field("hip_z_planned", "m"), Field("F_known_x", "N"),
    Field("F_known_z", "N"), Field("stance_leg", "1"),
    Field("hip_deviation", "m", description="distance of the hip from its plan")])
"""The stance leg's body row: the hip (`leg.simulator.HIP`) and its plan, the known
(compensated) force and the stance leg's index (0)."""
ANKLE = Layout([
    Field("ankle_Fx", "N", description="the pinned ankle's constraint force, the ground on the leg"),
    Field("ankle_Fz", "N"),
    Field("cop_x", "m", description="centre of pressure a flat foot would need; NaN while it would pull"),
    Field("cop_margin", "m", description="its distance inside the foot (< 0 outside)"),
    Field("friction_demand", "1", description="|Fx| / Fz; inf while the foot would pull")])
"""The pinned ankle of the paper's stance leg: its constraint force (N, the ground on the
leg), the centre of pressure a flat foot (`LegComponent.FOOT`) would need for it, that
point's margin inside the foot, and the friction demand."""
Q, QD, X_JOINT = OBSERVED.offset("q_hip"), OBSERVED.offset("qd_hip"), OBSERVED.offset("x_joint")
TAU = COMMAND.offset("tau_hip")
STIFFNESS = Layout([Field("F_est", "N", labels=("x", "z"), description="estimated push on the hip"),
                    Field("pretension", "N", labels=("1", "2", "3", "4"), description="pairs 1..4")])
"""Outputs of stiffness control (`StiffnessControlledLeg`)."""


def leg_blocks(scenario: Scenario) -> tuple[tuple[str, Layout, Causality], ...]:
    """(name, layout, causality) of the stance leg component's values in order: the hip
    force and the muscle forces (inputs), the body row, the ankle's reaction, the leg's
    observation row (`leg.simulator.OBSERVED`), its muscle torques, its command row
    (`leg.controller.COMMAND`); with `actuation: conventional` the joint drives' torques
    (inputs) and references, with stiffness control its outputs."""
    I, O = Causality.INPUT, Causality.OUTPUT
    out = [("inputs", INPUTS, I)]
    if scenario.used_muscles:
        out.append(("forces", force_inputs(scenario.used_muscles), I))
    out += [("body", STANCE_BODY, O), ("ankle", ANKLE, O), ("observed", OBSERVED, O), ("torques", TORQUES, O),
            ("command", COMMAND, O)]
    joints = driven_joints(scenario)
    if joints:
        out += [("drive_torques", Layout([Field(f"tau_drive_{j}", "N.m") for j in joints]), I),
                ("drive_references", Layout([*[Field(f"q_ref_{j}", "rad") for j in joints],
                                              *[Field(f"w_ref_{j}", "rad/s") for j in joints]]), O)]
    if scenario.stiffness_control is not None:
        out.append(("stiffness", STIFFNESS, O))
    return tuple(out)


def leg_variables(scenario: Scenario) -> tuple[Variable, ...]:
    """Every variable of the stance leg component, in the order of its values (`leg_blocks`)."""
    return tuple(Variable(c, causality, unit=u) for _, layout, causality in leg_blocks(scenario)
                 for c, u in zip(layout.columns, layout.units))


# -- the leg component ----------------------------------------------------------------------


def leg_models(s: Scenario, muscle_defaults: dict[str, float]) -> tuple[LegParameters, GaitParameters, ControlParameters]:
    """The leg's typed parameters from the scenario; the controller's static muscle law uses
    the Muscle model's own parameter values (``muscle_defaults``, name -> value) under the
    scenario's overrides, so it cannot drift from the FMU."""
    lp = s.leg_parameters
    params = LegParameters(m1=lp.m1, m2=lp.m2, l1=lp.l1, l2=lp.l2, r=lp.r,
                           body_mass=lp.body_mass, gravity=lp.gravity)
    g = s.gait
    gait = GaitParameters(step_length=s.step_length, step_period=s.step_period, clearance=g.clearance,
                          hip_height=s.hip_height, n_steps=s.n_steps)
    muscle = {**muscle_defaults, **s.muscle}
    K, K3, K_tendon = (muscle[name] for name in MUSCLE_LAW)
    control = ControlParameters(
        kp=s.control.kp, kd=s.control.kd,
        distribution=DistributionParameters(method=s.distribution, pretension=tuple(s.co_contraction),
                                            force_limit=s.control.force_limit,
                                            biarticular=s.actuation != "monoarticular"),
        muscle=MuscleParameters(K=K, K3=K3, K_tendon=K_tendon, rest_length=s.control.rest_length),
        rate_step=s.control.rate_step,
        reference=s.stiffness_control.reference if s.stiffness_control is not None else "measured",
    )
    return params, gait, control


def push_breakpoints(s: Scenario) -> list[float]:
    times = set()
    for p in s.external_forces:
        times.update([p.start, p.start + p.ramp])
        if p.end is not None:
            times.update([p.end, p.end + p.ramp])
    return sorted(times)


def _rise(t: float, t0: float, ramp: float, left: bool) -> float:
    """0 before t0, 1 after t0 + ramp, linear in between (a jump at t0 without a ramp;
    `left`: its limit from the left)."""
    if ramp > 0:
        return min(max((t - t0) / ramp, 0.0), 1.0)
    return float(t > t0 if left else t >= t0)


def push_force(s: Scenario, t: float, compensated_only: bool = False, left: bool = False) -> tuple[float, float]:
    """Total external force (N) at t (s); `left`: the limit from the left at a jump."""
    fx = fz = 0.0
    for p in s.external_forces:
        if compensated_only and not p.compensated:
            continue
        level = _rise(t, p.start, p.ramp, left) - (_rise(t, p.end, p.ramp, left) if p.end is not None else 0.0)
        fx, fz = fx + level * p.force[0], fz + level * p.force[1]
    return fx, fz


def push_events(s: Scenario) -> list:
    """Engine events that drive leg.F_ext_x/z along the scenario's summed, piecewise-linear
    external force: a SetValue where it is constant, a Ramp where it changes linearly."""
    sim = s.simulation
    events = []
    points = [t for t in push_breakpoints(s) if sim.start_time <= t < sim.stop_time]
    for i, t in enumerate(points):
        now = push_force(s, t)
        nxt = points[i + 1] if i + 1 < len(points) else None
        later = push_force(s, nxt, left=True) if nxt is not None else now
        for k, axis in enumerate("xz"):
            variable = f"leg.F_ext_{axis}"
            if nxt is None or later[k] == now[k]:
                events.append(SetValue(t, variable, float(now[k])))
            else:
                events.append(Ramp(t, nxt, variable, float(later[k]), float(now[k])))
    return events


class LegComponent(PythonComponent):
    """The paper's stance leg: `leg.Simulator` moved by the muscle forces (RK4 over each
    communication step, inputs held) and `leg.Controller` computing, at the end of each step,
    the muscle force references and the motor cable references for the next one. The
    controller compensates the scenario's `compensated` pushes as a known force (eq. 12); the
    force that actually acts is the F_ext_x/z input, set by engine events.

    The values are the layouts of `leg_blocks` one after another: the simulator and the
    controller write their rows into views of them."""

    def __init__(self, scenario: Scenario, muscle_defaults: dict[str, float], name: str = "leg") -> None:
        self.scenario = scenario
        super().__init__(name, variables=leg_variables(scenario))
        self.muscle_defaults = dict(muscle_defaults)
        """The Muscle model's parameter values the controller's muscle law starts from."""
        self.params, self.gait, self.control = leg_models(scenario, muscle_defaults)
        self._M = moment_arms(self.params.r)
        self._MT = np.ascontiguousarray(self._M.T)
        self._used = np.array([MUSCLES.index(m) for m in scenario.used_muscles], dtype=np.intp)
        self._block = {}
        at = 0
        for block, layout, _ in leg_blocks(scenario):
            self._block[block] = self.values[at:at + layout.size]
            at += layout.size
        b = self._block
        self._F, self._body, self._ankle = b["inputs"], b["body"], b["ankle"]
        self._muscle_forces = b["forces"] if "forces" in b else np.zeros(0)
        self._observed, self._commands = b["observed"].reshape(1, -1), b["command"].reshape(1, -1)
        self._tau_m = b["torques"].reshape(1, -1)
        self._hip = self._body[:HIP.size]  # STANCE_BODY starts with the hip
        self._forces = np.zeros((1, 9))
        self._initial = self.values.copy()
        self._reset(scenario.simulation.start_time)

    FEEDTHROUGH = {}
    """No output depends directly on an input: the outputs are published after each step."""

    FOOT = (0.04, 0.10)
    """m behind (heel) and ahead of (toe) the ankle: the biped's foot, for the stance leg's
    centre-of-pressure margin (the paper's leg has no foot dimensions)."""

    HIP_PLANNED, F_KNOWN, STANCE_LEG, HIP_DEVIATION = (STANCE_BODY.offset(n) for n in (
        "hip_x_planned", "F_known_x", "stance_leg", "hip_deviation"))
    """Offsets in the body row (`STANCE_BODY`)."""

    def _known_force(self, t: float) -> tuple[float, float]:
        return push_force(self.scenario, t, compensated_only=True)

    def _reset(self, t0: float) -> None:
        np.copyto(self.values, self._initial)
        self._forces.fill(0.0)
        self.simulator = Simulator(self.params, self.gait)
        self.simulator.time = t0
        self.controller = Controller(self.params, self.gait, self.control, known_force=self._known_force)
        self._publish(t0)
        self._start = self.values.copy()

    def initial(self, name: str) -> float:
        """The value of output `name` at the start time (the controller's first command)."""
        return float(self._start[self.index(name)])

    def initial_cable_positions(self) -> np.ndarray:
        """Motor cable references x0 (m) at the start time, shape (1, used muscles)."""
        at = self.index(COMMAND.columns[0]) + COMMAND.offset("x_ref")
        return self._start[at + self._used].reshape(1, -1)

    def setup(self, start_time: float, stop_time: float) -> None:
        self._reset(start_time)
        super().setup(start_time, stop_time)

    def _publish(self, t: float) -> None:
        """Controller at time t from the current state; write every output (the muscle
        torques from the forces of the step just taken)."""
        sim, b = self.simulator, self._body
        observed, hip = sim.observe(self._observed, self._hip)
        known = self._known_force(t)
        self.controller.commands_into(t, observed[:, :3], observed[:, 3:6], known, self._commands)
        np.dot(self._forces, self._MT, out=self._tau_m)
        plan = planned_hip_position(self.gait, t)
        b[self.HIP_PLANNED], b[self.HIP_PLANNED + 1] = plan
        b[self.F_KNOWN], b[self.F_KNOWN + 1] = known
        b[self.STANCE_LEG] = 0.0
        b[self.HIP_DEVIATION] = np.hypot(hip[0] - plan[0], hip[1] - plan[1])
        self._ankle_reaction()

    def exit_initialization(self) -> None:
        """The muscle forces are known now (initialisation passed them in): publish the
        torques they deliver at the start time (and the stance ankle's reaction that follows),
        which `_reset` could only compute from zero forces."""
        self._take_forces()
        np.dot(self._forces, self._MT, out=self._tau_m)
        self._ankle_reaction()

    def _take_forces(self) -> None:
        self._forces[0, self._used] = self._muscle_forces

    def _ankle_reaction(self) -> None:
        """The pinned ankle's constraint force (`leg.base_reaction`, the chain's accelerations
        from the muscle forces and the external force held over the step just taken) and the
        centre of pressure x_ankle + tau_ankle / Fz of a massless flat foot on the ground
        carrying it: its moment balance about the ankle, which is on the ground (z = 0)."""
        sim, F = self.simulator, (self._F[0], self._F[1])
        rates = sim.derivative(sim.y, self._forces, F)
        fx, fz = base_reaction(sim.chain, sim.y[0:2], sim.y[2:4], rates[2:4], F)
        ankle_x = self._observed[0, OBSERVED.offset("ankle_x")]
        tau_ankle = self._tau_m[0, 2]
        self._ankle[0], self._ankle[1] = fx, fz
        cop = ankle_x + tau_ankle / fz if fz > 0 else np.nan
        heel, toe = self.FOOT
        self._ankle[2], self._ankle[3] = cop, min(cop - (ankle_x - heel), ankle_x + toe - cop)
        self._ankle[4] = abs(fx) / fz if fz > 0 else np.inf

    def step(self, time: float, step_size: float) -> None:
        self._take_forces()
        self.simulator.step(self._forces, step_size, (self._F[0], self._F[1]))
        self._publish(time + step_size)

    # The simulator keeps state outside self.values: save and restore it too.
    def get_state(self, reuse=None):
        s = self.simulator
        return self.values.copy(), s.y.copy(), s.time

    def set_state(self, state) -> None:
        values, y, t = state
        super().set_state(values)
        self.simulator.y, self.simulator.time = y.copy(), t


class StiffnessControlledLeg(LegComponent):
    """The stance leg with `stiffness_control`: after every step the push estimate (the
    residual of the chain's equations of motion under the muscle forces of the step) sets
    the co-contraction of the pairs that resist it (`cosim.leg.StiffnessControl`) for the
    controller's next commands. Outputs the estimate (F_est_x, F_est_z) and the pretension
    of pairs 1..4."""

    def _reset(self, t0: float) -> None:
        s = self.scenario.stiffness_control
        self.stiffness = StiffnessControl(
            chain(self.params, Phase.STANCE), self.params.r, tuple(self.scenario.co_contraction),
            StiffnessControlParameters(gain=s.gain, max_pretension=s.max_pretension, threshold=s.threshold,
                                       rise_time=s.rise_time, fall_time=s.fall_time, filter_time=s.filter_time))
        super()._reset(t0)
        self._write_stiffness(self.stiffness.base)

    def _write_stiffness(self, pretension: np.ndarray) -> None:
        self._block["stiffness"][:] = [*self.stiffness.estimator.estimate, *pretension]

    def step(self, time: float, step_size: float) -> None:
        self._take_forces()
        self.simulator.step(self._forces, step_size, (self._F[0], self._F[1]))
        ch = self.stiffness.chain
        joints = list(ch.joints)
        state = self.simulator.observe()[0][0]
        tau2 = self._M[joints] @ self._forces[0]
        pretension = self.stiffness.update(state[Q:QD][joints], state[QD:X_JOINT][joints], tau2, step_size)
        self.controller.set_pretension(tuple(pretension))
        self._publish(time + step_size)
        self._write_stiffness(pretension)

    def get_state(self, reuse=None):
        e = self.stiffness.estimator
        return (super().get_state(reuse), e.estimate.copy(), None if e._qd is None else e._qd.copy(),
                self.stiffness.extra.copy())

    def set_state(self, state) -> None:
        base, estimate, qd, extra = state
        super().set_state(base)
        e = self.stiffness.estimator
        e.estimate, e._qd, self.stiffness.extra = estimate.copy(), None if qd is None else qd.copy(), extra.copy()
        self.controller.set_pretension(tuple(self.stiffness.base + extra))


class JointDriveLeg(LegComponent):
    """The leg of `actuation: conventional`: the same simulator, plan and controller, whose
    computed joint torques (before any distribution) one JointDrive per driven joint
    delivers. A drive's torque tau (N m) enters the simulator as its joint's monoarticular
    pair force (tau / r on the extensor if tau > 0, else -tau / r on the flexor), which
    tau = M f turns back into tau. A drive's output-angle reference is the joint angle plus
    the gearbox deflection carrying the commanded torque, q + tau / k_gear (rad; the static
    law of its coupling, as x_joint + stretch(f) is a muscle's); its speed reference is the
    joint speed (rad/s)."""

    PAIRS = {"hip": ("e1", "f1"), "knee": ("e2", "f2"), "ankle": ("e4", "f4")}

    def __init__(self, scenario: Scenario, muscle_defaults: dict[str, float], k_gear: float, name: str = "leg") -> None:
        self._k_gear = k_gear
        self._joints = np.array([JOINT_NAMES.index(j) for j in driven_joints(scenario)], dtype=np.intp)
        self._pairs = [tuple(MUSCLES.index(m) for m in self.PAIRS[j]) for j in driven_joints(scenario)]
        super().__init__(scenario, muscle_defaults, name)

    def initial_drive_references(self) -> np.ndarray:
        """Output-angle (rad) and speed (rad/s) references at the start time, shape (2,
        driven joints)."""
        at = self.index(f"q_ref_{driven_joints(self.scenario)[0]}")
        return self._start[at:at + 2 * len(self._joints)].reshape(2, -1)

    def _publish(self, t: float) -> None:
        super()._publish(t)
        references = self._block["drive_references"].reshape(2, -1)
        row, command = self._observed[0], self._commands[0]
        references[0] = row[Q + self._joints] + command[TAU + self._joints] / self._k_gear
        references[1] = row[QD + self._joints]

    def step(self, time: float, step_size: float) -> None:
        r = self.params.r
        for (e, f), tau in zip(self._pairs, self._block["drive_torques"]):
            self._forces[0, e], self._forces[0, f] = max(tau, 0.0) / r, max(-tau, 0.0) / r
        self.simulator.step(self._forces, step_size, (self._F[0], self._F[1]))
        self._publish(time + step_size)


# -- FMUs and the system ---------------------------------------------------------------------


MUSCLE_LAW = ("K", "K3", "K_tendon")
"""The Muscle FMU parameters the controller's static muscle law takes over (`leg_models`)."""


@dataclass(frozen=True)
class Models:
    drive: Path
    muscle: Path
    joint_drive: Path | None = None


MODEL_KEYS = {"drive": "MotorDrive", "muscle": "Muscle", "joint_drive": "JointDrive"}
"""`fmus:` key -> the model it stands for."""
NEEDED = {
    "drive": ("Kp", "Kd", "x_start", "V_max", "ratio", "r_drum",
              *(f"motor.{n}" for n in ("J", "b", "Ke", "Kt", "L", "R"))),
    "muscle": MUSCLE_LAW,
    "joint_drive": ("k_gear", "drive.ratio", "drive.r_drum"),
}
"""Per `fmus:` key, the FMU parameters the leg system sets or reads: `drive_start_values`
and `numerics.numerical_warnings` (MotorDrive), `leg_models` (Muscle),
`joint_drive_start_values` and `JointDriveLeg` (JointDrive)."""
STARTED = {"joint_drive": ("drive.motor.phi", "drive.motor.w")}
"""Per `fmus:` key, the FMU's state variables whose start values the leg system sets."""


def fmu_paths(s: Scenario, base: Path | None = None) -> Models:
    """The MotorDrive and Muscle FMU files: explicit ones from the scenario (relative to
    `base`, the scenario's folder), else built on demand (when out of date) into
    `builder.fmu_dir()` (fmus/ of a source checkout, else a user cache)."""
    base = base or Path.cwd()
    explicit = {}
    for key in ("drive", "muscle", "joint_drive"):
        given = getattr(s.fmus, key)
        if given is not None:
            path = (base / given) if not Path(given).is_absolute() else Path(given)
            if not path.exists():
                raise ModelError(("fmus", key), f"FMU file '{path}' does not exist")
            if not path.is_file():
                raise ModelError(("fmus", key), f"FMU file '{path}' is a folder or a device, not an .fmu file")
            explicit[key] = path
    wanted = (("drive", "MotorDrive"), ("muscle", "Muscle")) + (
        (("joint_drive", "JointDrive"),) if s.actuation == "conventional" else ())
    missing = [model for key, model in wanted if key not in explicit]
    built = {}
    if missing:
        from cosim.toolchain.builder import build_all, fmu_dir, modelica_dir

        for result in build_all(modelica_dir(), fmu_dir(), fmi_version=2, only=missing):
            built[result.model] = result.fmu
    joint_drive = explicit.get("joint_drive") or built.get("JointDrive")
    return Models(explicit.get("drive") or built["MotorDrive"], explicit.get("muscle") or built["Muscle"], joint_drive)


def supply_voltage(drive_fmu: Path) -> float:
    """The MotorDrive FMU's default supply voltage V_max, V."""
    return float(FmuComponent(Path(drive_fmu), "probe_drive").variables["V_max"].start)


def _probe(path: Path, key: str) -> FmuComponent:
    """The FMU of `fmus.<key>` read (not loaded), checked to have what the leg system sets
    or reads (`NEEDED`, `STARTED`); a broken FMU or one of another model is a ModelError at
    that key."""
    try:
        component = FmuComponent(path, f"probe_{key}")
    except FmuFileError as error:
        raise ModelError(("fmus", key), str(error)) from None
    found = component.variables
    lacking = [f"parameter {n}" for n in NEEDED[key]
               if n not in found or found[n].causality is not Causality.PARAMETER]
    lacking += [f"variable {n}" for n in STARTED.get(key, ()) if n not in found]
    if lacking:
        raise ModelError(("fmus", key), f"{path} is not a {MODEL_KEYS[key]} FMU: missing {', '.join(lacking)}")
    return component


def _component_key(message: str, keys: dict[str, str]) -> tuple:
    """The `fmus:` key path of the FMU a system error is about: `fmus.<key>` if the
    components it names (``keys``: component name -> `fmus:` key) are of one key only, else
    `fmus`."""
    named = {keys[name] for name in re.findall(r"([A-Za-z_]\w*)\.", message) if name in keys}
    return ("fmus", *named) if len(named) == 1 else ("fmus",)


def parameter_values(component: FmuComponent, overrides: dict, *key) -> dict[str, float]:
    """The overrides as numbers in the FMU's units (strings with a unit converted, their
    dimension checked); every override names a parameter of the FMU and lies within its
    declared min..max; `key` is the YAML key path of the overrides."""
    params = {n: v for n, v in component.variables.items() if v.causality is Causality.PARAMETER}
    declared = {v.name: v for v in component.model.modelVariables}
    values = {}
    for name, given in overrides.items():
        if name not in params:
            listing = ", ".join(f"{n} [{v.unit}]" if v.unit else n for n, v in params.items())
            raise ModelError((*key, name), f"'{name}' is not a parameter of {component.path.stem} ({listing})")
        try:
            value = values[name] = magnitude(given, pint_unit(params[name].unit))
        except UnitMismatch as error:
            raise ModelError((*key, name), f"{given!r}: {error}; {component.path.stem}.{name} is in "
                                           f"{params[name].unit}") from None
        low, high = declared[name].min, declared[name].max
        if (low is not None and value < float(low)) or (high is not None and value > float(high)):
            unit = f" {params[name].unit}" if params[name].unit not in ("", "1") else ""
            raise ModelError((*key, name), f"{value}{unit} is outside {component.path.stem}.{name}'s range "
                                          f"[{low}, {high}]{unit}")
    return values


ADAPTIVE_WATCH = ("leg.hip_x", "leg.hip_z")
"""An adaptive leg run also watches the hip position."""


@dataclass
class Built:
    """The engine system of ``scenario`` (the scenario as built: FMU parameter values in the
    FMUs' units, numbers only)."""

    scenario: Scenario
    system: System
    leg: LegComponent
    events: list
    outputs: tuple[str, ...]
    models: Models
    warnings: list = field(default_factory=list)
    """(YAML key path, message) of each reason to distrust the results (`numerics`); the
    loader turns them into 'file:line: key: message' lines."""
    watch: tuple[str, ...] = ADAPTIVE_WATCH

    @property
    def fmu_files(self) -> dict[str, Path]:
        return {"drive": self.models.drive, "muscle": self.models.muscle}


def drive_start_values(s: Scenario, muscle: str, x0: float) -> dict[str, float]:
    """MotorDrive start values of one muscle: gains in SI, the scenario's overrides, and the
    cable's start position ``x_start`` = x0 (m)."""
    g = s.gains_of(muscle)
    values = {"Kp": g.Kp * GAIN_SI, "Kd": g.Kd * GAIN_SI}
    values.update(s.motor)
    values["x_start"] = x0
    return values


def joint_drive_start_values(s: Scenario, x0: float, v0: float, defaults: dict[str, float]) -> dict[str, float]:
    """JointDrive start values: the scenario's `motor:` overrides on its inner drive
    (drive.<name>), its `joint_drive:` overrides, and the rotor angle and speed putting the
    gear output at x0 (rad, the drive's x_start) moving at v0 (rad/s), the references at the
    start, so that the drive starts delivering the commanded torque; ``defaults`` are the
    FMU's parameter values."""
    values = {f"drive.{k}": v for k, v in s.motor.items()}
    values.update(s.joint_drive)
    ratio = values.get("drive.ratio", defaults["drive.ratio"])
    r_drum = values.get("drive.r_drum", defaults["drive.r_drum"])
    values["drive.x_start"] = x0
    values["drive.motor.w"] = v0 * ratio / r_drum
    return values


# The scenario key behind each leg parameter set, for the location of its errors.
REJECTING_MODELS = {"ContactParameters": ("biped", "contact"), "BipedParameters": ("biped",),
                    "BipedControlParameters": ("walking_control",), "MuscleParameters": ("muscle",), "LegParameters": ("leg_parameters",),
                    "GaitParameters": ("gait",), "DistributionParameters": ("co_contraction",),
                    "ControlParameters": ("control",)}


def build(s: Scenario, base: Path | None = None) -> Built:
    """The engine System, events and recorded outputs of scenario `s`. Raises ModelError
    (with the YAML key path) for a parameter or output the models do not have."""
    models = fmu_paths(s, base)
    probe = _probe(models.drive, "drive")
    muscle_probe = _probe(models.muscle, "muscle")
    s = s.model_copy(update={"motor": parameter_values(probe, s.motor, "motor"),
                             "muscle": parameter_values(muscle_probe, s.muscle, "muscle")})
    for muscle, gains in s.gains.items():  # in the FMU's SI units
        parameter_values(probe, {"Kp": gains.Kp * GAIN_SI, "Kd": gains.Kd * GAIN_SI}, "gains", muscle)
    muscle_defaults = {name: v.start for name, v in muscle_probe.variables.items()}
    joint_probe = joint_defaults = None
    if s.actuation == "conventional":
        joint_probe = _probe(models.joint_drive, "joint_drive")
        parameter_values(joint_probe, s.joint_drive, "joint_drive")
        parameter_values(joint_probe, {f"drive.{k}": v for k, v in s.motor.items()}, "motor")
        joint_defaults = {name: v.start for name, v in joint_probe.variables.items()}
    try:
        if joint_probe:
            leg = JointDriveLeg(s, muscle_defaults, s.joint_drive.get("k_gear", joint_defaults["k_gear"]))
        elif s.stiffness_control is not None:
            leg = StiffnessControlledLeg(s, muscle_defaults)
        elif s.leg == "walking":
            leg = BipedComponent(s, muscle_defaults, lambda t: push_force(s, t, compensated_only=True))
        else:
            leg = LegComponent(s, muscle_defaults)
    except UnreachableError as error:
        raise ModelError(("gait",), str(error)) from None
    except ValueError as error:  # a leg, gait or control parameter the leg model rejects
        key = next((k for name, k in REJECTING_MODELS.items() if name in str(error)), ())
        raise ModelError(key, str(error)) from None
    out_of_reach = leg.controller.first_unreachable(s.simulation.stop_time)
    if out_of_reach is not None:
        t, error = out_of_reach
        raise ModelError(("gait",), f"{error} at t = {t:.4g} s of the plan (the run goes to "
                         f"simulation.stop_time {s.simulation.stop_time:g} s)")
    x0 = leg.initial_cable_positions()
    components: list = [leg]
    connections: list[Connection] = []
    for j in range(s.legs):
        p = leg_prefix(s, j)
        for k, m in enumerate(s.used_muscles):
            tag = muscle_tag(s, j, m)
            drive, muscle = f"drive_{tag}", f"muscle_{tag}"
            components.append(FmuComponent(models.drive, drive,
                                           drive_start_values(s, m, float(x0[j, k]))))
            components.append(FmuComponent(models.muscle, muscle, dict(s.muscle)))
            connections += [
                Connection(f"leg.{p}x_ref_{m}", f"{drive}.x_ref"),
                Connection(f"leg.{p}v_ref_{m}", f"{drive}.v_ref"),
                Connection(f"{drive}.x", f"{muscle}.x_motor"),
                Connection(f"{drive}.v", f"{muscle}.v_motor"),
                Connection(f"leg.{p}x_joint_{m}", f"{muscle}.x_joint"),
                Connection(f"leg.{p}v_joint_{m}", f"{muscle}.v_joint"),
                Connection(f"{muscle}.f", f"leg.{p}f_{m}"),
                Connection(f"{muscle}.f_motor", f"{drive}.f_load"),
            ]
    if joint_probe:
        for jn, (x0, v0) in zip(driven_joints(s), leg.initial_drive_references().T):
            drive = f"drive_{jn}"
            components.append(FmuComponent(models.joint_drive, drive,
                                           joint_drive_start_values(s, float(x0), float(v0), joint_defaults)))
            connections += [
                Connection(f"leg.q_ref_{jn}", f"{drive}.q_ref"),
                Connection(f"leg.w_ref_{jn}", f"{drive}.w_ref"),
                Connection(f"leg.q_{jn}", f"{drive}.q_joint"),
                Connection(f"leg.qd_{jn}", f"{drive}.w_joint"),
                Connection(f"{drive}.tau", f"leg.tau_drive_{jn}"),
            ]
    fmu_keys = {c.name: key for c in components if isinstance(c, FmuComponent)
                for key, path in vars(models).items() if path is not None and c.path == path}
    try:
        system = System(components, connections)
    except ConnectionCheckError as error:  # FMUs whose variables do not fit the leg system
        raise ModelError(_component_key(str(error), fmu_keys), str(error)) from None
    loose = [v for v in system.unconnected_inputs() if not v.startswith("leg.F_ext_")]
    if loose:
        raise ModelError(_component_key(" ".join(loose), fmu_keys), f"inputs left unconnected: {', '.join(loose)}")
    outputs = s.outputs if s.outputs is not None else default_outputs(s)
    names = {c.name: c for c in components}
    for i, ref in enumerate(outputs):
        comp, dot, var = ref.partition(".")
        if comp not in names:
            raise ModelError(("outputs", i), f"'{ref}': no component '{comp}' (components: leg, "
                             f"drive_<m>, muscle_<m> for m in {', '.join(muscle_tag(s, j, m) for j in range(s.legs) for m in s.used_muscles)})")
        if var not in names[comp].variables:
            known = [n for n, v in names[comp].variables.items() if v.causality is not Causality.LOCAL or comp == "leg"]
            raise ModelError(("outputs", i), f"'{ref}': component '{comp}' has no variable '{var}' "
                             f"(it has: {', '.join(known)})")
    defaults = {name: v.start for name, v in probe.variables.items()}
    first_command = [] if joint_probe else [
        (leg.initial(f"{p}torque_error"), float(np.hypot.reduce([leg.initial(f"{p}tau_{j}") for j in JOINT_NAMES])),
         max(leg.initial(f"{p}f_ref_{m}") for m in MUSCLES)) for p in map(partial(leg_prefix, s), range(s.legs))]
    return Built(s, system, leg, push_events(s), tuple(outputs), models, numerical_warnings(s, defaults, first_command))


def default_outputs(s: Scenario) -> tuple[str, ...]:
    """Figures 5-10, columns of the stance leg's layouts (`leg_blocks`) in the figures'
    order: hip (actual, planned, distance), external force; the ankle force and centre of
    pressure; joint angles (actual, planned), joint torques (asked, delivered by the
    muscles), muscle torques T1..T5, force references and forces, cable references and
    positions, voltages, currents, slack flags, stretch. Walking: `biped.biped_default_outputs`,
    derived from the biped component's layouts."""
    if s.leg == "walking":
        return biped_default_outputs(s, muscle_tag)
    unrecorded = ("hip_vx", "hip_vz", "F_known_x", "F_known_z", "stance_leg")
    out = [f"leg.{c}" for c in STANCE_BODY.columns if c not in unrecorded]
    out += [f"leg.{c}" for c in (*INPUTS.columns, "stance_leg", "ankle_Fx", "ankle_Fz", "cop_x", "phase")]
    for jn in JOINT_NAMES:
        out += [f"leg.q_{jn}", f"leg.q_{jn}_planned", f"leg.tau_{jn}", f"leg.tau_{jn}_muscles"]
    out += [f"leg.T{i}" for i in range(1, 6)]
    out += [f"leg.{pt}_{c}" for pt in ("knee", "ankle") for c in ("x", "z")]
    out.append("leg.torque_error")
    for m in s.used_muscles:
        out += [f"leg.f_ref_{m}", f"muscle_{m}.f", f"leg.x_ref_{m}", f"drive_{m}.x", f"leg.x_joint_{m}",
                f"drive_{m}.V", f"drive_{m}.V_demand", f"drive_{m}.i", f"muscle_{m}.stretch", f"muscle_{m}.slack"]
    if s.stiffness_control is not None:
        out += [f"leg.{name}" for name in STIFFNESS.columns]
    for jn in driven_joints(s):
        out += [f"leg.q_ref_{jn}", f"drive_{jn}.q_out", f"drive_{jn}.tau", f"drive_{jn}.V",
                f"drive_{jn}.V_demand", f"drive_{jn}.i"]
    return tuple(out)


def algorithm(s: Scenario, one_thread: bool = False):
    """The engine algorithm of the leg scenario (`systems.engine_algorithm`, watching the hip)."""
    return engine_algorithm(s.simulation, one_thread, ADAPTIVE_WATCH)
