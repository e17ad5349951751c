"""The test FMUs: each model's variables, its modelDescription.xml (FMI 2 and FMI 3) and
``variables.h`` written from them, compiled with gcc against FMPy's FMI headers and zipped
(the layout and flags of ``cosim.toolchain.builder``).

A variable is declared once, by its FMI 3 type; the FMI 2 build has the variables whose type
FMI 2 has (Float64 -> Real, Int32 -> Integer, Boolean, String, Enumeration; no arrays).
"""

from __future__ import annotations

import subprocess
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import fmpy

from cosim.toolchain.builder import PLATFORM, c_compiler

HERE = Path(__file__).parent
FMI2_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String",
              "Enumeration": "Enumeration"}
C_TYPE = {"Float64": "T_F64", "Float32": "T_F32", "Int8": "T_I8", "UInt8": "T_U8", "Int16": "T_I16",
          "UInt16": "T_U16", "Int32": "T_I32", "UInt32": "T_U32", "Int64": "T_I64",
          "UInt64": "T_U64", "Boolean": "T_BOOL", "Enumeration": "T_ENUM", "String": "T_STR",
          "Binary": "T_BIN"}
ENUMERATION = "Level"
LEVELS = ("low", "middle", "high")  # values 1, 2, 3


@dataclass(frozen=True)
class Var:
    name: str
    type: str
    causality: str
    start: object = None
    size: int = 0
    """Elements of a (one-dimensional) FMI 3 array; 0 for a scalar."""

    @property
    def variability(self) -> str:
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type in ("Float64", "Float32") else "discrete"


def _pair(name: str, type_: str, start, out_start=None) -> tuple[Var, Var]:
    return Var(f"{name}_in", type_, "input", start), Var(f"{name}_out", type_, "output")


MODELS: dict[str, tuple[tuple[Var, ...], dict[str, str]]] = {
    "typed": ((
        *_pair("real", "Float64", 1.25), Var("real_gain", "Float64", "parameter", 2.0),
        *_pair("int", "Int32", 7), Var("int_offset", "Int32", "parameter", 2),
        *_pair("bool", "Boolean", False),
        *_pair("enum", "Enumeration", 2),
        *_pair("str", "String", "ab"), Var("str_prefix", "String", "parameter", "x"),
        *_pair("f32", "Float32", 0.1), *_pair("i8", "Int8", -100), *_pair("u8", "UInt8", 200),
        *_pair("i16", "Int16", -30000), *_pair("u16", "UInt16", 60000),
        *_pair("u32", "UInt32", 4_000_000_000), *_pair("i64", "Int64", -(2 ** 52)),
        *_pair("u64", "UInt64", 2 ** 53 - 40), *_pair("bin", "Binary", b"\x00\x01\xfe"),
        Var("vector_out", "Float64", "output", size=3), Var("matrix_out", "Int32", "output", size=4),
    ), {}),
    "timed": ((
        Var("x", "Float64", "output"), Var("switched", "Boolean", "output"),
        Var("events", "Int32", "output"), Var("t_event", "Float64", "parameter", 0.35),
        Var("rate_before", "Float64", "local"), Var("rate_after", "Float64", "local"),
    ), {"rates.txt": "1.5 -2.0\n"}),
    "ball": ((
        Var("h", "Float64", "output", 1.0), Var("v", "Float64", "output", 0.0),
        Var("bounces", "Int32", "output", 0), Var("g", "Float64", "parameter", 9.81),
        Var("e", "Float64", "parameter", 0.8),
    ), {}),
    "fatal": ((Var("y", "Float64", "output"),), {}),
    "stopper": ((
        Var("y", "Float64", "output"), Var("steps", "Int32", "output"),
        Var("t_stop", "Float64", "parameter", 0.25),
    ), {}),
}


def variables(model: str, fmi_version: int) -> tuple[Var, ...]:
    declared = MODELS[model][0]
    if fmi_version == 3:
        return declared
    return tuple(v for v in declared if v.type in FMI2_TYPES and not v.size)


def _text(value, type_: str) -> str:
    if type_ == "Boolean":
        return "true" if value else "false"
    if type_ == "Binary":
        return value.hex()
    return str(value)


def model_description(model: str, fmi_version: int) -> str:
    declared = variables(model, fmi_version)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, f"cosim-test-{model}-{fmi_version}")) + "}"
    enumeration = any(v.type == "Enumeration" for v in declared)
    items = "".join(f'<Item name="{n}" value="{i}"/>' for i, n in enumerate(LEVELS, 1))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>']
    if fmi_version == 2:
        lines += [f'<fmiModelDescription fmiVersion="2.0" modelName="{model}" guid="{token}" '
                  'generationTool="cosim tests" variableNamingConvention="structured">',
                  f'  <CoSimulation modelIdentifier="{model}" canHandleVariableCommunicationStepSize="true"/>']
        if enumeration:
            lines.append(f'  <TypeDefinitions><SimpleType name="{ENUMERATION}"><Enumeration>{items}'
                         '</Enumeration></SimpleType></TypeDefinitions>')
        lines.append("  <ModelVariables>")
        for vr, v in enumerate(declared, 1):
            type_ = FMI2_TYPES[v.type]
            initial = ' initial="exact"' if v.causality in ("output", "local") and v.start is not None else ""
            attributes = (f' declaredType="{ENUMERATION}"' if type_ == "Enumeration" else "") + (
                f" start={quoteattr(_text(v.start, v.type))}" if v.start is not None else "")
            lines.append(f'    <ScalarVariable name="{v.name}" valueReference="{vr}" causality="{v.causality}" '
                         f'variability="{v.variability}"{initial}><{type_}{attributes}/></ScalarVariable>')
        lines.append("  </ModelVariables>")
        outputs = "".join(f'<Unknown index="{i}"/>' for i, v in enumerate(declared, 1) if v.causality == "output")
        lines += [f"  <ModelStructure><Outputs>{outputs}</Outputs><InitialUnknowns>{outputs}"
                  "</InitialUnknowns></ModelStructure>", "</fmiModelDescription>"]
        return "\n".join(lines) + "\n"
    lines += [f'<fmiModelDescription fmiVersion="3.0" modelName="{model}" instantiationToken="{token}" '
              'generationTool="cosim tests" variableNamingConvention="structured">',
              f'  <CoSimulation modelIdentifier="{model}" canHandleVariableCommunicationStepSize="true"/>']
    if enumeration:
        lines.append(f'  <TypeDefinitions><EnumerationType name="{ENUMERATION}">{items}</EnumerationType></TypeDefinitions>')
    lines += ["  <ModelVariables>",
              '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>']
    for vr, v in enumerate(declared, 1):
        initial = ' initial="exact"' if v.causality in ("output", "local") and v.start is not None else ""
        attributes = f' declaredType="{ENUMERATION}"' if v.type == "Enumeration" else ""
        inner = f'<Dimension start="{v.size}"/>' if v.size else ""
        if v.start is not None:
            if v.type in ("String", "Binary"):
                inner += f"<Start value={quoteattr(_text(v.start, v.type))}/>"
            else:
                attributes += f" start={quoteattr(_text(v.start, v.type))}"
        lines.append(f'    <{v.type} name="{v.name}" valueReference="{vr}" causality="{v.causality}" '
                     f'variability="{v.variability}"{initial}{attributes}>{inner}</{v.type}>')
    lines.append("  </ModelVariables>")
    outputs = [vr for vr, v in enumerate(declared, 1) if v.causality == "output"]
    lines += ["  <ModelStructure>" + "".join(f'<Output valueReference="{r}"/>' for r in outputs)
              + "".join(f'<InitialUnknown valueReference="{r}"/>' for r in outputs) + "</ModelStructure>",
              "</fmiModelDescription>"]
    return "\n".join(lines) + "\n"


def _c_start(v: Var, slot: int) -> str:
    if v.type == "String":
        return f'set_text(&v[{slot}], "{v.start}");'
    if v.type == "Binary":
        escaped = "".join("\\x%02x" % b for b in v.start)
        return f'set_bytes(&v[{slot}], "{escaped}", {len(v.start)});'
    if v.type in ("Float64", "Float32"):
        return f"v[{slot}].f = {float(v.start)!r};"
    if v.type == "UInt64":
        return f"v[{slot}].u = {int(v.start)}ULL;"
    return f"v[{slot}].i = {int(v.start)}LL;"


def variables_header(model: str, fmi_version: int) -> str:
    """The slots (S_<name>), the variable table and the start values, for framework.c."""
    slot, table, starts, names = 0, [], [], []
    for vr, v in enumerate(variables(model, fmi_version), 1):
        count = max(v.size, 1)
        names.append(f"#define S_{v.name} {slot}")
        table.append(f"{{{vr}, {C_TYPE[v.type]}, {slot}, {count}}}")
        if v.start is not None:
            starts.append(_c_start(v, slot))
        slot += count
    return "\n".join([*names, f"#define NSLOTS {slot}",
                      f"#define VARIABLE_TABLE {{{', '.join(table)}}}",
                      f"#define START_VALUES {' '.join(starts)}", ""])


def build(model: str, fmi_version: int, out_dir: Path) -> Path:
    """``out_dir/<model>.fmu`` for FMI ``fmi_version`` (2 or 3)."""
    root = out_dir / f"{model}-fmi{fmi_version}"
    binary = root / "binaries" / PLATFORM[fmi_version] / f"{model}.so"
    binary.parent.mkdir(parents=True)
    (root / "variables.h").write_text(variables_header(model, fmi_version))
    sources = [HERE / f for f in ("framework.c", f"fmi{fmi_version}.c", "stubs.c", f"{model}.c")]
    command = [c_compiler(), "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden",
               "-Wall", "-Werror", "-Wno-unused-parameter", f"-DFMI_VERSION={fmi_version}",
               "-I", str(root), "-I", str(HERE), "-I", str(Path(fmpy.__file__).parent / "c-code"),
               *map(str, sources), "-o", str(binary), "-lm"]
    subprocess.run(command, check=True, capture_output=True, text=True)
    (root / "variables.h").unlink()
    (root / "modelDescription.xml").write_text(model_description(model, fmi_version))
    for name, text in MODELS[model][1].items():
        (root / "resources").mkdir(exist_ok=True)
        (root / "resources" / name).write_text(text)
    fmu = out_dir / f"fmi{fmi_version}" / f"{model}.fmu"
    fmu.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for path in sorted(root.rglob("*")):
            if path.is_file():
                archive.write(path, str(path.relative_to(root)))
    return fmu
