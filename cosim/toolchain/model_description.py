"""modelDescription.xml for FMI 2.0 and FMI 3.0 Co-Simulation, from the variable layout."""

from __future__ import annotations

import xml.etree.ElementTree as ET

from cosim.toolchain import units
from cosim.toolchain.codegen import LayoutEntry

LOG_CATEGORIES = (
    ("logStatusError", "Errors: failed Newton iterations, non-finite values, calls in the wrong phase"),
    ("logStatusWarning", "Warnings"),
    ("logAll", "All messages"),
)


def _number(value: float) -> str:
    return repr(float(value))


def _initial(entry: LayoutEntry) -> str | None:
    """FMI 'initial' attribute; None where the standard wants it left out."""
    if entry.role in ("parameter", "solver"):
        return "exact"
    if entry.role == "input":
        return None
    if entry.role == "state" and entry.fixed:
        return "exact"
    if entry.role == "state" and entry.causality == "local":
        return "approx"
    return "calculated"


def _has_start(entry: LayoutEntry) -> bool:
    return _initial(entry) in ("exact", "approx") or entry.role == "input"


def _unit_definitions(names: set[str]) -> ET.Element:
    element = ET.Element("UnitDefinitions")
    for name in sorted(names):
        unit = units.parse(name)
        unit_element = ET.SubElement(element, "Unit", name=name)
        base = {k: str(v) for k, v in zip(units.BASE_UNITS, unit.exponents) if v}
        if unit.factor != 1.0:
            base["factor"] = _number(unit.factor)
        ET.SubElement(unit_element, "BaseUnit", base)
    return element


def _attributes(entry: LayoutEntry) -> tuple[dict, dict]:
    """(variable attributes, type attributes); FMI 3 puts both on one element."""
    variable = {"name": entry.name, "valueReference": str(entry.value_reference)}
    if entry.description:
        variable["description"] = entry.description
    variable["causality"] = entry.causality
    variable["variability"] = "tunable" if entry.role in ("parameter", "solver") else "continuous"
    initial = _initial(entry)
    if initial:
        variable["initial"] = initial
    typed = {}
    if entry.unit:
        typed["unit"] = entry.unit
    if entry.min is not None:
        typed["min"] = _number(entry.min)
    if entry.max is not None:
        typed["max"] = _number(entry.max)
    if entry.nominal is not None:
        typed["nominal"] = _number(entry.nominal)
    if _has_start(entry):
        typed["start"] = _number(entry.start)
    return variable, typed


def _indent(element: ET.Element) -> bytes:
    ET.indent(element, space="  ")
    return ET.tostring(element, encoding="UTF-8", xml_declaration=True)


def model_description(model_name: str, description: str, token: str, layout: list[LayoutEntry],
                      fmi_version: int, generation_tool: str, source_files: list[str]) -> bytes:
    """The XML text of modelDescription.xml."""
    fmi3 = fmi_version == 3
    root = ET.Element("fmiModelDescription", {
        "fmiVersion": "3.0" if fmi3 else "2.0", "modelName": model_name,
        ("instantiationToken" if fmi3 else "guid"): token, "description": description,
        "generationTool": generation_tool, "variableNamingConvention": "structured",
        **({} if fmi3 else {"numberOfEventIndicators": "0"}),
    })
    capabilities = {"modelIdentifier": model_name, "canHandleVariableCommunicationStepSize": "true"}
    if fmi3:
        capabilities.update(canGetAndSetFMUState="true", canSerializeFMUState="true",
                            providesDirectionalDerivatives="false", hasEventMode="false")
    else:  # FMI 3 Co-Simulation has no input derivatives: only FMI 2 FMUs interpolate their inputs
        capabilities.update(canInterpolateInputs="true",
                            canGetAndSetFMUstate="true", canSerializeFMUstate="true",
                            canNotUseMemoryManagementFunctions="true", providesDirectionalDerivative="false")
    cosimulation = ET.SubElement(root, "CoSimulation", capabilities)
    if not fmi3:
        files = ET.SubElement(cosimulation, "SourceFiles")
        for name in source_files:
            ET.SubElement(files, "File", name=name)
    root.append(_unit_definitions({e.unit for e in layout if e.unit} | ({"s"} if fmi3 else set())))
    categories = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(categories, "Category", name=name, description=text)
    rtol = next(e.start for e in layout if e.name == "solver.rtol")
    ET.SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="1.0", tolerance=_number(rtol), stepSize="0.001")
    variables = ET.SubElement(root, "ModelVariables")
    if fmi3:  # the runtime reads the time at the value reference after the last variable
        ET.SubElement(variables, "Float64", name="time", valueReference=str(len(layout)), causality="independent",
                      variability="continuous", description="Simulation time", unit="s")
    for entry in layout:
        variable, typed = _attributes(entry)
        if fmi3:
            ET.SubElement(variables, "Float64", {**variable, **typed})
        else:
            ET.SubElement(ET.SubElement(variables, "ScalarVariable", variable), "Real", typed)
    structure = ET.SubElement(root, "ModelStructure")
    outputs = [e for e in layout if e.causality == "output"]
    initial_unknowns = [e for e in outputs if _initial(e) == "calculated"]
    if fmi3:
        for entry in outputs:
            ET.SubElement(structure, "Output", valueReference=str(entry.value_reference),
                          dependencies=" ".join(str(vr) for vr in entry.feedthrough))
        for entry in initial_unknowns:
            ET.SubElement(structure, "InitialUnknown", valueReference=str(entry.value_reference),
                          dependencies=" ".join(str(vr) for vr in entry.initial_feedthrough))
    else:
        index = {e.value_reference: i + 1 for i, e in enumerate(layout)}  # 1-based ScalarVariable index
        if outputs:
            element = ET.SubElement(structure, "Outputs")
            for entry in outputs:
                ET.SubElement(element, "Unknown", index=str(index[entry.value_reference]),
                              dependencies=" ".join(str(index[vr]) for vr in entry.feedthrough))
        if initial_unknowns:
            element = ET.SubElement(structure, "InitialUnknowns")
            for entry in initial_unknowns:
                ET.SubElement(element, "Unknown", index=str(index[entry.value_reference]),
                              dependencies=" ".join(str(index[vr]) for vr in entry.initial_feedthrough))
    return _indent(root)


def build_description(model_name: str, source_files: list[str]) -> bytes:
    """FMI 3 sources/buildDescription.xml: how to recompile the FMU from its sources."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    configuration = ET.SubElement(root, "BuildConfiguration", modelIdentifier=model_name)
    file_set = ET.SubElement(configuration, "SourceFileSet", language="C99")
    for name in source_files:
        ET.SubElement(file_set, "SourceFile", name=name)
    ET.SubElement(configuration, "Library", name="m")
    return _indent(root)
