"""Modelica front end: rumoca compiles a `.mo` file into a flat DAE, read here into typed objects.

rumoca (a Modelica compiler) does the parsing, name resolution, modification and flattening;
`Model.to_dict(stage="dae")` gives residual equations ``0 = expr`` over states, their
derivatives, algebraics, inputs and parameters as an expression graph. This module turns
that graph into small immutable expression trees and reports compiler errors with the
file, line and column.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Union

import rumoca

from cosim.errors import UserError

VariableKind = Literal["state", "algebraic", "input", "parameter"]
Causality = Literal["input", "output", "parameter", "local"]


class ModelicaError(UserError):
    """A Modelica source the compiler rejects, with its location."""

    def __init__(self, path: Path, line: int | None, column: int | None, message: str):
        self.path, self.line, self.column, self.message = Path(path), line, column, message
        where = str(path) + (f":{line}" if line else "") + (f":{column}" if line and column else "")
        super().__init__(f"{where}: {message}")


# ---- expression trees -------------------------------------------------------------------


@dataclass(frozen=True)
class Constant:
    value: float


@dataclass(frozen=True)
class Reference:
    """A variable of the flat model; ``derivative`` is der() of a state."""

    variable: int
    derivative: bool = False


@dataclass(frozen=True)
class Time:
    """The independent variable ``time`` (s)."""


@dataclass(frozen=True)
class Operation:
    """An operator or builtin applied to operands: ``add``, ``greater``, ``sin``, ``if`` ..."""

    operator: str
    operands: tuple["Expression", ...]


Expression = Union[Constant, Reference, Time, Operation]


@dataclass(frozen=True)
class Equation:
    residual: Expression  # 0 = residual
    file: str             # file name of the source the equation comes from
    line: int

    @property
    def origin(self) -> str:
        return f"{self.file}:{self.line}"


@dataclass(frozen=True)
class Variable:
    name: str
    kind: VariableKind
    causality: Causality
    start: float
    fixed: bool
    unit: str
    description: str
    min: float | None
    max: float | None
    nominal: float | None = None  # Modelica's nominal attribute (magnitude for the solver's error weights)


@dataclass(frozen=True)
class FlatModel:
    name: str
    description: str
    source: Path
    variables: tuple[Variable, ...]
    equations: tuple[Equation, ...]
    initial_equations: tuple[Equation, ...]
    tolerance: float | None = None
    """The model's ``annotation(experiment(Tolerance = ...))``: its default solver tolerance."""

    def of_kind(self, kind: VariableKind) -> list[int]:
        return [i for i, v in enumerate(self.variables) if v.kind == kind]


# ---- reading rumoca's DAE ---------------------------------------------------------------

_BINARY = {"add", "subtract", "multiply", "divide", "power", "greater", "greater_equal",
           "less", "less_equal", "equal", "not_equal", "and", "or"}


class _GraphReader:
    """Turns rumoca's node table into trees. Builtins and conditionals take their operands
    from one shared operand list, consumed in node order."""

    def __init__(self, dae: dict, path: Path):
        expressions = dae["storage"]["expressions"]
        self.nodes = expressions["nodes"]
        self.provenance = expressions["provenance"]
        self.path = path
        self.sources = {ident: (Path(name).name, body.encode()) for ident, name, body in dae["source_map"]["files"]}
        self.operands: dict[int, list[int]] = {}
        cursor, pool = 0, expressions["operands"]
        for index, node in enumerate(self.nodes):
            count = None
            if "builtin" in node:
                count = node["builtin"]["operand_count"]
            elif "conditional" in node:
                count = node["conditional"]["operand_count"]
            if count is not None:
                self.operands[index] = pool[cursor:cursor + count]
                cursor += count
        self.trees: dict[int, Expression] = {}

    def location(self, span: dict | None) -> tuple[str, int]:
        """(file name, line) of a source span."""
        if not span or span["source"] not in self.sources:
            return self.path.name, 0
        name, body = self.sources[span["source"]]
        return name, body[: span["start"]].count(b"\n") + 1

    def tree(self, index: int) -> Expression:
        if index not in self.trees:
            self.trees[index] = self._build(index)
        return self.trees[index]

    def _build(self, index: int) -> Expression:
        node = self.nodes[index]
        kind, body = next(iter(node.items()))
        if kind == "literal":
            value = next(iter(body.values()))
            if isinstance(value, bool):
                return Constant(float(value))
            if not isinstance(value, (int, float)):
                raise self._unsupported(index, f"literal {value!r}")
            return Constant(float(value))
        if kind == "coordinate":
            if body == "time":
                return Time()
            role, variable = next(iter(body.items()))
            return Reference(variable, derivative=(role == "derivative"))
        if kind == "binary":
            if body["operator"] not in _BINARY:
                raise self._unsupported(index, f"operator {body['operator']!r}")
            return Operation(body["operator"], (self.tree(body["lhs"]), self.tree(body["rhs"])))
        if kind == "unary":
            return Operation(body["operator"], (self.tree(body["operand"]),))
        if kind == "builtin":
            return Operation(body["builtin"], tuple(self.tree(i) for i in self.operands[index]))
        if kind == "conditional":
            if body["operand_count"] != 3:
                raise self._unsupported(index, "if-expression with elseif branches")
            return Operation("if", tuple(self.tree(i) for i in self.operands[index]))
        raise self._unsupported(index, f"expression of kind {kind!r}")

    def _unsupported(self, index: int, what: str) -> ModelicaError:
        provenance = self.provenance[index] if index < len(self.provenance) else None
        name, line = self.location(provenance.get("span") if isinstance(provenance, dict) else None)
        return ModelicaError(self.path.with_name(name), line or None, None, f"{what} is not supported by cosim's Modelica compiler")


def _constant_value(reader: _GraphReader, node: int | None, what: str) -> float | None:
    """Value of an attribute expression that may only involve literals."""
    if node is None:
        return None
    tree = reader.tree(node)
    try:
        return _evaluate(tree)
    except _NotConstant as exc:
        raise ModelicaError(reader.path, None, None,
                            f"{what} depends on another variable ({exc}); only constant expressions are supported") from None


class _NotConstant(Exception):
    pass


_EVALUATE = {
    "add": lambda a, b: a + b, "subtract": lambda a, b: a - b, "multiply": lambda a, b: a * b,
    "divide": lambda a, b: a / b, "power": lambda a, b: a ** b, "negate": lambda a: -a,
}


def _evaluate(tree: Expression) -> float:
    if isinstance(tree, Constant):
        return tree.value
    if isinstance(tree, (Reference, Time)):
        raise _NotConstant("time" if isinstance(tree, Time) else f"variable #{tree.variable}")
    if tree.operator not in _EVALUATE:
        raise _NotConstant(tree.operator)
    return float(_EVALUATE[tree.operator](*(_evaluate(o) for o in tree.operands)))


def _model_description(text: str, name: str) -> str:
    match = re.search(rf"\bmodel\s+{re.escape(name)}\s*\"([^\"]*)\"", text)
    return match.group(1) if match else ""


def _experiment_tolerance(path: Path, text: str) -> float | None:
    """Tolerance of the ``experiment`` annotation in the source (rumoca keeps annotations
    only as text); must be a positive number."""
    code = re.sub(r"//[^\n]*|/\*.*?\*/", "", text, flags=re.S)
    match = re.search(r"\bexperiment\s*\(([^)]*)\)", code)
    if match is None:
        return None
    found = re.search(r"\bTolerance\s*=\s*([^,\s)]+)", match.group(1))
    if found is None:
        return None
    line = text[: text.find("experiment")].count("\n") + 1
    try:
        tolerance = float(found.group(1))
    except ValueError:
        raise ModelicaError(path, line, None, f"experiment Tolerance must be a number, got {found.group(1)!r}") from None
    if not 0 < tolerance < 1:
        raise ModelicaError(path, line, None, f"experiment Tolerance must lie in (0, 1), got {tolerance:g}")
    return tolerance


def _locate(text: str, message: str) -> int | None:
    """Line of the first identifier quoted in a compiler message, for errors rumoca reports
    without a position."""
    for name in re.findall(r"'([A-Za-z_][\w.]*)'", message):
        for number, line in enumerate(text.splitlines(), start=1):
            code = line.split("//")[0]
            if re.search(rf"(?<![\w.]){re.escape(name)}(?![\w])", code):
                return number
    return None


def _first_line(message: str) -> str:
    return next((ln.strip() for ln in message.splitlines() if ln.strip()), message)


def check_syntax(path: Path, text: str) -> None:
    """Raises ModelicaError at the first syntax error rumoca finds."""
    for diagnostic in rumoca.validate_source(text):
        if diagnostic.level == "error":
            detail = re.findall(r"╰── (.*)", diagnostic.message)
            message = detail[0] if detail else _first_line(diagnostic.message)
            position = re.search(r"\[[^\]:]*:(\d+):(\d+)\]", diagnostic.message)
            line, column = (int(position[1]), int(position[2])) if position else (diagnostic.line, diagnostic.column)
            raise ModelicaError(path, line, column, message)


TRANSLATED = {"variables", "continuous_equation_operations", "initialization_equation_operations",
              "expressions", "predefined_string_declaration", "value_types", "flat_type_ids",
              "value_type_provenance"}
"""rumoca DAE storage this front end reads (or that only describes what it reads)."""
EVENT_INDEX = {"relations", "conditions", "roots", "time_events"}
"""Storage rumoca derives from the conditions of if-expressions (zero crossings, time
instants): the if-expressions are translated and evaluated without event location, so
these are not needed."""
UNSUPPORTED = {
    "event_actions": "a when-clause (reinit or assignment)",
    "discrete_real_equations": "a discrete-time equation (when-clause or sampled)",
    "discrete_value_owners": "a discrete variable",
    "model_event_transactions": "a when-clause",
    "initial_discrete_values": "a discrete variable",
    "previous_values": "pre()",
    "structured_roots": "an event condition",
    "clocks": "a clock",
    "clock_ownerships": "a clocked partition",
    "delays": "delay()",
    "terminals": "terminal()",
    "domains": "an array (or a for-equation)",
    "functions": "a function",
    "initial_parameter_values": "a parameter computed at initialisation",
}
"""Storage kinds of rumoca's DAE that cosim does not translate, by the construct they come
from. Any other storage kind that is not empty is refused too, so nothing is dropped."""


def _read_text(path: Path) -> str:
    """The source as text; a file that is not UTF-8 is a ModelicaError at the first bad byte."""
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise ModelicaError(path, line, None, f"the file is not UTF-8 text (byte 0x{data[error.start]:02x}); "
                                              "Modelica sources are UTF-8") from None


def _first_span(item) -> dict | None:
    """The first source span found in a storage item (a nested dict of rumoca's IR)."""
    if isinstance(item, dict):
        if "span" in item and isinstance(item["span"], dict):
            return item["span"]
        for value in item.values():
            span = _first_span(value)
            if span is not None:
                return span
    elif isinstance(item, list):
        for value in item:
            span = _first_span(value)
            if span is not None:
                return span
    return None


def _refuse_untranslated(storage: dict, reader: "_GraphReader", path: Path) -> None:
    """ModelicaError (file:line, construct) for the first item of a storage kind not translated."""
    found = []
    for kind, items in storage.items():
        if kind in TRANSLATED or kind in EVENT_INDEX or not items:
            continue
        what = UNSUPPORTED.get(kind, f"a construct rumoca stores as {kind!r}")
        for item in items if isinstance(items, list) else [items]:
            name, line = reader.location(_first_span(item))
            found.append((line or 0, name, what))
    if found:
        line, name, what = min(found)
        raise ModelicaError(path.with_name(name), line or None, None,
                            f"{what} is not supported by cosim's Modelica compiler (continuous-time models only)")


def load(path: Path, model: str | None = None) -> FlatModel:
    """Compiles the Modelica class ``model`` (default: the file's stem) from ``path``."""
    path = Path(path)
    name = model or path.stem
    text = _read_text(path)
    for neighbour in sorted(path.parent.glob("*.mo")):  # rumoca reads every file of the folder
        _read_text(neighbour)
    check_syntax(path, text)
    try:
        compiled = rumoca.Session().load(str(path), model=name)
    except rumoca.RumocaError as exc:
        message = _first_line(str(exc)).removeprefix(f"{name} could not be compiled: ")
        raise ModelicaError(path, _locate(text, message), None, message) from None
    dae = compiled.to_dict(stage="dae")
    reader = _GraphReader(dae, path)
    storage = dae["storage"]
    _refuse_untranslated(storage, reader, path)
    variables = []
    for raw in storage["variables"]:
        attributes = raw["attributes"]
        role = raw["role"]
        kind = {"output": "algebraic", "local": "algebraic"}.get(role, role)
        if kind not in ("state", "algebraic", "input", "parameter"):
            raise ModelicaError(path, None, None, f"variable {raw['name']}: role {role!r} is not supported")
        value_node = attributes["binding"] if kind == "parameter" and attributes["binding"] is not None else attributes["start"]
        start = _constant_value(reader, value_node, f"the value of {raw['name']}") or 0.0
        fixed = attributes["fixed"]
        causality = attributes["causality"]
        nominal = _constant_value(reader, attributes["nominal"], f"nominal of {raw['name']}")
        if nominal is not None and not nominal > 0:
            raise ModelicaError(path, None, None, f"variable {raw['name']}: nominal must be positive, got {nominal:g}")
        variables.append(Variable(
            name=raw["name"], kind=kind,
            causality=causality if causality in ("input", "output", "parameter") else "local",
            start=start, fixed=bool(fixed[0]) if fixed else kind == "state",
            unit=attributes["unit"] or "", description=attributes["description"] or "",
            min=_constant_value(reader, attributes["min"], f"min of {raw['name']}"),
            max=_constant_value(reader, attributes["max"], f"max of {raw['name']}"),
            nominal=nominal,
        ))

    def equations(key: str) -> tuple[Equation, ...]:
        found = []
        for operation in storage[key]:
            if "residual" not in operation:
                kind = next(iter(operation))
                what = "an array equation" if kind == "structured" else f"an equation of kind {kind!r}"
                name, line = reader.location(_first_span(operation))
                raise ModelicaError(path.with_name(name), line or None, None,
                                    f"{what} is not supported by cosim's Modelica compiler (scalar equations only)")
            body = operation["residual"]
            found.append(Equation(reader.tree(body["residual"]), *reader.location(body["provenance"].get("span"))))
        return tuple(found)

    return FlatModel(
        name=name, description=_model_description(text, name), source=path,
        variables=tuple(variables), equations=equations("continuous_equation_operations"),
        initial_equations=equations("initialization_equation_operations"),
        tolerance=_experiment_tolerance(path, text),
    )
