"""A leg scenario as a standard SSP package: the drive and muscle FMUs, the leg and its
controller as an FMU of their own (`leg_fmu`, built with pythonfmu), every connection, the
scenario's start values (gains, overrides, each drive's `x_start`), its pushes (inside the leg
FMU) and its span as DefaultExperiment. libcosim and cosim run it (`cosim run system.ssp`)."""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

from . import leg_fmu, ssp, systems
from .schema import Scenario
from .system import Built

LEG_FMU = "CosimLeg.fmu"


def build_leg_fmu(scenario: Scenario, built: Built, folder: Path) -> Path:
    """resources/leg.json and the pythonfmu FMU of the scenario's leg, in `folder`."""
    from pythonfmu.builder import FmuBuilder

    script = folder / Path(leg_fmu.__file__).name
    shutil.copy2(leg_fmu.__file__, script)  # built from its own folder: nothing else of cosim on sys.path
    config = folder / leg_fmu.CONFIG
    config.write_text(json.dumps({"scenario": scenario.model_dump(mode="json"),
                                  "muscle_defaults": built.leg.muscle_defaults}), encoding="utf-8")
    return FmuBuilder.build_FMU(script, dest=folder / LEG_FMU, project_files=[config],
                                canGetAndSetFMUstate=True, needsExecutionTool=True)


def leg_package(scenario: Scenario, built: Built, path: Path) -> Path:
    """Write the scenario's leg system to the .ssp file `path`."""
    system = built.system
    with tempfile.TemporaryDirectory(prefix="cosim-export-") as tmp:
        files = {"leg": build_leg_fmu(scenario, built, Path(tmp)), **{
            c.name: built.fmu_files["drive" if c.name.startswith("drive_") else "muscle"]
            for c in system.components if c.name != "leg"}}
        components = {c.name: (files[c.name], systems.connectors(c)) for c in system.components}
        parameters = {k: v for c in system.components if c.name != "leg" for k, v in systems.package_values(c).items()}
        return ssp.write(path, scenario.name, components, systems.connection_pairs(system), parameters,
                         (scenario.simulation.start_time, scenario.simulation.stop_time))
