"""An FMU of the project's toolchain that asks to end the simulation: its compiled doStep is
renamed (objcopy) and wrapped by one that requests termination in the step that would pass
``stop_at`` (s) — FMI 2: fmi2Discard, then fmi2GetBooleanStatus(fmi2Terminated) true; FMI 3:
doStep's terminateSimulation out-argument. Everything else is the FMU as built."""

from __future__ import annotations

import subprocess
import zipfile
from pathlib import Path

WRAPPERS = {
    "2": """#include "fmi2Functions.h"
fmi2Status inner_fmi2DoStep(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
fmi2Status inner_fmi2GetBooleanStatus(fmi2Component, const fmi2StatusKind, fmi2Boolean *);
static int terminated;
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    if (t + h > STOP_AT * (1 + 1e-12)) { terminated = 1; return fmi2Discard; }
    return inner_fmi2DoStep(c, t, h, no_prior);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value) {
    if (kind == fmi2Terminated) { *value = terminated; return fmi2OK; }
    return inner_fmi2GetBooleanStatus(c, kind, value);
}
""",
    "3": """#include "fmi3Functions.h"
fmi3Status inner_fmi3DoStep(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean, fmi3Boolean *,
                            fmi3Boolean *, fmi3Boolean *, fmi3Float64 *);
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h, fmi3Boolean no_prior,
                      fmi3Boolean *event, fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    fmi3Status status = inner_fmi3DoStep(instance, t, h, no_prior, event, terminate, early, last);
    if (t + h > STOP_AT * (1 + 1e-12)) *terminate = fmi3True;
    return status;
}
""",
}
RENAMED = {"2": ("fmi2DoStep", "fmi2GetBooleanStatus"), "3": ("fmi3DoStep",)}


def terminating_fmu(fmu: Path, stop_at: float, target: Path) -> Path:
    """A copy of ``fmu`` (built by cosim) at ``target`` whose doStep asks to terminate in the
    step that would pass ``stop_at`` (s)."""
    work = target.with_suffix(".build")
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(work)
        members = archive.namelist()
    version = "3" if (work / "sources" / "fmi3Functions.c").exists() else "2"
    sources = work / "sources"
    library = next(work / name for name in members if name.startswith("binaries/") and name.endswith(".so"))
    flags = ["-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-I", str(sources)]
    objects = []
    for source in sorted(sources.glob("*.c")):
        obj = work / f"{source.stem}.o"
        subprocess.run(["gcc", *flags, "-c", str(source), "-o", str(obj)], check=True)
        if source.name == f"fmi{version}Functions.c":
            renames = [f"--redefine-sym={name}=inner_{name}" for name in RENAMED[version]]
            subprocess.run(["objcopy", *renames, str(obj)], check=True)
        objects.append(str(obj))
    wrapper = work / "terminate.c"
    wrapper.write_text(WRAPPERS[version])
    subprocess.run(["gcc", *flags, f"-DSTOP_AT={stop_at!r}", "-shared", str(wrapper), *objects,
                    "-o", str(library), "-lm"], check=True)
    with zipfile.ZipFile(target, "w") as archive:
        for name in members:
            archive.write(work / name, name)
    return target
