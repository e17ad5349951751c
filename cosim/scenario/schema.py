"""The scenario file, as frozen pydantic models: one document describes the leg, its
muscles and drives, the pushes and the run. Defaults are the paper's values.

Units are SI except the motor gains, which are written in the paper's units (V/mm and
V.s/mm, Kp = 50 read as 50 V per mm of cable position error) and converted to SI
(x 1000: V/m, V.s/m) when they are passed to the MotorDrive FMU. Gains and FMU parameter
values may also be strings with a unit ("50 V/mm", "48 V", `quantities`).
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from pydantic import AllowInfNan, BaseModel, BeforeValidator, PlainValidator, ConfigDict, Field, Strict, StrictBool, StrictInt, field_validator

from cosim.leg import MUSCLES

from .quantities import magnitude

MuscleName = Literal[MUSCLES]  # type: ignore[valid-type]

STANCE_MUSCLES = ("e2", "f2", "e4", "f4", "e5")
"""Stance default: the knee and ankle pairs and the biarticular extensor e5 (eq. 3)."""

BIARTICULAR = ("e3", "f3", "e5")
"""The muscles an `actuation: monoarticular` leg goes without."""

Actuation = Literal["muscles", "monoarticular", "conventional"]

PAPER_GAINS = {1: (50.0, 1.0), 2: (50.0, 1.0), 3: (50.0, 1.0), 4: (5.0, 0.1), 5: (60.0, 1.0)}
"""Per muscle number: (Kp V/mm, Kd V.s/mm). The paper gives 2, 4 and 5 (figs. 8-10);
pairs 1 and 3 are not in the paper and get muscle 2's gains."""

GAIN_SI = 1000.0
"""V/mm -> V/m and V.s/mm -> V.s/m."""


def _not_a_bool(value):
    if isinstance(value, bool):
        raise ValueError("a bool is not a number")
    return value


Number = Annotated[float, Strict(), AllowInfNan(False)]
"""A finite number: an int or a float, never a bool, a string, NaN or an infinity."""
Count = StrictInt
"""A whole number, never a bool or a float."""
Flag = StrictBool
"""true or false, never 0/1 or 'yes'."""

NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}")
"""A scenario or sweep name: a plain file stem (it names out/<name>.csv), at most 100 characters."""


def check_name(name: str) -> str:
    """`name` if it is a plain file stem (NAME), else ValueError saying why."""
    if not NAME.fullmatch(name):
        raise ValueError("must be a plain file name stem of at most 100 characters (letters, digits, "
                         "'_', '.', '-'; no path separators, not starting with '.' or '-'): it names "
                         "the output out/<name>.csv")
    return name


def shown(value, width: int = 60) -> str:
    """repr of a given value for a one-line message, cut to about `width` characters."""
    text = repr(value)
    return text if len(text) <= width else f"{text[:width - 3]}..."


MAX_STEPS = 10**8
"""Most communication steps a run may take (1e8 steps of 1 ms is 28 h of simulated time)."""


class _Model(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


def _fmu_value(value):
    """An FMU parameter value: a finite number, or a string with a unit (converted, and its
    dimension checked, when the system is built and the FMU's unit is known)."""
    if isinstance(value, str):
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError("input should be a finite number or a string with a unit")
    if not math.isfinite(value):
        raise ValueError("input should be a finite number")
    return float(value)


FmuValue = Annotated[float | str, PlainValidator(_fmu_value)]


def _in(unit: str):
    """A float field that also takes a string with a unit, converted to ``unit`` (pint syntax)."""
    return BeforeValidator(lambda value: magnitude(value, unit))


class Gains(_Model):
    """PD gains of one muscle's motor position controller, in the paper's units (or strings
    with a unit: "5e4 V/m")."""

    Kp: Annotated[Number, _in("V/mm")] = Field(ge=0, description="Proportional gain, V/mm of cable position error")
    Kd: Annotated[Number, _in("V*s/mm")] = Field(
        ge=0, description="Derivative gain, V.s/mm (V per mm/s of cable velocity error)")


def muscle_number(muscle: str) -> int:
    """1..5 from a muscle name ('e2' -> 2)."""
    return int(muscle[1])


def default_gains(muscle: str) -> Gains:
    kp, kd = PAPER_GAINS[muscle_number(muscle)]
    return Gains(Kp=kp, Kd=kd)


class LegSettings(_Model):
    """Leg geometry and masses (paper Table 3); see cosim.leg.LegParameters. The upper
    bounds only keep the arithmetic finite (a 1e300 m thigh overflows its inertia)."""

    m1: Number = Field(2.0, gt=0, le=1000, description="Thigh mass, kg")
    m2: Number = Field(2.0, gt=0, le=1000, description="Shank mass, kg")
    l1: Number = Field(0.2, gt=0, le=10, description="Thigh length, m")
    l2: Number = Field(0.2, gt=0, le=10, description="Shank length, m")
    r: Number = Field(0.03, gt=0, le=1, description="Pulley radius of every joint (muscle moment arm), m")
    body_mass: Number = Field(0.0, ge=0, le=10_000, description="Point mass carried at the hip, kg")
    gravity: Number = Field(9.81, ge=0, le=100, description="Gravitational acceleration, m/s^2")


class GaitSettings(_Model):
    """The planned gait (section 2.1); see cosim.leg.GaitParameters. `n_steps`, `step_period`,
    `step_length` and `hip_height` default per leg mode: stance = one step of 1 s, walking =
    4 steps of 0.5 s."""

    step_length: Number | None = Field(None, gt=0, description="Distance between footholds = hip travel per step, m "
                                       "(stance: 0.1; walking: 0.08, within the biped's reach and ankle range)")
    step_period: Number | None = Field(None, gt=0, description="Duration of one step, s (stance: 1.0, walking: 0.5)")
    clearance: Number = Field(0.03, ge=0, description="Peak swing-foot height, m")
    hip_height: Number | None = Field(None, gt=0, description="Planned hip height above the ankle, m (stance: 0.394; "
                                      "walking: 0.39)")
    n_steps: Count | None = Field(None, ge=1, description="Number of planned steps (stance: must be 1; walking: 4)")


class ControlSettings(_Model):
    """Joint-space computed-torque gains of the leg controller."""

    kp: Number = Field(400.0, ge=0, description="Position gain, 1/s^2")
    kd: Number = Field(40.0, ge=0, description="Velocity gain, 1/s")
    force_limit: Number = Field(2000.0, gt=0, description="Largest muscle force the distribution may ask, N")
    rest_length: Number = Field(0.1, gt=0, description="Muscle rest length; a longer spring stretch is reported, m")
    rate_step: Number = Field(1e-3, gt=0, le=0.01, description="Time step of the central difference giving the force-reference "
                             "rate (for the cable velocity reference), s; independent of the communication step so "
                             "that runs at different steps co-simulate the same controller")


class ContactSettings(_Model):
    """Ground contact of each heel and toe of the biped (`leg: walking`); see
    cosim.leg.ContactParameters for the sources."""

    stiffness: Number = Field(1.5e6, gt=0, description="Hunt-Crossley stiffness k of F_n = k d^n (1 + c d'), N/m^n")
    exponent: Number = Field(1.5, ge=1, description="Hunt-Crossley exponent n (Hertz: 1.5), 1")
    dissipation: Number = Field(1.0, ge=0, description="Hunt-Crossley dissipation c, s/m")
    friction: Number = Field(0.8, ge=0, description="Coulomb friction coefficient mu (rubber on floor), 1")
    slip_speed: Number = Field(0.01, gt=0, description="Slip speed of the regularised friction, m/s")


class BipedSettings(_Model):
    """Trunk and feet of the biped (`leg: walking`); thigh and shank are `leg_parameters`.
    See cosim.leg.BipedParameters for the decisions."""

    trunk_mass: Number = Field(8.0, gt=0, description="Trunk mass, kg")
    trunk_inertia: Number = Field(0.11, gt=0, description="Trunk inertia about its centre of mass, kg m^2")
    trunk_com: Number = Field(0.14, ge=0, description="Trunk centre of mass above the hip, m")
    trunk_height: Number = Field(0.35, gt=0, description="Trunk top above the hip, m")
    foot_mass: Number = Field(0.5, gt=0, description="Foot mass, kg")
    foot_inertia: Number = Field(8.7e-4, gt=0, description="Foot inertia about its centre of mass, kg m^2")
    heel: Number = Field(0.04, ge=0, description="Heel behind the ankle, m")
    toe: Number = Field(0.10, gt=0, description="Toe ahead of the ankle, m")
    ankle_height: Number = Field(0.035, gt=0, description="Ankle above the sole, m")
    contact: ContactSettings = Field(default_factory=ContactSettings, description="Ground contact")
    substeps: Count = Field(4, ge=1, description="Substeps of the plant's linearly implicit step per communication step")


class WalkingControlSettings(_Model):
    """The biped controller (cosim.leg.BipedControlParameters): computed torque on the
    floating-base model with the stance foot fixed."""

    kp_base: Number = Field(400.0, ge=0, description="Hip position gain, 1/s^2")
    kd_base: Number = Field(40.0, ge=0, description="Hip velocity gain, 1/s")
    kp_pitch: Number = Field(200.0, ge=0, description="Trunk pitch gain, 1/s^2")
    kd_pitch: Number = Field(30.0, ge=0, description="Trunk pitch rate gain, 1/s")
    kp_joint: Number = Field(400.0, ge=0, description="Swing-leg joint gain, 1/s^2")
    kd_joint: Number = Field(40.0, ge=0, description="Swing-leg joint rate gain, 1/s")
    cop_margin: Number = Field(0.01, ge=0, description="Margin of the predicted centre of pressure from heel and toe, m")
    friction: Number = Field(0.6, ge=0, description="Friction the controller may ask of the ground, |F_x|/F_z")
    double_support: Number = Field(0.05, ge=0, description="Double support at the start of each step, s")
    touchdown_force: Number = Field(20.0, gt=0, description="Swing-foot normal force that ends a swing after mid-swing, N")
    touchdown_progress: Number = Field(0.8, gt=0.5, le=1, description="Swing progress (0..1) from which any contact of "
                                       "the swing foot ends the swing, 1")
    world_footholds: Flag = Field(True, description="Swing-leg targets from the measured hip x and trunk pitch, so the "
                                  "foot lands on its foothold in the world (false: from the planned hip, off by the "
                                  "hip's distance from its plan)")
    capture_gain: Number = Field(0.0, ge=0, description="Foothold shift per metre of capture-point error, 1 "
                                 "(0: footholds on the plan; README \"Push recovery\")")
    max_step_shift: Number = Field(0.05, ge=0, description="Largest foothold shift from the plan, m")
    landing_speed: Number = Field(0.05, ge=0, description="Descent of a swing foot not down at the planned end, m/s")
    stance_offset: Number = Field(0.015, description="Footholds this far behind the plan's x = k L (body over the sole), m")
    foot_stiffness: Number = Field(300.0, ge=0, description="Ankle torque per rad of a held foot's roll, N m/rad")
    foot_damping: Number = Field(1.0, ge=0, description="Ankle torque per rad/s of a held foot's roll, N m s/rad")


class ExternalForce(_Model):
    """A force on the body (hip), world frame (x forward, z up), applied by engine events."""

    force: tuple[Number, Number] = Field((100.0, 0.0), description="Force vector (F_x, F_z), N")
    at: Literal["hip"] = Field("hip", description="Point of application (only the hip)")
    start: Number = Field(0.3, ge=0, description="Time the force starts, s")
    end: Number | None = Field(None, description="Time the force stops, s (None: until the end)")
    ramp: Number = Field(0.0, ge=0, description="Rise (and fall) time of a linear ramp, s (0: a step)")
    compensated: Flag = Field(True, description="The controller knows the force and compensates it through -J^T F, eq. (12)")


class StiffnessControlSettings(_Model):
    """Co-contraction of the stance pairs resisting an estimated push (cosim.leg.stiffness_control):
    pretension gain * |joint torque of the push| / r per pair, capped, through first-order lags."""

    gain: float = Field(0.5, ge=0, description="Pretension per newton of pair force the push's joint torque needs, 1")
    max_pretension: float = Field(300.0, ge=0, description="Largest added pretension, N")
    threshold: float = Field(10.0, ge=0, description="Estimated push below which nothing is added, N")
    rise_time: float = Field(0.01, gt=0, description="Time constant of the pretension going up, s")
    fall_time: float = Field(0.1, gt=0, description="Time constant of the pretension going down, s")
    filter_time: float = Field(0.005, ge=0, description="Low-pass time constant of the push estimate, s")
    reference: Literal["planned", "measured"] = Field(
        "planned", description="Cable references about the planned joint angles (the muscles' stiffness pulls the leg "
        "back to its plan) or the measured ones (as without stiffness control)")


class IterationSettings(_Model):
    """Iterative (strong) coupling within each step."""

    tolerance: Number = Field(1e-6, gt=0, description="Convergence tolerance on the coupled inputs (their units)")
    max_iterations: Count = Field(10, ge=1, description="Iterations per step at most")


class AdaptiveSettings(_Model):
    """Error-controlled communication steps (step doubling with rollback through FMU states)."""

    relative_tolerance: Number = Field(1e-3, gt=0, description="Relative tolerance on the estimated error of one step of the "
                             "exchanged signals and the hip position, 1")
    absolute_tolerance: Number = Field(0.1, gt=0, description="Absolute tolerance floor, in each signal's unit "
                                      "(N for the muscle forces, whose slack side sits at zero with switching noise)")
    max_step: Number = Field(0.008, gt=0, description="Largest communication step, s")


class SimulationSettings(_Model):
    """The co-simulation run."""

    step: Number = Field(1e-3, gt=0, description="Communication step, s; with `adaptive` the time base "
                        "(every step is a power-of-two multiple of it)")
    start_time: Number = Field(0.0, description="Start time, s")
    stop_time: Number = Field(1.0, gt=0, description="Stop time, s")
    algorithm: Literal["jacobi", "gauss_seidel"] = Field("jacobi", description="Coupling algorithm")
    extrapolation: Annotated[Literal[0, 1, 2], BeforeValidator(_not_a_bool)] = Field(
        1, description="Order of input extrapolation: 1 (default) gives every input the line through its "
                       "last two exchanged values, which FMI 2 FMUs that interpolate inputs follow within the step; "
                       "0 holds the latest value")
    iterations: IterationSettings | None = Field(None, description="Iterative coupling (None: non-iterative)")
    record_every: Count = Field(1, ge=1, description="Record every n-th step")
    adaptive: AdaptiveSettings | None = Field(None, description="Error-controlled variable steps (None: fixed step)")


class FmuPaths(_Model):
    """Explicit FMU files; None = build from the project's Modelica sources on demand."""

    drive: str | None = Field(None, description="MotorDrive .fmu file (relative to the scenario file)")
    muscle: str | None = Field(None, description="Muscle .fmu file (relative to the scenario file)")
    joint_drive: str | None = Field(None, description="JointDrive .fmu file (relative to the scenario file), "
                                    "for actuation: conventional")


class Scenario(_Model):
    """One co-simulation scenario of the biarticular leg."""

    name: str = Field(description="Scenario name; default output out/<name>.csv")
    description: str = Field("", description="Free text")
    leg: Literal["stance", "walking"] = Field("stance", description="One stance leg (the paper) or two legs walking")
    actuation: Actuation = Field(
        "muscles", description="muscles (mono- and biarticular, the paper), monoarticular (without e3, f3, e5) or "
        "conventional (one JointDrive per driven joint, stance only)")
    muscles: tuple[MuscleName, ...] | None = Field(
        None, min_length=1, description="Muscles simulated (FMUs) per leg; None: e2,f2,e4,f4,e5 for stance, all nine for walking")
    distribution: Literal["minimum_norm", "infinity_norm", "qp"] = Field(
        "qp", description="Torque distribution over the muscles (qp: minimum norm with pull-only bounds)")
    co_contraction: tuple[Number, Number, Number, Number] = Field(
        (0.0, 0.0, 0.0, 0.0), description="Pretension of pairs 1..4, N")
    gains: dict[MuscleName, Gains] = Field(
        default_factory=dict, description="Motor PD gains per muscle in V/mm, V.s/mm (default: paper's, by muscle number)")
    motor: dict[str, FmuValue] = Field(
        default_factory=dict, description="MotorDrive FMU parameter overrides, name -> value in the FMU's unit "
                                          "(or a string with a unit, \"48 V\"; converted when the system is built)")
    muscle: dict[str, FmuValue] = Field(
        default_factory=dict, description="Muscle FMU parameter overrides, name -> value in the FMU's unit "
                                          "(or a string with a unit, \"3 kN/m\")")
    joint_drive: dict[str, float] = Field(
        default_factory=dict, description="JointDrive FMU parameter overrides (conventional actuation), name -> value; "
        "`motor:` overrides reach its inner drive as drive.<name>")
    leg_parameters: LegSettings = Field(default_factory=LegSettings, description="Leg geometry and masses")
    gait: GaitSettings = Field(default_factory=GaitSettings, description="Planned gait")
    control: ControlSettings = Field(default_factory=ControlSettings, description="Leg controller")
    biped: BipedSettings = Field(default_factory=BipedSettings, description="Trunk, feet and ground contact (walking)")
    walking_control: WalkingControlSettings = Field(default_factory=WalkingControlSettings,
                                                    description="Biped walking controller (walking)")
    external_forces: tuple[ExternalForce, ...] = Field((), description="Pushes on the hip")
    stiffness_control: StiffnessControlSettings | None = Field(
        None, description="Raise co-contraction against an estimated push (None: off); stance, muscle actuations")
    simulation: SimulationSettings = Field(default_factory=SimulationSettings, description="The run")
    outputs: tuple[str, ...] | None = Field(None, description="Recorded 'component.variable's (None: figures 5-10)")
    fmus: FmuPaths = Field(default_factory=FmuPaths, description="Explicit FMU files")

    @field_validator("name")
    @classmethod
    def _plain_name(cls, name: str) -> str:
        return check_name(name)

    # -- derived ---------------------------------------------------------------------------

    @property
    def legs(self) -> int:
        return 1 if self.leg == "stance" else 2

    @property
    def used_muscles(self) -> tuple[str, ...]:
        if self.actuation == "conventional":
            return ()
        chosen = self.muscles if self.muscles is not None else (
            STANCE_MUSCLES if self.leg == "stance" else MUSCLES)
        if self.actuation == "monoarticular":
            chosen = tuple(m for m in chosen if m not in BIARTICULAR)
        return tuple(m for m in MUSCLES if m in chosen)

    def gains_of(self, muscle: str) -> Gains:
        return self.gains.get(muscle) or default_gains(muscle)

    @property
    def n_steps(self) -> int:
        return self.gait.n_steps or (1 if self.leg == "stance" else 4)

    @property
    def step_length(self) -> float:
        return self.gait.step_length or (0.1 if self.leg == "stance" else 0.08)

    @property
    def hip_height(self) -> float:
        return self.gait.hip_height or (0.394 if self.leg == "stance" else 0.39)

    @property
    def step_period(self) -> float:
        return self.gait.step_period or (1.0 if self.leg == "stance" else 0.5)


def semantic_errors(s: Scenario) -> list[tuple[tuple, str]]:
    """Mistakes pydantic's per-field checks cannot see: (YAML key path, message)."""
    sim = s.simulation
    errors = simulation_errors(sim)
    plan_end = s.n_steps * s.step_period
    if sim.stop_time > plan_end * (1 + 1e-12):
        errors.append((("simulation", "stop_time"), f"{sim.stop_time} s is past the end of the gait plan at "
                       f"{plan_end:g} s (gait.n_steps {s.n_steps} x gait.step_period {s.step_period:g} s)"))
    for name in ("Kp", "Kd"):
        if name in s.motor:
            errors.append((("motor", name), f"the drive's PD gains are set per muscle under gains: in the paper's "
                           f"units (gains: {{e2: {{{name}: ...}}}}, V/mm and V.s/mm); motor.{name} would replace "
                           "them for every muscle in V/m, 1000x softer for the same number"))
    if s.leg == "walking" and s.actuation == "muscles" and s.used_muscles != MUSCLES:
        errors.append((("muscles",), f"walking drives all three joints of both legs: it needs all nine muscles "
                       f"({', '.join(MUSCLES)}; actuation: monoarticular for the six pairs), got "
                       f"{', '.join(s.used_muscles)}"))
    if s.leg == "stance" and s.n_steps != 1:
        errors.append((("gait", "n_steps"), f"{s.n_steps}: a stance scenario has exactly 1 step"))
    for i, push in enumerate(s.external_forces):
        for key in ("start", "end"):
            t = getattr(push, key)
            if t is not None and not sim.start_time <= t <= sim.stop_time:
                errors.append((("external_forces", i, key),
                               f"{t} s is outside the run [{sim.start_time}, {sim.stop_time}] s"))
        if push.end is not None and not push.end > push.start + push.ramp:
            errors.append((("external_forces", i, "end"),
                           f"{push.end} s must be after start + ramp = {push.start + push.ramp} s"))
    if s.actuation == "conventional" and s.leg != "stance":
        errors.append((("actuation",), "conventional: one joint drive per driven joint is for leg: stance only"))
    if s.actuation != "muscles" and s.muscles is not None:
        dropped = [m for m in s.muscles if m not in s.used_muscles]
        if dropped:
            errors.append((("muscles",), f"{', '.join(dropped)}: not part of actuation {s.actuation}"))
    if s.stiffness_control is not None and (s.leg != "stance" or s.actuation == "conventional"):
        errors.append((("stiffness_control",), "needs leg: stance and muscle pairs (actuation muscles or monoarticular)"))
    if s.joint_drive and s.actuation != "conventional":
        errors.append((("joint_drive",), f"joint drives exist only for actuation: conventional (this is {s.actuation})"))
    for muscle in s.gains:
        if muscle not in s.used_muscles:
            errors.append((("gains", muscle), f"muscle '{muscle}' is not simulated (muscles: {', '.join(s.used_muscles)})"))
    if max(s.co_contraction) >= s.control.force_limit:
        errors.append((("co_contraction",), f"pretension must stay below control.force_limit {s.control.force_limit} N"))
    if min(s.co_contraction) < 0:
        errors.append((("co_contraction",), f"pretension {min(s.co_contraction)} N: a muscle only pulls (>= 0 N)"))
    if sim.start_time != 0.0:
        errors.append((("simulation", "start_time"), f"{sim.start_time} s: the gait plan starts at t = 0, so must the run"))
    return errors


def simulation_errors(sim: SimulationSettings) -> list[tuple[tuple, str]]:
    """Mistakes in the `simulation:` settings of any scenario: (YAML key path, message)."""
    errors: list[tuple[tuple, str]] = []
    if not sim.stop_time > sim.start_time:
        errors.append((("simulation", "stop_time"), f"{sim.stop_time} s must be after start_time {sim.start_time} s"))
    else:
        steps = (sim.stop_time - sim.start_time) / sim.step
        if not steps <= MAX_STEPS:
            errors.append((("simulation", "step"), f"{sim.step} s makes {steps:.3g} steps from start_time to "
                           f"stop_time, more than {MAX_STEPS:.0e}"))
        elif abs(steps - round(steps)) > 1e-9 * max(1.0, steps) or round(steps) < 1:
            errors.append((("simulation", "step"), f"{sim.step} s does not divide stop_time - start_time = "
                           f"{sim.stop_time - sim.start_time} s into whole steps"))
    if sim.adaptive is not None and not sim.adaptive.max_step >= 2 * sim.step:
        errors.append((("simulation", "adaptive", "max_step"),
                       f"{sim.adaptive.max_step} s must be at least twice simulation.step ({sim.step} s), the time base"))
    return errors
