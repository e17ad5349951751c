"""System scenarios: any FMUs, their parameters and connections, run like the leg scenarios.

    name: drive_and_muscle
    system:
      ssp: package.ssp                 # an SSP package (SystemStructure.ssd + FMUs + values), or:
      components:                      # name -> FMU file (relative to this file) and start values
        drive: {fmu: ../fmus/MotorDrive.fmu, parameters: {Kp: 5.0e4}}
        muscle: {fmu: ../fmus/Muscle.fmu}
      connections:                     # output -> input, "component.variable"
        - [drive.x, muscle.x_motor]
      parameters: {drive.V_max: 48}    # "component.variable" -> start value (after the SSP's)
    events:                            # set or ramp an input or tunable parameter
      - {time: 0.3, variable: drive.x_ref, value: 0.01}
      - {start: 0.5, end: 0.7, variable: drive.x_ref, to: 0.0}
    simulation: {step: 0.001, stop_time: 1.0}   # as in a leg scenario; default: the SSP's experiment
    outputs: [drive.x, muscle.f]       # default: every output of every component

`cosim run package.ssp` runs an SSP package as it is (its DefaultExperiment, 1 ms steps).

Start values and set events take a value of the FMU variable's type, checked when the system
is built (`typed_value`): a number for a float variable (or a string with a unit, "48 V",
converted to the variable's unit), a whole number for an integer, true/false for a Boolean,
a whole number or an item name for an enumeration, a string for a String, a string of hex
digits for a Binary. A ramp moves float variables only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from pydantic import Field, PlainValidator, field_validator, model_validator

from cosim.engine import (
    Adaptive, ConfigurationError, Connection, FmuComponent, GaussSeidel, Iteration, Jacobi, Ramp, SetValue, System,
    TimeBase, VariableType,
)
from cosim.engine.events import EventSchedule
from cosim.engine.variables import Causality, Variable, exchanged_value
from cosim.errors import UserError

from . import ssp
from .quantities import magnitude, pint_unit
from .schema import Number, SimulationSettings, _Model, check_name, shown, simulation_errors

Reference = Annotated[str, Field(pattern=r"^[^.\s]+\.\S+$", max_length=300)]
"""'component.variable'."""

MAX_TEXT = 100_000
"""Longest string value (a String, or a Binary's hex digits), characters."""


def _value(value):
    """A start or set value as YAML gives it: a finite number, true/false or a string (of at
    most MAX_TEXT characters); checked against its variable's type when the system is built."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError("input should be a finite number")
    if isinstance(value, str) and len(value) > MAX_TEXT:
        raise ValueError(f"a string of {len(value)} characters, more than {MAX_TEXT}")
    if not isinstance(value, (bool, int, float, str)):
        raise ValueError("input should be a number, true/false or a string")
    return value


Value = Annotated[bool | int | float | str, PlainValidator(_value)]
"""A value of any FMI type, as the YAML writes it (see the module docstring)."""


class ComponentSpec(_Model):
    """One FMU of the system."""

    fmu: str = Field(max_length=4096, description="The .fmu file (relative to the scenario file)")
    parameters: dict[str, Value] = Field(default_factory=dict, description="Variable name -> start value")


class SystemSpec(_Model):
    """The components and connections: from an SSP package, listed here, or both (the listed
    ones added to the package's)."""

    ssp: str | None = Field(None, max_length=4096, description="An SSP package (.ssp, relative to the scenario file)")
    components: dict[str, ComponentSpec] = Field(default_factory=dict, description="Component name -> FMU")
    connections: tuple[tuple[Reference, Reference], ...] = Field((), description="(output, input) pairs")
    parameters: dict[Reference, Value] = Field(default_factory=dict,
                                               description="'component.variable' -> start value")

    @model_validator(mode="after")
    def _something(self) -> SystemSpec:
        if self.ssp is None and not self.components:
            raise ValueError("give an ssp: package or at least one entry under components:")
        return self


class EventSpec(_Model):
    """Set `variable` to `value` at `time` (s) and hold it, or ramp it linearly to `to`
    between `start` and `end` (s), from its value at `start` or from `from`."""

    variable: Reference
    time: Number | None = Field(None, ge=0, description="s (a set)")
    value: Value | None = Field(None, description="Held value (a set), of the variable's type")
    start: Number | None = Field(None, ge=0, description="s (a ramp)")
    end: Number | None = Field(None, description="s (a ramp)")
    to: Number | None = Field(None, description="Final value (a ramp)")
    from_: Number | None = Field(None, alias="from", description="Initial value (a ramp; default: the value at start)")

    @model_validator(mode="after")
    def _one_form(self) -> EventSpec:
        ramp = (self.start, self.end, self.to, self.from_)
        if self.time is not None and self.value is not None and all(v is None for v in ramp):
            return self
        if self.start is not None and self.end is not None and self.to is not None and \
                self.time is None and self.value is None:
            return self
        raise ValueError("an event is either {variable, time, value} (a set) or {variable, start, end, to[, from]} "
                         "(a ramp)")


class SystemScenario(_Model):
    """A co-simulation of any FMUs (see the module docstring)."""

    name: str = Field(description="Scenario name; default output out/<name>.csv")
    description: str = Field("", max_length=10_000, description="Free text")
    system: SystemSpec
    events: tuple[EventSpec, ...] = Field((), description="Scenario events")
    simulation: SimulationSettings = Field(default_factory=SimulationSettings, description="The run")
    outputs: tuple[Reference, ...] | None = Field(None, description="Recorded variables (None: every output)")

    @field_validator("name")
    @classmethod
    def _plain_name(cls, name: str) -> str:
        return check_name(name)


def semantic_errors(s: SystemScenario) -> list[tuple[tuple, str]]:
    """Mistakes pydantic's per-field checks cannot see: (YAML key path, message)."""
    errors = simulation_errors(s.simulation)
    sim = s.simulation
    for i, event in enumerate(s.events):
        for key in ("time", "start", "end"):
            t = getattr(event, key, None)
            if t is not None and not sim.start_time <= t < sim.stop_time:
                errors.append((("events", i, key), f"{t} s is outside the run [{sim.start_time}, {sim.stop_time}) s"))
        if event.start is not None and not event.end > event.start:
            errors.append((("events", i, "end"), f"{event.end} s must be after start {event.start} s"))
    return errors


class SystemScenarioError(UserError):
    """A system scenario entry that does not fit its FMUs; `path` is its YAML key path."""

    exit_code = 2

    def __init__(self, path: tuple, message: str) -> None:
        super().__init__(message)
        self.path, self.message = path, message


@dataclass
class BuiltSystem:
    """What a run needs, as `system.Built` for the leg: the engine system, events, recorded
    outputs, the FMU files (component -> path), numerical warnings, adaptive watch list."""

    system: System
    events: list
    outputs: tuple[str, ...]
    fmu_files: dict[str, Path]
    warnings: list = field(default_factory=list)
    watch: tuple[str, ...] = ()


# -- SSP ---------------------------------------------------------------------------------------


def read_package(path: Path) -> ssp.Package:
    """The flat system of an SSP package, mistakes as SystemScenarioError."""
    try:
        return ssp.read(path)
    except ssp.SspError as error:
        raise SystemScenarioError(("system", "ssp"), f"'{path}' is not a usable SSP package: {error}") from None


def from_ssp(package: Path) -> SystemScenario:
    """The system scenario that runs an SSP package as it is: its DefaultExperiment (1 ms
    steps), every output recorded."""
    span = read_package(package).experiment
    simulation = SimulationSettings() if span is None else SimulationSettings(start_time=span[0], stop_time=span[1])
    try:
        name = check_name(package.stem)
    except ValueError:
        name = "system"
    return SystemScenario(name=name, system=SystemSpec(ssp=str(package.resolve())), simulation=simulation)


def absolute(s: SystemScenario, base: Path) -> SystemScenario:
    """`s` with its FMU and SSP files as absolute paths (given relative to `base`), to be run
    from anywhere (a sweep's workers, a convergence study)."""
    def resolved(file: str) -> str:
        return str((base / file).resolve())

    spec = s.system
    components = {name: c.model_copy(update={"fmu": resolved(c.fmu)}) for name, c in spec.components.items()}
    ssp_file = None if spec.ssp is None else resolved(spec.ssp)
    return s.model_copy(update={"system": spec.model_copy(update={"components": components, "ssp": ssp_file})})


def connectors(component) -> list[ssp.Connector]:
    """A component's inputs, outputs and parameters as SSP connectors, of SSP's types (FMI 3
    arrays have no SSP connector: their elements are left out)."""
    return [ssp.Connector(v.name, v.causality.value, ssp_type(v),
                          enumeration(component, v) if v.type is VariableType.ENUMERATION else None)
            for v in component.variables.values()
            if v.causality in (Causality.INPUT, Causality.OUTPUT, Causality.PARAMETER) and v.element_of is None]


def package_values(component) -> dict[str, tuple[str, object]]:
    """An FMU component's start values as SSP parameter values, "component.variable" ->
    (SSP type, value): an enumeration's by its item name."""
    values = {}
    for name, value in component.start_values.items():
        variable = component.variables[name]
        if variable.type is VariableType.ENUMERATION:
            value = next(item for item, number in enumeration(component, variable).items if number == value)
        values[f"{component.name}.{name}"] = (ssp_type(variable), value)
    return values


def connection_pairs(system: System) -> list[tuple[str, str]]:
    """The system's connections as ("a.y", "b.u") pairs."""
    names = [c.name for c in system.components]
    return [(f"{names[l.source_component]}.{l.source_variable}", f"{names[l.target_component]}.{l.target_variable}")
            for l in system.links]


def export(s: SystemScenario, built: BuiltSystem, path: Path) -> Path:
    """The system of `s` as an SSP package: its FMUs, connectors (every input, output and
    parameter), connections, start values and the run's span as DefaultExperiment."""
    components = {c.name: (built.fmu_files[c.name], connectors(c)) for c in built.system.components}
    parameters = {k: v for c in built.system.components for k, v in package_values(c).items()}
    return ssp.write(path, s.name, components, connection_pairs(built.system), parameters,
                     (s.simulation.start_time, s.simulation.stop_time))


# -- values of every FMI type ------------------------------------------------------------------


def ssp_type(variable: Variable) -> str:
    """SSP 1.0's type of a variable: Real (Float64, Float32), Integer (every integer width),
    Boolean, String, Enumeration or Binary."""
    if variable.type.continuous:
        return "Real"
    named = {VariableType.BOOLEAN: "Boolean", VariableType.STRING: "String", VariableType.ENUMERATION: "Enumeration",
             VariableType.BINARY: "Binary"}
    return named.get(variable.type, "Integer")


def _declared(component: FmuComponent, variable: Variable):
    """FMPy's description of an FMU variable (of its array, for an element)."""
    name = variable.element_of or variable.name
    return next(v for v in component.model.modelVariables if v.name == name)


def fmi_type(component: FmuComponent, variable: Variable) -> str:
    """The FMI type an FMU declares a variable with (Real, Integer, Float32, Int64, ...)."""
    return _declared(component, variable).type


def enumeration(component: FmuComponent, variable: Variable) -> ssp.Enumeration:
    """The enumeration type of an FMU's Enumeration variable: its name and (item, value)s."""
    declared = _declared(component, variable).declaredType
    return ssp.Enumeration(declared.name, tuple((item.name, int(item.value)) for item in declared.items))


def typed_value(component: FmuComponent, variable: Variable, value) -> float | int | bool | str | bytes:
    """`value` (as the YAML or an SSP package gives it) as the engine takes it for the FMU
    variable (see the module docstring); ValueError saying what the variable needs."""
    kind = variable.type
    if kind.continuous:
        if isinstance(value, str):
            value = magnitude(value, pint_unit(variable.unit))
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError("needs a number (or a string with a unit)")
        return exchanged_value(variable, value)
    if kind is VariableType.BOOLEAN:
        if not isinstance(value, bool):
            raise ValueError("needs true or false")
        return value
    if kind is VariableType.STRING:
        if not isinstance(value, str):
            raise ValueError("needs a string")
        return value
    if kind is VariableType.BINARY:
        try:
            return bytes.fromhex(value)
        except (TypeError, ValueError):
            raise ValueError("needs a string of hexadecimal digits, two per byte") from None
    if kind is VariableType.ENUMERATION and isinstance(value, str):
        items = dict(enumeration(component, variable).items)
        if value not in items:
            listed = ", ".join(f"{name} ({number})" for name, number in items.items())
            raise ValueError(f"needs one of its items {listed}, or its number")
        value = items[value]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
        raise ValueError("needs a whole number")
    exchanged_value(variable, int(value))  # within the type's range
    return int(value)


def _typed(component: FmuComponent, name: str, value, path: tuple):
    """`typed_value` of `component.name`, a mistake as SystemScenarioError at the YAML key `path`."""
    variable = component.variables[name]
    try:
        return typed_value(component, variable, value)
    except ValueError as error:
        raise SystemScenarioError(path, f"{shown(value)}: {component.name}.{name} is {fmi_type(component, variable)} "
                                        f"({variable.causality.value}): {error}") from None


# -- the engine system -------------------------------------------------------------------------


def build_system(s: SystemScenario, base: Path) -> BuiltSystem:
    """The engine system, events and outputs of `s`; FMU paths relative to `base`. Raises
    SystemError (with the YAML key path) for anything the FMUs do not have."""
    spec = s.system
    fmus: dict[str, Path] = {}
    connections: list[tuple[str, str]] = []
    values: dict[str, object] = {}  # "component.variable" -> start value, as given
    origins: dict[str, tuple] = {}  # "component.variable" -> the YAML key path of its start value
    if spec.ssp is not None:
        file = Path(spec.ssp) if Path(spec.ssp).is_absolute() else base / spec.ssp
        if not file.is_file():
            raise SystemScenarioError(("system", "ssp"), f"'{file}' does not exist")
        package = read_package(file)
        fmus, connections, values = dict(package.fmus), list(package.connections), dict(package.parameters)
        origins = dict.fromkeys(values, ("system", "ssp"))
    for name, component in spec.components.items():
        path = Path(component.fmu) if Path(component.fmu).is_absolute() else base / component.fmu
        if not path.is_file():
            raise SystemScenarioError(("system", "components", name, "fmu"), f"FMU file '{path}' does not exist")
        fmus[name] = path
        for variable, value in component.parameters.items():
            values[f"{name}.{variable}"] = value
            origins[f"{name}.{variable}"] = ("system", "components", name, "parameters", variable)
    connections += list(spec.connections)
    values.update(spec.parameters)
    origins.update({reference: ("system", "parameters", reference) for reference in spec.parameters})
    starts: dict[str, dict[str, object]] = {name: {} for name in fmus}
    for reference, value in values.items():
        name, _, variable = reference.partition(".")
        if name not in starts:
            raise SystemScenarioError(origins[reference], f"no component '{name}' (components: {', '.join(fmus)})")
        starts[name][variable] = value
    components = []
    for name, path in fmus.items():
        try:
            probe = FmuComponent(path, name)
            unknown = next((v for v in starts[name] if v not in probe.variables), None)
            if unknown is not None:
                raise SystemScenarioError(origins[f"{name}.{unknown}"],
                                          f"component '{name}' has no variable '{unknown}'")
            typed = {v: _typed(probe, v, value, origins[f"{name}.{v}"]) for v, value in starts[name].items()}
            component = FmuComponent(path, name, typed)
        except ConfigurationError as error:
            raise SystemScenarioError(("system", "components", name), str(error)) from None
        except UserError:
            raise
        components.append(component)
    try:
        system = System(components, [Connection(a, b) for a, b in connections])
    except ConfigurationError as error:
        raise SystemScenarioError(("system", "connections"), str(error)) from None
    events = [_event(system, i, event, s.simulation) for i, event in enumerate(s.events)]
    if s.outputs is None:
        outputs = tuple(f"{c.name}.{v.name}" for c in components for v in c.variables.values()
                        if v.causality is Causality.OUTPUT)
    else:
        outputs = s.outputs
        for i, reference in enumerate(outputs):
            try:
                system.variable(reference)
            except ConfigurationError as error:
                raise SystemScenarioError(("outputs", i), str(error)) from None
    return BuiltSystem(system, events, outputs, fmus)


def _event(system: System, i: int, event: EventSpec, sim: SimulationSettings) -> SetValue | Ramp:
    """The engine event of `events[i]`: its variable an input or changeable parameter of the
    system, a set's value of its type, a ramp on a float variable; mistakes at its YAML key."""
    try:
        component, variable = system.variable(event.variable)
    except ConfigurationError as error:
        raise SystemScenarioError(("events", i, "variable"), str(error)) from None
    if event.value is not None:
        engine_event = SetValue(event.time, event.variable, _typed(component, variable.name, event.value,
                                                                   ("events", i, "value")))
    elif not variable.type.continuous:
        raise SystemScenarioError(("events", i, "variable"), f"{event.variable} is {fmi_type(component, variable)}: a ramp "
                                  "moves float variables only (set it with {time, value})")
    else:
        engine_event = Ramp(event.start, event.end, event.variable, event.to, event.from_)
    try:  # the engine's own checks: causality, variability, array elements
        EventSchedule(system, [engine_event], TimeBase.spanning(sim.start_time, sim.stop_time, sim.step))
    except ConfigurationError as error:
        raise SystemScenarioError(("events", i, "variable"), str(error)) from None
    return engine_event


def engine_algorithm(sim: SimulationSettings, one_thread: bool = False, watch: tuple[str, ...] = ()):
    """The engine algorithm of a scenario's `simulation:` settings; an adaptive run also
    watches `watch` ("component.variable"). ``one_thread``: no second thread steps FMUs."""
    it = Iteration(sim.iterations.tolerance, sim.iterations.max_iterations) if sim.iterations else None
    if sim.algorithm == "jacobi":
        base = Jacobi(extrapolation_order=sim.extrapolation, iteration=it, one_thread=one_thread)
    else:
        base = GaussSeidel(extrapolation_order=sim.extrapolation, iteration=it)
    if sim.adaptive is None:
        return base
    a = sim.adaptive
    return Adaptive(base=base, absolute_tolerance=a.absolute_tolerance, relative_tolerance=a.relative_tolerance,
                    max_step=a.max_step, per_unit_step=False, watch=watch)
