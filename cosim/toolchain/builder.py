"""`cosim build`: Modelica file -> FMI Co-Simulation FMU, rebuilt only when something changed.

    model.mo --rumoca--> flat DAE --CasADi--> init/stage/outputs C --gcc + runtime/--> .so
             modelDescription.xml + binaries/ + sources/ --zip--> fmus/<Model>.fmu

The FMU is written to a temporary file and renamed into place, so a failed build leaves the
previous FMU untouched; `build_all` replaces the FMUs of a folder all together or not at all.
The build record (``.build-hashes.json``) holds, per FMU, the hash of its inputs, the C
compiler (path and ``--version``) and the FMU's own SHA-256: an FMU replaced by another file
or built by another compiler is rebuilt.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import logging
import os
import shutil
import subprocess
import tempfile
import time
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path

import cosim
from cosim import __version__, compilers, progress
from cosim.cache import cache_dir
from cosim.errors import UserError
from cosim.toolchain import codegen, frontend, model_description, symbolic

RUNTIME = Path(__file__).parent / "runtime"
RUNTIME_SOURCES = ("model.h", "instance.h", "instance.c", "radau_linear.h", "radau_linear.c")
FMI_FRONT_END = {2: "fmi2Functions.c", 3: "fmi3Functions.c"}
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
PLATFORM = {2: "linux64", 3: "x86_64-linux"}
CACHE_FILE = ".build-hashes.json"
PACKAGE = Path(cosim.__file__).resolve().parent
FMU_DIR_VARIABLE = "COSIM_FMU_DIR"

_log = logging.getLogger(__name__)


def modelica_dir() -> Path:
    """The project's Modelica models: ``cosim/modelica`` of an installed package (the wheel
    ships the repository's ``modelica/`` there), else ``modelica/`` of the source checkout."""
    installed = PACKAGE / "modelica"
    return installed if installed.is_dir() else PACKAGE.parent / "modelica"


def fmu_dir() -> Path:
    """Where the FMUs are built on demand: ``$COSIM_FMU_DIR`` if set; else ``fmus/`` of the
    source checkout; else (an installed package) ``~/.cache/cosim/fmus/<cosim version>``
    (``$XDG_CACHE_HOME`` moves ``~/.cache``)."""
    if os.environ.get(FMU_DIR_VARIABLE):
        return Path(os.environ[FMU_DIR_VARIABLE])
    if (PACKAGE / "modelica").is_dir():
        return cache_dir() / "fmus" / __version__
    return PACKAGE.parent / "fmus"


class ToolchainError(UserError):
    """A build that cannot proceed for a reason outside the Modelica source (no compiler, ...)."""


@dataclass(frozen=True)
class BuildResult:
    model: str
    fmu: Path
    rebuilt: bool


def _fmi_headers() -> Path:
    import fmpy  # the FMI headers ship with fmpy; fmpy is not otherwise used by the toolchain

    return Path(fmpy.__file__).parent / "c-code"


def toolchain_fingerprint() -> str:
    """Changes whenever the compiler pipeline could produce a different FMU."""
    digest = hashlib.sha256(__version__.encode())
    for package in ("rumoca", "casadi"):
        digest.update(f"{package}={importlib.metadata.version(package)}".encode())
    for path in sorted(Path(__file__).parent.glob("*.py")) + sorted(RUNTIME.glob("*")):
        digest.update(path.name.encode() + path.read_bytes())
    return digest.hexdigest()


def source_hash(model_file: Path, fmi_version: int) -> str:
    """Hash of every .mo file the model can depend on (its folder), the FMI version and the toolchain."""
    digest = hashlib.sha256(f"fmi{fmi_version}:{toolchain_fingerprint()}".encode())
    for path in sorted(Path(model_file).parent.glob("*.mo")):
        digest.update(path.name.encode() + path.read_bytes())
    digest.update(Path(model_file).name.encode())
    return digest.hexdigest()


def c_compiler() -> str:
    compiler = os.environ.get("CC", "gcc")
    if not shutil.which(compiler):
        raise ToolchainError(f"no C compiler found: '{compiler}' is not on PATH (install gcc or set CC)")
    return compiler


def _compile(compiler: str, sources: Path, output: Path) -> None:
    command = [compiler, "-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-I", str(sources),
               *[str(p) for p in sorted(sources.glob("*.c"))], "-o", str(output), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise ToolchainError(f"C compilation failed ({' '.join(command[:2])} ...):\n{result.stderr.strip()}")


def build_fmu(model_file: Path, out_dir: Path, fmi_version: int = 2) -> Path:
    """Compiles ``model_file`` into ``out_dir/<Model>.fmu`` unconditionally; returns its path."""
    if fmi_version not in FMI_FRONT_END:
        raise ToolchainError(f"FMI version must be 2 or 3, got {fmi_version}")
    model_file, out_dir = Path(model_file), Path(out_dir)
    compiler = c_compiler()
    flat = frontend.load(model_file)
    numerics = symbolic.discretize(flat)
    token = "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, source_hash(model_file, fmi_version))) + "}"
    name = flat.name
    with tempfile.TemporaryDirectory(prefix=f"cosim-build-{name}-") as scratch:
        root = Path(scratch) / "fmu"
        sources = root / "sources"
        codegen.write_model_sources(numerics, token, sources)
        for file in RUNTIME_SOURCES + (FMI_FRONT_END[fmi_version],):
            shutil.copy(RUNTIME / file, sources / file)
        for header in FMI_HEADERS[fmi_version]:
            shutil.copy(_fmi_headers() / header, sources / header)
        c_files = sorted(p.name for p in sources.glob("*.c"))
        binary = root / "binaries" / PLATFORM[fmi_version] / f"{name}.so"
        binary.parent.mkdir(parents=True)
        _compile(compiler, sources, binary)
        tool = (f"cosim {__version__} (rumoca {importlib.metadata.version('rumoca')}, "
                f"casadi {importlib.metadata.version('casadi')})")
        layout = codegen.variable_layout(numerics)
        (root / "modelDescription.xml").write_bytes(model_description.model_description(
            name, flat.description, token, layout, fmi_version, tool, c_files))
        if fmi_version == 3:
            (sources / "buildDescription.xml").write_bytes(model_description.build_description(name, c_files))
        out_dir.mkdir(parents=True, exist_ok=True)
        partial = out_dir / f".{name}.fmu.partial"
        with zipfile.ZipFile(partial, "w", zipfile.ZIP_DEFLATED) as archive:
            for path in sorted(root.rglob("*")):
                if path.is_file():
                    info = zipfile.ZipInfo(str(path.relative_to(root)), date_time=(2020, 1, 1, 0, 0, 0))
                    info.compress_type = zipfile.ZIP_DEFLATED
                    archive.writestr(info, path.read_bytes())
        fmu = out_dir / f"{name}.fmu"
        partial.replace(fmu)
    return fmu


def models_in(modelica_dir: Path) -> list[Path]:
    """The .mo files of a folder that define a model (one class per file, named like the file)."""
    return sorted(p for p in Path(modelica_dir).glob("*.mo") if f"model {p.stem}".encode() in p.read_bytes())


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _up_to_date(fmu: Path, record, inputs: str, compiler: str | None) -> bool:
    """Whether ``fmu`` is the one recorded as built from ``inputs`` (`source_hash`) by
    ``compiler`` (`cosim.compilers.identity`; None: no compiler to rebuild with, so any),
    unchanged since (its own SHA-256)."""
    return (fmu.exists() and isinstance(record, dict) and record.get("inputs") == inputs
            and (compiler is None or record.get("compiler") == compiler)
            and record.get("sha256") == _sha256(fmu))


def build_all(modelica_dir: Path, out_dir: Path, fmi_version: int = 2, force: bool = False,
              only: list[str] | None = None) -> list[BuildResult]:
    """Builds every model of ``modelica_dir`` whose FMU is missing or replaced, or whose
    sources, toolchain or C compiler changed (all with force). All or nothing: every stale
    model is built into a scratch folder first, and the FMUs replace the old ones only when
    all of them are built."""
    out_dir = Path(out_dir)
    cache_path = out_dir / CACHE_FILE
    cache = json.loads(cache_path.read_text()) if cache_path.exists() else {}
    models = models_in(modelica_dir)
    if not models:
        raise ToolchainError(f"no Modelica models in {modelica_dir} (a file <Model>.mo defining model <Model>)")
    compiler = compilers.identity(os.environ.get("CC", "gcc"))
    results, stale = [], []
    for model_file in models:
        if only and model_file.stem not in only:
            continue
        fmu = out_dir / f"{model_file.stem}.fmu"
        digest = source_hash(model_file, fmi_version)
        if not force and _up_to_date(fmu, cache.get(fmu.name), digest, compiler):
            results.append(BuildResult(model_file.stem, fmu, rebuilt=False))
        else:
            stale.append((model_file, fmu, digest))
    if only:
        missing = set(only) - {model_file.stem for model_file in models}
        if missing:
            raise ToolchainError(f"no Modelica model named {', '.join(sorted(missing))} in {modelica_dir}")
    if not stale:
        return results
    for model_file, _, _ in stale:  # every source is checked before anything is compiled
        frontend.load(model_file)
    c_compiler()  # no compiler: said before any build starts
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".build-", dir=out_dir) as scratch, \
            progress.bar(len(stale), "build", "FMU") as done:
        built = []
        for model_file, fmu, _ in stale:
            _log.info("building FMU %s from %s into %s", model_file.stem, model_file, out_dir)
            started = time.perf_counter()
            built.append(build_fmu(model_file, Path(scratch), fmi_version))
            _log.info("built %s in %.1f s", fmu.name, time.perf_counter() - started)
            done.update()
        for (model_file, fmu, digest), new in zip(stale, built):
            cache[fmu.name] = {"inputs": digest, "compiler": compiler, "sha256": _sha256(new)}
            new.replace(fmu)
            results.append(BuildResult(model_file.stem, fmu, rebuilt=True))
        partial = Path(scratch) / CACHE_FILE
        partial.write_text(json.dumps(cache, indent=1, sort_keys=True))
        partial.replace(cache_path)
    return results
