"""YAML scenario file -> typed `Scenario`, every mistake reported in one line:

    scenarios/x.yaml:7: simulation.algorithm: 'jakobi' is not one of jacobi, gauss_seidel

The YAML is composed into nodes first so that each key path keeps its line number. Before
that, the file is bounded: a regular file of at most `MAX_BYTES` of UTF-8 text, and a
document of at most `MAX_DEPTH` levels of nesting and `MAX_NODES` nodes once every alias is
expanded (counted on the parser's event stream, so an alias bomb fails before any Python
object is built); a key given twice in one mapping is an error, not "the last wins".
"""

from __future__ import annotations

import os
import re
import stat
import types
from pathlib import Path
from typing import Any, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError

from cosim.errors import UserError

from . import ssp, systems
from .schema import Scenario, semantic_errors


class ScenarioError(UserError):
    """A mistake in a scenario file (exit code 2)."""

    exit_code = 2


Path_ = tuple  # a YAML key path: str keys and int list indices

MAX_BYTES = 256 * 1024
"""Largest scenario or sweep file read, bytes (the shipped ones are under 2 KiB)."""
MAX_DEPTH = 32
"""Deepest nesting of mappings and lists in a document (the schema needs 4)."""
MAX_NODES = 20_000
"""Most YAML nodes in a document with every alias expanded (a scenario listing every output
of the walking system has about 300)."""


def format_path(path: Path_) -> str:
    text = ""
    for part in path:
        part = part if isinstance(part, int) or len(str(part)) <= 60 else f"{str(part)[:57]}..."
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader reading numbers as YAML 1.2 does: `1e-3` and `1e400` are floats
    (YAML 1.1 wants a dot, `1.0e-3`, and would read them as strings)."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:float"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(  # after the int resolver, so that 12 stays an int
    "tag:yaml.org,2002:float",
    re.compile(r"""^[-+]?(?:[0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                   |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                   |[0-9][0-9_]*[eE][-+]?[0-9]+
                   |\.(?:inf|Inf|INF))$
                |^\.(?:nan|NaN|NAN)$""", re.X),
    list("-+0123456789."))


class Document:
    """Data of a YAML file plus the line of every key path (value line and key line)."""

    def __init__(self, file: Path, text: str) -> None:
        self.file = file
        self.value_lines: dict[Path_, int] = {}
        self.key_lines: dict[Path_, int] = {}
        try:
            self._bound(text)
            loader = _Loader(text)
            try:
                node = loader.get_single_node()
                if node is None:
                    raise ScenarioError(f"{file}:1: the file is empty (expected a mapping with at least 'name')")
                self._walk(node, ())
                self.data = loader.construct_document(node)
            finally:
                loader.dispose()
        except yaml.MarkedYAMLError as error:
            mark = error.problem_mark or error.context_mark
            line = mark.line + 1 if mark else 1
            problem = " ".join(str(error.problem or error).split())
            raise ScenarioError(f"{file}:{line}: YAML syntax error: {problem}") from None
        except yaml.YAMLError as error:
            raise ScenarioError(f"{file}: YAML error: {' '.join(str(error).split())}") from None

    def _bound(self, text: str) -> None:
        """Depth and alias-expanded node count of the document, from the event stream."""
        nodes, open_collections, sizes = 0, [], {}
        for event in yaml.parse(text, Loader=_Loader):
            line = event.start_mark.line + 1
            if isinstance(event, yaml.AliasEvent):
                if any(anchor == event.anchor for anchor, _ in open_collections):
                    raise ScenarioError(f"{self.file}:{line}: alias *{event.anchor} refers to a mapping or "
                                        "list that contains it")
                nodes += sizes.get(event.anchor, 1)
            elif isinstance(event, (yaml.ScalarEvent, yaml.CollectionStartEvent)):
                nodes += 1
                if isinstance(event, yaml.ScalarEvent):
                    sizes[event.anchor] = 1
                else:
                    open_collections.append((event.anchor, nodes - 1))
                    if len(open_collections) > MAX_DEPTH:
                        raise ScenarioError(f"{self.file}:{line}: nesting deeper than {MAX_DEPTH} levels")
            elif isinstance(event, yaml.CollectionEndEvent):
                anchor, before = open_collections.pop()
                sizes[anchor] = nodes - before
            if nodes > MAX_NODES:
                raise ScenarioError(f"{self.file}:{line}: more than {MAX_NODES} values once aliases are "
                                    "expanded (an alias bomb?)")

    def _walk(self, node: yaml.Node, path: Path_) -> None:
        self.value_lines[path] = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                if not isinstance(key, yaml.ScalarNode):
                    raise ScenarioError(f"{self.file}:{key.start_mark.line + 1}: {format_path(path)}: "
                                        "a key must be a plain name, not a mapping or list")
                k = key.value
                if path + (k,) in self.key_lines and key.tag != "tag:yaml.org,2002:merge":
                    raise ScenarioError(f"{self.file}:{key.start_mark.line + 1}: {format_path(path + (k,))}: "
                                        f"key given twice (also on line {self.key_lines[path + (k,)]})")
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

    def error(self, path: Path_, message: str, key: bool = False) -> ScenarioError:
        return ScenarioError(f"{self.file}:{self.line(path, key)}: {format_path(path)}: {message}")


def scenario_model(data: Any) -> type[BaseModel]:
    """The schema of a document: a system scenario (a `system:` key) or a leg scenario."""
    return systems.SystemScenario if isinstance(data, dict) and "system" in data else Scenario


def _model_at(path: Path_, root: type[BaseModel] = Scenario) -> type[BaseModel] | None:
    """The pydantic model that owns the keys at `path` (for listing allowed keys)."""
    model: Any = root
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


def error_message(error: dict, root: type[BaseModel] = Scenario) -> tuple[Path_, str, bool]:
    """(key path, message, whether the key itself is at fault) of one pydantic error."""
    loc = tuple(p for p in error["loc"])
    kind = error["type"]
    given = error.get("input")
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1], root)
        allowed = f" (allowed: {', '.join(model.model_fields)})" if model else ""
        return loc, f"unknown key {shown(loc[-1])}{allowed}", True
    if kind == "literal_error":
        # For a list of choices pydantic's loc ends with the index; keep it.
        choices = re.findall(r"'([^']*)'|(\d+)", error["ctx"]["expected"])
        names = ", ".join(a or b for a, b in choices)
        return loc, f"{shown(given)} is not one of {names}", False
    if kind == "missing":
        return loc, "is required", True
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        bound = next(iter(error["ctx"].values()))
        op = {"greater_than": ">", "greater_than_equal": ">=", "less_than": "<", "less_than_equal": "<="}[kind]
        return loc, f"{shown(given)} must be {op} {bound}", False
    text = str(error["ctx"]["error"]) if kind == "value_error" else error["msg"]
    if given is not None and not isinstance(given, (dict, list)):
        text = f"{shown(given)}: {text[0].lower()}{text[1:]}"
    return loc, text, False


def shown(value: Any, width: int = 60) -> str:
    """repr of a given value for a one-line message, cut to about `width` characters."""
    text = repr(value)
    return text if len(text) <= width else f"{text[:width - 3]}..."


def parse(text: str, file: Path | str = "<scenario>") -> tuple[Scenario, Document]:
    """Validate YAML text; raise ScenarioError (one line) on the first mistake."""
    doc = Document(Path(file), text)
    if not isinstance(doc.data, dict):
        raise doc.error((), f"expected a mapping of keys, got {type(doc.data).__name__}")
    scenario, path, message, key = validate(doc.data, doc.line)
    if scenario is None:
        raise doc.error(path, message, key)
    return scenario, doc


def validate(data: dict, line=None) -> tuple[Scenario | None, Path_, str, bool]:
    """(Scenario, (), "", False), or (None, key path, message, whether the key itself is at
    fault) for the first mistake; ``line(path)`` orders pydantic's errors as in the file."""
    model = scenario_model(data)
    try:
        scenario = model.model_validate(data)
    except ValidationError as errors:
        listed = errors.errors()
        first = min(listed, key=lambda e: line(tuple(e["loc"]))) if line else listed[0]
        return (None, *error_message(first, model))
    found = systems.semantic_errors(scenario) if model is systems.SystemScenario else semantic_errors(scenario)
    for path, message in found:
        return None, tuple(path), message, False
    return scenario, (), "", False


def read(file: str | Path) -> str:
    """The text of a scenario (or sweep) file; a missing, unreadable, special (folder, device,
    FIFO), oversized or non-UTF-8 file is a ScenarioError. The file type is checked before
    opening (opening a FIFO would wait for a writer) and at most MAX_BYTES + 1 are read."""
    file = Path(file)
    try:
        info = os.stat(file)
        if not stat.S_ISREG(info.st_mode):
            kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file (a device, FIFO or socket)"
            raise ScenarioError(f"{file}: is {kind}, expected a YAML file")
        with open(file, "rb") as stream:
            data = stream.read(MAX_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{file}: no such file") from None
    except OSError as error:
        raise ScenarioError(f"{file}: cannot read: {error.strerror}") from None
    if len(data) > MAX_BYTES:
        raise ScenarioError(f"{file}: larger than {MAX_BYTES // 1024} KiB, expected a YAML scenario or sweep file")
    if b"\0" in data:
        line = data.count(b"\n", 0, data.index(b"\0")) + 1
        raise ScenarioError(f"{file}:{line}: a NUL byte: not a text file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise ScenarioError(f"{file}:{line}: not UTF-8 text (byte 0x{data[error.start]:02x})") from None


def build(scenario: Scenario | systems.SystemScenario, base: Path):
    """The `system.Built` of a leg scenario or the `systems.BuiltSystem` of a system
    scenario, files relative to `base`; a mistake as `system.ModelError` or
    `systems.SystemScenarioError` (both: key path, message)."""
    from .system import build as build_leg

    if isinstance(scenario, systems.SystemScenario):
        return systems.build_system(scenario, base)
    return build_leg(scenario, base)


def check(scenario: Scenario | systems.SystemScenario, doc: Document):
    """Build the system once to check names against the models; returns the `Built` (or
    `systems.BuiltSystem`), its warnings as 'file:line: key: message' lines."""
    from .system import ModelError

    try:
        built = build(scenario, doc.file.parent)
    except (ModelError, systems.SystemScenarioError) as error:
        raise doc.error(error.path, error.message) from None
    built.warnings = [f"{doc.file}:{doc.line(path)}: {format_path(path)}: {message}" for path, message in built.warnings]
    return built


def load_built(file: str | Path):
    """(Scenario, Built system, file text) of a scenario file, every mistake as ScenarioError.
    An SSP package (.ssp) runs as it is (`systems.from_ssp`); its text is its
    SystemStructure.ssd."""
    file = Path(file)
    if file.suffix.lower() == ".ssp":
        return _load_ssp(file)
    text = read(file)
    scenario, doc = parse(text, file)
    return scenario, check(scenario, doc), text


def _load_ssp(file: Path):
    if not file.is_file():
        raise ScenarioError(f"{file}: no such file")
    try:
        scenario = systems.from_ssp(file)
        built = systems.build_system(scenario, file.parent)
    except systems.SystemScenarioError as error:
        raise ScenarioError(error.message) from None
    text = (ssp.unpacked(file) / "SystemStructure.ssd").read_text(encoding="utf-8", errors="replace")
    return scenario, built, text
