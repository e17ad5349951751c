"""SSP 1.0 packages (System Structure and Parameterization, Modelica Association): a zip with
SystemStructure.ssd (components, connectors, connections, parameter values, default
experiment) and the FMUs under resources/.

Reading uses FMPy's SSP reader, which also validates the document against the SSP schema;
writing produces the same flat form (one system of FMU components, parameter values bound
inline as ssv:ParameterSet), which FMPy's reader and libcosim accept.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

from cosim.errors import UserError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
FMU_TYPE = "application/x-fmu-sharedlibrary"
CACHE = Path(tempfile.gettempdir()) / "cosim-ssp"
"""Where packages are unpacked, one folder per content hash."""


class SspError(UserError):
    """A package that cannot be read or written; the message says why (exit code 2)."""

    exit_code = 2


@dataclass(frozen=True)
class Enumeration:
    """An enumeration type: its name and (item name, value) pairs."""

    name: str
    items: tuple[tuple[str, int], ...]


@dataclass(frozen=True)
class Connector:
    """A variable of a component as SSP sees it: name, kind (input, output, parameter), type
    (Real, Integer, Boolean, String, Enumeration, Binary) and an Enumeration's type."""

    name: str
    kind: str
    type: str = "Real"
    enumeration: Enumeration | None = None


INT32 = (-2**31, 2**31 - 1)
"""SSP 1.0's Integer range (xs:int)."""


def parameter_value(kind: str, text: str | None) -> float | int | bool | str:
    """A parameter value of SSP type `kind` from its XML text: Real a float, Integer an int,
    Boolean a bool; String, Enumeration (the item name) and Binary (hex digits) the text.
    Raises SspError."""
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
    except (TypeError, ValueError):
        raise SspError(f"{text!r} is not a valid {kind} value") from None
    if kind == "Boolean":
        if text not in ("true", "false", "1", "0"):
            raise SspError(f"{text!r} is not a valid Boolean value")
        return text in ("true", "1")
    if kind in ("String", "Enumeration", "Binary") and text is not None:
        return text
    raise SspError(f"a {kind} parameter without a value")


def parameter_text(kind: str, value) -> str:
    """The XML text of a parameter value of SSP type `kind` (Enumeration: its item name;
    Binary: bytes, written as hex digits). Raises SspError for an Integer beyond SSP 1.0's
    32 bits."""
    if kind == "Real":
        return repr(float(value))
    if kind == "Integer":
        if not INT32[0] <= value <= INT32[1]:
            raise SspError(f"{value}: SSP 1.0 Integer parameters are 32-bit ({INT32[0]}..{INT32[1]})")
        return str(int(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return value.hex() if kind == "Binary" else str(value)


@dataclass(frozen=True)
class Package:
    """The content of a flat SSP system. ``fmus``: component -> FMU file; ``connections``:
    ("a.y", "b.u") pairs; ``parameters``: "component.variable" -> value (`parameter_value`:
    a Real a float, ...); ``experiment``: (start, stop) in s or None."""

    name: str
    fmus: dict[str, Path]
    connections: tuple[tuple[str, str], ...]
    parameters: dict[str, float | int | bool | str]
    experiment: tuple[float, float] | None


def unpacked(package: Path) -> Path:
    """The folder holding the package's files: extracted once per content hash; every member
    must stay inside it (no absolute paths, no '..')."""
    try:
        digest = hashlib.sha256(package.read_bytes()).hexdigest()[:16]
    except OSError as error:
        raise SspError(f"cannot read it: {error.strerror}") from None
    folder = CACHE / digest
    if (folder / "SystemStructure.ssd").is_file():
        return folder
    CACHE.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix="unpack-", dir=CACHE))
    try:
        try:
            with zipfile.ZipFile(package) as archive:
                for member in archive.namelist():
                    if not (staging / member).resolve().is_relative_to(staging.resolve()):
                        raise SspError(f"member '{member}' would be written outside the package")
                archive.extractall(staging)
        except zipfile.BadZipFile:
            raise SspError("not a zip archive") from None
        if not (staging / "SystemStructure.ssd").is_file():
            raise SspError("it has no SystemStructure.ssd")
        try:
            staging.rename(folder)
        except OSError:  # another process unpacked it meanwhile
            pass
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return folder


def read(path: Path) -> Package:
    """The flat system of an .ssp package (SSP 1.0, checked against the schema by FMPy's
    reader). Raises SspError."""
    from fmpy.ssp.ssd import read_ssd, read_ssv

    folder = unpacked(path)
    try:
        ssd = read_ssd(str(path))
    except Exception as error:  # FMPy raises plain Exceptions for schema violations
        raise SspError(" ".join(str(error).split())[:400]) from None
    system = ssd.system
    fmus, values = {}, {}
    for element in system.elements:
        if type(element).__name__ != "Component" or (element.type or FMU_TYPE) != FMU_TYPE:
            raise SspError(f"element '{element.name}' is not an FMU component (nested systems are not supported)")
        fmu = (folder / element.source).resolve()
        if not fmu.is_relative_to(folder.resolve()):
            raise SspError(f"component '{element.name}' points outside the package ({element.source})")
        fmus[element.name] = fmu
        for binding in element.parameterBindings:
            sets = binding.parameterValues or ([read_ssv(str(path), binding.source)] if binding.source else [])
            for parameter in (p for parameter_set in sets for p in parameter_set.parameters):
                try:
                    values[f"{element.name}.{parameter.name}"] = parameter_value(parameter.type, parameter.value)
                except SspError as error:
                    raise SspError(f"parameter {element.name}.{parameter.name}: {error}") from None
    connections = tuple((f"{c.startElement}.{c.startConnector}", f"{c.endElement}.{c.endConnector}")
                        for c in system.connections)
    span = None
    experiment = ET.parse(folder / "SystemStructure.ssd").getroot().find(f"{{{SSD}}}DefaultExperiment")
    if experiment is not None and experiment.get("stopTime") is not None:  # FMPy's reader skips it
        try:
            span = (float(experiment.get("startTime", 0.0)), float(experiment.get("stopTime")))
        except ValueError:
            raise SspError(f"DefaultExperiment: times must be numbers, not {dict(experiment.attrib)}") from None
    return Package(ssd.name or system.name, fmus, connections, values, span)


def write(path: Path, name: str, components: dict[str, tuple[Path, list[Connector]]],
          connections: list[tuple[str, str]], parameters: dict[str, tuple[str, object]],
          experiment: tuple[float, float]) -> Path:
    """Write an .ssp package: ``components`` maps a name to its FMU file and connectors;
    ``parameters`` "component.variable" to (SSP type, value) (`parameter_text`); the
    enumeration types the connectors name are listed once; the FMU files go to
    resources/<file name> (one copy per file). Raises SspError."""
    ET.register_namespace("ssd", SSD)
    ET.register_namespace("ssc", SSC)
    ET.register_namespace("ssv", SSV)
    root = ET.Element(f"{{{SSD}}}SystemStructureDescription", version="1.0", name=name)
    system = ET.SubElement(root, f"{{{SSD}}}System", name=name)
    elements = ET.SubElement(system, f"{{{SSD}}}Elements")
    sources, enumerations = {}, {}
    for component, (fmu, connectors) in components.items():
        source = sources.setdefault(fmu, f"resources/{fmu.name}")
        element = ET.SubElement(elements, f"{{{SSD}}}Component", name=component, source=source, type=FMU_TYPE)
        listed = ET.SubElement(element, f"{{{SSD}}}Connectors")
        for connector in connectors:
            typed = ET.SubElement(ET.SubElement(listed, f"{{{SSD}}}Connector", name=connector.name, kind=connector.kind),
                                  f"{{{SSC}}}{connector.type}")
            if connector.enumeration is not None:
                typed.set("name", connector.enumeration.name)
                enumerations[connector.enumeration.name] = connector.enumeration
        own = {k.partition(".")[2]: v for k, v in parameters.items() if k.partition(".")[0] == component}
        if own:
            binding = ET.SubElement(ET.SubElement(element, f"{{{SSD}}}ParameterBindings"),
                                    f"{{{SSD}}}ParameterBinding")
            values = ET.SubElement(binding, f"{{{SSD}}}ParameterValues")
            parameter_set = ET.SubElement(values, f"{{{SSV}}}ParameterSet", version="1.0", name=f"{component}_values")
            listed_values = ET.SubElement(parameter_set, f"{{{SSV}}}Parameters")
            for variable, (kind, value) in own.items():
                try:
                    text = parameter_text(kind, value)
                except SspError as error:
                    raise SspError(f"{path}: parameter {component}.{variable}: {error}") from None
                ET.SubElement(ET.SubElement(listed_values, f"{{{SSV}}}Parameter", name=variable),
                              f"{{{SSV}}}{kind}", value=text)
    links = ET.SubElement(system, f"{{{SSD}}}Connections") if connections else None  # not empty: the schema
    for source, target in connections:
        (a, _, x), (b, _, y) = source.partition("."), target.partition(".")
        ET.SubElement(links, f"{{{SSD}}}Connection", startElement=a, startConnector=x, endElement=b, endConnector=y)
    if enumerations:
        listed_types = ET.SubElement(root, f"{{{SSD}}}Enumerations")
        for enumeration in enumerations.values():
            typed = ET.SubElement(listed_types, f"{{{SSC}}}Enumeration", name=enumeration.name)
            for item, number in enumeration.items:
                ET.SubElement(typed, f"{{{SSC}}}Item", name=item, value=str(number))
    ET.SubElement(root, f"{{{SSD}}}DefaultExperiment", startTime=repr(float(experiment[0])),
                  stopTime=repr(float(experiment[1])))
    ET.indent(root)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.tmp")
    with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        for fmu, source in sources.items():
            archive.write(fmu, source)
    partial.replace(path)
    return path
