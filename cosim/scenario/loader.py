"""YAML scenario file -> typed `Scenario`, every mistake reported in one line:

    scenarios/x.yaml:7: simulation.algorithm: 'jakobi' is not one of jacobi, gauss_seidel

The YAML is composed into nodes first so that each key path keeps its line number.
Command-line overrides (`Override`, ``--set simulation.step=0.002``) are set into the file's
data before it is validated, so they are typed and checked exactly like the file's keys; a
mistake in one names the option instead of a line:

    --set simulation.step=abc: simulation.step: 'abc': input should be a valid number
"""

from __future__ import annotations

import copy
import re
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError

from cosim.errors import UserError

from .schema import Scenario, semantic_errors


class ScenarioError(UserError):
    """A mistake in a scenario file (exit code 2)."""

    exit_code = 2


Path_ = tuple  # a YAML key path: str keys and int list indices


def format_path(path: Path_) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


@dataclass(frozen=True)
class Override:
    """A scenario key set from the command line: ``value`` (as YAML gives it) at key ``path``;
    ``option`` is how the user wrote it (``--set simulation.step=0.002``), named in errors."""

    path: Path_
    value: Any
    option: str

    @classmethod
    def parse(cls, text: str, option: str = "--set") -> "Override":
        """``KEY.PATH=VALUE``; the value is read as a YAML scalar or flow collection
        (``0.5``, ``jacobi``, ``[100, 0]``, ``{Kp: 40, Kd: 1}``, ``null``)."""
        key, equals, raw = text.partition("=")
        if not equals or not key.strip():
            raise ScenarioError(f"{option} {text}: expected KEY.PATH=VALUE, e.g. {option} simulation.stop_time=0.5")
        return cls.of(key.strip(), raw, f"{option} {text}")

    @classmethod
    def of(cls, key: str, raw: str, option: str) -> "Override":
        """The override of ``key`` (a key path) by the YAML text ``raw``."""
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError as error:
            problem = " ".join(str(getattr(error, "problem", None) or error).split())
            raise ScenarioError(f"{option}: not a YAML value: {problem}") from None
        return cls(parse_key(key), value, option)


class Document:
    """Data of a YAML file plus the line of every key path (value line and key line), and
    the command-line option behind every overridden key path."""

    def __init__(self, file: Path, text: str) -> None:
        self.file = file
        self.overridden: dict[Path_, str] = {}
        self.value_lines: dict[Path_, int] = {}
        self.key_lines: dict[Path_, int] = {}
        loader = yaml.SafeLoader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                raise ScenarioError(f"{file}:1: the file is empty (expected a mapping with at least 'name')")
            self.data = loader.construct_document(node)
        except yaml.MarkedYAMLError as error:
            mark = error.problem_mark or error.context_mark
            line = mark.line + 1 if mark else 1
            problem = " ".join(str(error.problem or error).split())
            raise ScenarioError(f"{file}:{line}: YAML syntax error: {problem}") from None
        except yaml.YAMLError as error:
            raise ScenarioError(f"{file}: YAML error: {' '.join(str(error).split())}") from None
        finally:
            loader.dispose()
        self._walk(node, ())

    def _walk(self, node: yaml.Node, path: Path_) -> None:
        self.value_lines[path] = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                k = key.value
                self.key_lines[path + (k,)] = key.start_mark.line + 1
                self._walk(value, path + (k,))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self._walk(item, path + (i,))

    def line(self, path: Path_, key: bool = False) -> int:
        """Line of `path`, or of its nearest ancestor present in the file."""
        path = tuple(path)
        while True:
            table = self.key_lines if key else self.value_lines
            if path in table:
                return table[path]
            if path in self.key_lines:
                return self.key_lines[path]
            if not path:
                return 1
            path = path[:-1]

    def override(self, overrides: tuple[Override, ...]) -> None:
        """Set every override into the data (its key path checked against the schema)."""
        for override in overrides:
            problem = check_key(override.path, self.data)
            if problem:
                raise ScenarioError(f"{override.option}: {problem}")
            set_key(self.data, override.path, override.value)
            self.overridden[override.path] = override.option

    def error(self, path: Path_, message: str, key: bool = False) -> ScenarioError:
        path = tuple(path)
        # an override owns the mistakes in what it set, above it, and beside it (a key it left missing)
        owners = [p for p in self.overridden if path[:len(p)] == p or p[:len(path)] == path
                  or (len(p) > 1 and path[:len(p) - 1] == p[:-1])]
        if owners:
            return ScenarioError(f"{self.overridden[max(owners, key=len)]}: {format_path(path)}: {message}")
        return ScenarioError(f"{self.file}:{self.line(path, key)}: {format_path(path)}: {message}")


def _model_at(path: Path_) -> type[BaseModel] | None:
    """The pydantic model that owns the keys at `path` (for listing allowed keys)."""
    model: Any = Scenario
    for part in path:
        if isinstance(part, int) or not (isinstance(model, type) and issubclass(model, BaseModel)):
            model = _unwrap(model)
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        model = field.annotation
        model = strip_optional(model)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def strip_optional(annotation: Any) -> Any:
    """Optional[X] -> X."""
    if get_origin(annotation) in (Union, types.UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return annotation


def _unwrap(annotation: Any) -> Any:
    """Element type of tuple[X, ...] / list[X] / dict[K, X]."""
    annotation = strip_optional(annotation)
    args = get_args(annotation)
    if not args:
        return None
    return strip_optional(args[-1] if get_origin(annotation) is dict else args[0])


def error_message(error: dict) -> tuple[Path_, str, bool]:
    """(key path, message, whether the key itself is at fault) of one pydantic error."""
    loc = tuple(p for p in error["loc"])
    kind = error["type"]
    given = error.get("input")
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1])
        allowed = f" (allowed: {', '.join(model.model_fields)})" if model else ""
        return loc, f"unknown key '{loc[-1]}'{allowed}", True
    if kind == "literal_error":
        # For a list of choices pydantic's loc ends with the index; keep it.
        choices = re.findall(r"'([^']*)'|(\d+)", error["ctx"]["expected"])
        names = ", ".join(a or b for a, b in choices)
        return loc, f"{given!r} is not one of {names}", False
    if kind == "missing":
        return loc, "is required", True
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        bound = next(iter(error["ctx"].values()))
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        return loc, f"{given!r} must be {op} {bound}", False
    if kind == "value_error":  # raised by a validator of ours (a unit): its message is the whole story
        return loc, str(error["ctx"]["error"]), False
    text = error["msg"]
    if given is not None and not isinstance(given, (dict, list)):
        text = f"{given!r}: {text[0].lower()}{text[1:]}"
    return loc, text, False


def parse(text: str, file: Path | str = "<scenario>", overrides: tuple[Override, ...] = ()) -> tuple[Scenario, Document]:
    """Validate YAML text under ``overrides``; raise ScenarioError (one line) on the first mistake."""
    doc = Document(Path(file), text)
    if not isinstance(doc.data, dict):
        raise doc.error((), f"expected a mapping of keys, got {type(doc.data).__name__}")
    doc.override(overrides)
    scenario, path, message, key = validate(doc.data, doc.line)
    if scenario is None:
        raise doc.error(path, message, key)
    return scenario, doc


def validate(data: dict, line=None) -> tuple[Scenario | None, Path_, str, bool]:
    """(Scenario, (), "", False), or (None, key path, message, whether the key itself is at
    fault) for the first mistake; ``line(path)`` orders pydantic's errors as in the file."""
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as errors:
        listed = errors.errors()
        first = min(listed, key=lambda e: line(tuple(e["loc"]))) if line else listed[0]
        return (None, *error_message(first))
    for path, message in semantic_errors(scenario):
        return None, tuple(path), message, False
    return scenario, (), "", False


def read(file: str | Path) -> str:
    """The text of a scenario (or sweep) file; a missing or unreadable file is a ScenarioError."""
    file = Path(file)
    try:
        return file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{file}: no such file") from None
    except OSError as error:
        raise ScenarioError(f"{file}: cannot read: {error.strerror}") from None


def check(scenario: Scenario, doc: Document):
    """Build the system once to check names against the models; returns the `Built`."""
    from .system import ModelError, build

    try:
        return build(scenario, doc.file.parent)
    except ModelError as error:
        raise doc.error(error.path, error.message) from None


def load(file: str | Path, overrides: tuple[Override, ...] = ()) -> tuple[Scenario, Document]:
    """(Scenario, Document) of a scenario file under ``overrides``, every mistake as ScenarioError."""
    return parse(read(file), file, overrides)


def load_built(file: str | Path, overrides: tuple[Override, ...] = ()):
    """(Scenario, Built system, file text) of a scenario file under ``overrides``, every
    mistake as ScenarioError."""
    text = read(file)
    scenario, doc = parse(text, file, overrides)
    built = check(scenario, doc)
    return built.scenario, built, text


# -- key paths (overrides, sweep axes) ------------------------------------------------------


def parse_key(key: str) -> tuple:
    """'external_forces.0.force' or 'external_forces[0].force' -> ('external_forces', 0, 'force')."""
    parts = re.findall(r"[^.\[\]]+", key)
    return tuple(int(p) if p.isdigit() else p for p in parts)


def check_key(path: tuple, data: Any) -> str | None:
    """Why `path` is not a key of the Scenario schema (given the base's `data`), or None."""
    annotation: Any = Scenario
    if not path:
        return "is empty (expected a key path such as muscle.K)"
    for depth, part in enumerate(path):
        where = format_path(path[:depth])
        annotation = strip_optional(annotation)
        origin = get_origin(annotation)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            if part not in annotation.model_fields:
                owner = f"'{where}'" if depth else "a scenario"
                return f"'{part}' is not a key of {owner} (allowed: {', '.join(annotation.model_fields)})"
            annotation = annotation.model_fields[part].annotation
        elif origin is dict:
            key_type, annotation = get_args(annotation)
            names = get_args(key_type) if get_origin(key_type) is Literal else ()
            if names and part not in names:
                return f"'{part}' is not a key of '{where}' (allowed: {', '.join(map(str, names))})"
        elif origin in (tuple, list):
            args = get_args(annotation)
            length = len(data) if isinstance(data, (list, tuple)) else 0
            if args and args[-1] is not Ellipsis and origin is tuple:
                length = len(args)
            if not isinstance(part, int):
                return f"'{where}' is a list: expected an index, got '{part}'"
            if part >= length:
                return f"index {part} is out of range: '{where}' has {length} item(s) in the base scenario"
            annotation = args[0] if (origin is list or args[-1] is Ellipsis) else args[part]
        else:
            name = getattr(annotation, "__name__", str(annotation))
            return f"'{where}' is a {name} value: it has no key '{part}'"
        data = data.get(part) if isinstance(data, dict) else (
            data[part] if isinstance(data, (list, tuple)) and isinstance(part, int) and part < len(data) else None)
    return None


def set_key(data: dict, path: tuple, value: Any) -> None:
    """Set `value` at `path` in the scenario data (a checked path), creating absent mappings."""
    node = data
    for i, part in enumerate(path[:-1]):
        nxt = node[part] if isinstance(part, int) else node.get(part)
        if nxt is None:
            nxt = {}
            node[part] = nxt
        elif isinstance(nxt, tuple):
            nxt = list(nxt)
            node[part] = nxt
        node = nxt
    node[path[-1]] = copy.deepcopy(value)

