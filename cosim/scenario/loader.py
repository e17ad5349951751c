"""YAML scenario file -> typed `Scenario`, every mistake reported in one line:

    scenarios/x.yaml:7: simulation.algorithm: 'jakobi' is not one of jacobi, gauss_seidel

The YAML is composed into nodes first so that each key path keeps its line number.
Command-line overrides (`Override`, ``--set simulation.step=0.002``) are set into the file's
data before it is validated, so they are typed and checked exactly like the file's keys; a
mistake in one names the option instead of a line:

    --set simulation.step=abc: simulation.step: 'abc': input should be a valid number

Before the YAML is composed, the file is bounded: a regular file of at most `MAX_BYTES` of UTF-8 text, and a
document of at most `MAX_DEPTH` levels of nesting and `MAX_NODES` nodes once every alias is
expanded (counted on the parser's event stream, so an alias bomb fails before any Python
object is built); a key given twice in one mapping is an error, not "the last wins".
"""

from __future__ import annotations

import copy
import os
import re
import stat
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

import yaml
from pydantic import BaseModel, ValidationError

from cosim.errors import UserError

from . import ssp, systems
from .schema import Scenario, semantic_errors, shown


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
            value = yaml.load(raw, Loader=_Loader)  # the same reading of numbers as the file
        except yaml.YAMLError as error:
            problem = " ".join(str(getattr(error, "problem", None) or error).split())
            raise ScenarioError(f"{option}: not a YAML value: {problem}") from None
        return cls(parse_key(key), value, option)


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
    """Data of a YAML file plus the line of every key path (value line and key line), and
    the command-line option behind every overridden key path."""

    def __init__(self, file: Path, text: str) -> None:
        self.file = file
        self.overridden: dict[Path_, str] = {}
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

    def override(self, overrides: tuple[Override, ...]) -> None:
        """Set every override into the data (its key path checked against the schema)."""
        for override in overrides:
            problem, annotation = key_annotation(override.path, self.data)
            problem = problem or _single_value_problem(override, annotation)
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


def load(file: str | Path, overrides: tuple[Override, ...] = ()) -> tuple[Scenario, Document]:
    """(Scenario, Document) of a scenario file under ``overrides``, every mistake as ScenarioError."""
    return parse(read(file), file, overrides)


def load_built(file: str | Path, overrides: tuple[Override, ...] = ()):
    """(Scenario, Built system, file text) of a scenario file under ``overrides`` (the scenario
    as built: values with units converted), every mistake as ScenarioError.
    An SSP package (.ssp) runs as it is (`systems.from_ssp`; no overrides); its text is its
    SystemStructure.ssd."""
    file = Path(file)
    if file.suffix.lower() == ".ssp":
        if overrides:
            raise ScenarioError(f"{overrides[0].option}: an SSP package (.ssp) runs as it is, without overrides")
        return _load_ssp(file)
    text = read(file)
    scenario, doc = parse(text, file, overrides)
    built = check(scenario, doc)
    return getattr(built, "scenario", scenario), built, text  # a leg system's values with units converted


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


# -- key paths (overrides, sweep axes) ------------------------------------------------------


KEY_PART = re.compile(r"""\[\s*"([^"]*)"\s*\]|\[\s*'([^']*)'\s*\]|\[\s*(\d+)\s*\]|\.?([^.\[\]"']+)""")
"""One part of an axis key path: ["quoted key"] or ['quoted key'], [index], or .name (.0: an index)."""


def parse_key(key: str) -> tuple | None:
    """'external_forces.0.force' or 'external_forces[0].force' -> ('external_forces', 0, 'force');
    'system.parameters["drive.V_max"]' -> ('system', 'parameters', 'drive.V_max'); None if
    `key` is not such a path."""
    parts, at = [], 0
    while at < len(key):
        match = KEY_PART.match(key, at)
        if match is None:
            return None
        double, single, index, name = match.groups()
        if name is not None and (at == 0) == match.group(0).startswith("."):
            return None  # a name follows a dot, except the first one
        if double is not None or single is not None:
            parts.append(double if double is not None else single)
        elif index is not None:
            parts.append(int(index))
        else:
            parts.append(int(name) if name.isdigit() else name)
        at = match.end()
    return tuple(parts)


def check_key(path: tuple | None, data: Any, root: type[BaseModel] | None = None) -> str | None:
    """Why `path` is not a key of the `root` schema (Scenario or SystemScenario, given the
    base's `data`; default: the schema of `data`), or None. An axis changes an existing entry of a mapping of sections (a
    system's components) or adds a key to a mapping of values (start values)."""
    return key_annotation(path, data, root)[0]


def key_annotation(path: tuple | None, data: Any, root: type[BaseModel] | None = None) -> tuple[str | None, Any]:
    """(`check_key`'s answer, the type annotation of the value at `path` when it is a key)."""
    annotation: Any = root or scenario_model(data)
    if path is None:
        return 'is not a key path (name.name, name[0], name["key.with.dots"])', None
    if not path:
        return "is empty (expected a key path such as muscle.K)", None
    free_key = False  # the part before is a key of a mapping of any names (motor:, parameters:)
    for depth, part in enumerate(path):
        where = format_path(path[:depth])
        annotation = strip_optional(annotation)
        origin = get_origin(annotation)
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            fields = {field.alias or name: field for name, field in annotation.model_fields.items()}
            if part not in fields:
                owner = f"'{where}'" if depth else "a scenario"
                return f"'{part}' is not a key of {owner} (allowed: {', '.join(fields)})", None
            annotation, free_key = fields[part].annotation, False
        elif origin is dict:
            key_type, annotation = get_args(annotation)
            names = get_args(key_type) if get_origin(key_type) is Literal else ()
            if names and part not in names:
                return f"'{part}' is not a key of '{where}' (allowed: {', '.join(map(str, names))})", None
            section = isinstance(annotation, type) and issubclass(annotation, BaseModel)
            if section and not names and part not in (data or {}):
                has = f"it has: {', '.join(data)}" if data else "it has none"
                return f"'{part}' is not in '{where}' of the base scenario ({has})", None
            free_key = not names
        elif origin in (tuple, list):
            args = get_args(annotation)
            length = len(data) if isinstance(data, (list, tuple)) else 0
            if args and args[-1] is not Ellipsis and origin is tuple:
                length = len(args)
            if not isinstance(part, int):
                return f"'{where}' is a list: expected an index, got '{part}'", None
            if part >= length:
                return f"index {part} is out of range: '{where}' has {length} item(s) in the base scenario", None
            annotation = args[0] if (origin is list or args[-1] is Ellipsis) else args[part]
            free_key = False
        else:
            quoted = ""
            if free_key:  # motor.drive.motor.R: meant the key 'drive.motor.R'
                dotted = ".".join(map(str, path[depth - 1:]))
                quoted = f" (a key with dots in its name is quoted: '{format_path(path[:depth - 1])}[\"{dotted}\"]')"
            return f"'{where}' is a single value: it has no key '{part}'{quoted}", None
        data = data.get(part) if isinstance(data, dict) else (
            data[part] if isinstance(data, (list, tuple)) and isinstance(part, int) and part < len(data) else None)
    return None, annotation


def _single_value_problem(override: Override, annotation: Any) -> str | None:
    """Why the override's value, not a mapping, cannot be set at a key whose value is a
    mapping (a section such as simulation:, or motor:), or None."""
    kind = strip_optional(annotation)
    if isinstance(override.value, dict) or (override.value is None and kind is not annotation):
        return None
    if isinstance(kind, type) and issubclass(kind, BaseModel):
        names = [field.alias or name for name, field in kind.model_fields.items()]
    elif get_origin(kind) is dict:
        key_type = get_args(kind)[0]
        names = get_args(key_type) if get_origin(key_type) is Literal else ()
    else:
        return None
    key = format_path(override.path)
    if names:
        return (f"'{key}' is a mapping of keys ({', '.join(map(str, names))}), not a single value: "
                f"set one of them, e.g. --set {key}.{names[0]}=VALUE")
    return (f"'{key}' is a mapping of names to values, not a single value: set one, --set {key}.NAME=VALUE "
            f"(a name with dots quoted: --set '{key}[\"NAME.WITH.DOTS\"]=VALUE')")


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

