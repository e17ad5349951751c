"""C code for one model: the CasADi-generated numerics and the model's tables (runtime/model.h).

Value references are assigned here, once, and the same `variable_layout` feeds both the C
tables and modelDescription.xml, so the two cannot disagree.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import casadi as ca

from cosim.toolchain import units
from cosim.toolchain.frontend import Variable
from cosim.toolchain.symbolic import (RADAU_ALPHA, RADAU_B, RADAU_BETA, RADAU_C, RADAU_D, RADAU_GAMMA0, RADAU_T,
                                      RADAU_T_INVERSE, ModelNumerics)

Causality = Literal["input", "output", "parameter", "local"]


@dataclass(frozen=True)
class LayoutEntry:
    """One FMU variable: its value reference, Modelica variable and role in the storage."""

    value_reference: int
    name: str
    causality: Causality
    role: Literal["state", "algebraic", "input", "parameter", "derivative", "solver"]
    start: float
    fixed: bool
    unit: str
    description: str
    min: float | None = None
    max: float | None = None
    nominal: float | None = None  # None: the default 1 (not written to modelDescription.xml)
    feedthrough: tuple[int, ...] = ()  # value references of inputs this output depends on directly
    initial_feedthrough: tuple[int, ...] = ()  # value references of the knowns (inputs, parameters,
    # fixed states) this output depends on in Initialization Mode


SOLVER_SETTINGS = (
    ("solver.rtol", 1e-6, "1", "Relative tolerance of the FMU's internal Radau IIA solver", 1e-14, 1e-2),
    ("solver.atol", 1e-6, "1", "Absolute tolerance of the internal solver, per unit of each variable's nominal (weight atol*nominal + rtol*abs(x))", 1e-20, 1.0),
    ("solver.h_max", 0.0, "s", "Largest internal substep; 0 lets the error control decide", 0.0, 1e3),
)
"""The solver's FMU parameters (name, default, unit, description, min, max). A model's
``annotation(experiment(Tolerance = tol))`` sets the defaults of solver.rtol and solver.atol."""


def solver_defaults(numerics: ModelNumerics) -> list[float]:
    """The solver settings' start values for this model (see SOLVER_SETTINGS)."""
    tolerance = numerics.model.tolerance
    return [tolerance if tolerance is not None and name in ("solver.rtol", "solver.atol") else default
            for name, default, *_ in SOLVER_SETTINGS]


def variable_layout(numerics: ModelNumerics) -> list[LayoutEntry]:
    """Every FMU variable in value-reference order: [x | z | u | p | xdot | solver settings]."""
    variables = numerics.model.variables
    entries: list[LayoutEntry] = []

    def add(variable: Variable, role, **overrides):
        fields = dict(value_reference=len(entries), name=variable.name, causality=variable.causality, role=role,
                      start=variable.start, fixed=variable.fixed, unit=variable.unit,
                      description=variable.description, min=variable.min, max=variable.max,
                      nominal=variable.nominal)
        fields.update(overrides)
        entries.append(LayoutEntry(**fields))

    for index in numerics.states:
        add(variables[index], "state")
    input_base = len(numerics.states) + len(numerics.algebraics)
    known_base = {"state": 0, "input": input_base, "parameter": input_base + len(numerics.inputs)}
    for position, index in enumerate(numerics.algebraics):
        add(variables[index], "algebraic",
            feedthrough=tuple(input_base + j for j in numerics.feedthrough[position]),
            initial_feedthrough=tuple(sorted(known_base[kind] + k for kind, k in numerics.initial_feedthrough[position])))
    for index in numerics.inputs:
        add(variables[index], "input")
    for index in numerics.parameters:
        add(variables[index], "parameter")
    for index in numerics.states:
        state = variables[index]
        add(state, "derivative", name=f"der({state.name})", causality="local", start=0.0, fixed=False,
            unit=units.per_second(state.unit), description=f"Time derivative of {state.name}", min=None, max=None,
            nominal=None)
    for (name, _, unit, description, low, high), start in zip(SOLVER_SETTINGS, solver_defaults(numerics)):
        entries.append(LayoutEntry(len(entries), name, "parameter", "solver", start, True, unit, description, low, high))
    return entries


def _c_string(text: str) -> str:
    return json.dumps(text)  # a JSON string literal is a valid C string literal for ASCII text


def _c_doubles(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}" if values else "{0}"


def _c_bounds(values, none: str) -> str:
    """A C array of bounds, ``none`` (a C expression) where a bound is None."""
    return "{" + ", ".join(none if v is None else repr(float(v)) for v in values) + "}"


def _c_ints(values) -> str:
    return "{" + ", ".join(str(int(v)) for v in values) + "}" if values else "{0}"


def write_model_sources(numerics: ModelNumerics, token: str, directory: Path) -> list[Path]:
    """Writes model_equations.c (CasADi) and model.c (tables) into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    generator = ca.CodeGenerator("model_equations.c", {"with_header": False, "with_export": False,
                                                        "casadi_int": "long long int", "casadi_real": "double"})
    for function in (numerics.init, numerics.algebraic, numerics.stage_residual, numerics.outputs):
        generator.add(function)
    generator.generate(str(directory) + "/")

    layout = variable_layout(numerics)
    model_values = [e for e in layout if e.role != "solver"]
    functions = "\n".join(
        f"int {f}(const double **arg, double **res, long long *iw, double *w, int mem);\n"
        f"int {f}_work(long long *sz_arg, long long *sz_res, long long *sz_iw, long long *sz_w);"
        for f in ("model_init", "model_algebraic", "model_stage_residual", "model_outputs"))
    origins = numerics.residual_origins or ("(none)",)
    source = f"""/* Generated by cosim.toolchain from {numerics.model.source.name}: the tables of model {numerics.model.name}. */
#include "model.h"

#include <math.h>

{functions}

static const char *const NAMES[] = {{{", ".join(_c_string(e.name) for e in model_values)}}};
static const double START[] = {_c_doubles(e.start for e in model_values)};
static const double NOMINAL[] = {_c_doubles(1.0 if e.nominal is None else e.nominal for e in model_values)};
static const int ZR_INDEX[] = {_c_ints(numerics.implicit)};
static const int FREE_INDEX[] = {_c_ints(numerics.free_states)};
static const char *const EQUATION_ORIGIN[] = {{{", ".join(_c_string(o) for o in origins)}}};
static const double RADAU_NODES[] = {_c_doubles(RADAU_C)};
static const double RADAU_WEIGHTS[] = {_c_doubles(RADAU_B)};
static const double RADAU_ERROR_WEIGHTS[] = {_c_doubles(RADAU_D)};
static const double RADAU_T[] = {_c_doubles(t for row in RADAU_T for t in row)};
static const double RADAU_T_INVERSE[] = {_c_doubles(t for row in RADAU_T_INVERSE for t in row)};
static const double SOLVER_DEFAULTS[] = {_c_doubles(solver_defaults(numerics))};
static const double MIN[] = {_c_bounds((e.min for e in layout), "-INFINITY")};
static const double MAX[] = {_c_bounds((e.max for e in layout), "INFINITY")};

const ModelInfo MODEL = {{
    {_c_string(numerics.model.name)}, {_c_string(token)},
    {len(numerics.states)}, {len(numerics.algebraics)}, {len(numerics.inputs)}, {len(numerics.parameters)},
    {len(numerics.implicit)}, {len(numerics.free_states)}, {len(model_values)},
    {int(numerics.derivatives is not None)},
    NAMES, START, NOMINAL, ZR_INDEX, FREE_INDEX, EQUATION_ORIGIN,
    {{model_init, model_init_work}},
    {{model_algebraic, model_algebraic_work}},
    {{model_stage_residual, model_stage_residual_work}},
    {{model_outputs, model_outputs_work}},
    RADAU_NODES, RADAU_WEIGHTS, RADAU_ERROR_WEIGHTS,
    {{RADAU_T, RADAU_T_INVERSE, {RADAU_GAMMA0!r}, {RADAU_ALPHA!r}, {RADAU_BETA!r}}},
    SOLVER_DEFAULTS, MIN, MAX
}};
"""
    model_c = directory / "model.c"
    model_c.write_text(source)
    return [directory / "model_equations.c", model_c]
