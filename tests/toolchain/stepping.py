"""A plain lock-step loop over one FMU with FMPy's low-level API, for the toolchain tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


def open_fmu(path: Path, instance_name: str = "instance"):
    """(slave, value references by name), instantiated but not initialised."""
    description = read_model_description(str(path))
    cls = FMU3Slave if description.fmiVersion.startswith("3") else FMU2Slave
    slave = cls(guid=description.guid, unzipDirectory=extract(str(path)),
                modelIdentifier=description.coSimulation.modelIdentifier, instanceName=instance_name)
    slave.instantiate()
    return slave, {v.name: v.valueReference for v in description.modelVariables}


def set_values(slave, vrs, values: dict[str, float]) -> None:
    if values:
        refs = [vrs[n] for n in values]
        (slave.setFloat64 if isinstance(slave, FMU3Slave) else slave.setReal)(refs, list(values.values()))


def get_values(slave, vrs, names: list[str]) -> list[float]:
    refs = [vrs[n] for n in names]
    return (slave.getFloat64 if isinstance(slave, FMU3Slave) else slave.getReal)(refs)


def initialise(slave, vrs, start: dict[str, float]) -> None:
    set_values(slave, vrs, start)
    if isinstance(slave, FMU3Slave):
        slave.enterInitializationMode(startTime=0.0)
    else:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
    slave.exitInitializationMode()


def simulate(path: Path, outputs: list[str], h: float, n: int, start: dict[str, float] | None = None,
             inputs: dict[str, float] | None = None) -> np.ndarray:
    """Initialise with ``start``, then set constant ``inputs`` and take n steps of h.
    Returns an (n + 1, 1 + len(outputs)) array of time and outputs, row 0 after initialisation."""
    slave, vrs = open_fmu(path)
    try:
        initialise(slave, vrs, start or {})
        rows = [[0.0, *get_values(slave, vrs, outputs)]]
        set_values(slave, vrs, inputs or {})
        for k in range(n):
            slave.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
            rows.append([(k + 1) * h, *get_values(slave, vrs, outputs)])
        slave.terminate()
    finally:
        slave.freeInstance()
    return np.array(rows)
