"""No memory leak across FMU life cycles: 10,000 instantiate / setup / initialise / doStep /
terminate / freeInstance cycles of the Muscle FMU, its shared library loaded once by FMPy
(fmi2FreeInstance / fmi3FreeInstance are called directly: FMPy's freeInstance() would also
unload the library, and the next instantiate would then crash in unmapped code).

Resident memory (from /proc/self/statm, no psutil needed) is measured after 1,000 warm-up cycles
(allocator pools, FMPy's ctypes caches) and again after 10,000 cycles; it may grow by less than
2 MB. Each cycle also takes, serialises and frees an FMU state and leaves one state for
freeInstance to free, so a leak in the state bookkeeping would show too.
Measured on the development machine: growth 0 kB (FMI 2, RSS 48.6 MB) and 12 kB (FMI 3,
49.3 MB) over the 9,000 measured cycles, about 0.4 s for the 10,000 cycles per version. With
fmi2FreeInstance left out of the loop the same test measures +16.7 MB (about 1.9 kB per
instance) and fails, so the bound does detect a leak of one instance per cycle.
"""

import os
import sys

import pytest

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

WARM_UP = 1_000
CYCLES = 10_000
MAX_GROWTH = 2 * 1024 * 1024  # bytes

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/statm")


def rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_life_cycles_do_not_grow_resident_memory(fmu_dir, fmi_version, tmp_path):
    fmu = fmu_dir / "Muscle.fmu"
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(fmu), unzipdir=str(tmp_path / "Muscle"))
    # one FMPy object: the shared library is loaded once; every cycle is a new instance of it
    if fmi_version == 2:
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="Muscle", instanceName="m")
    else:
        slave = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzipped, modelIdentifier="Muscle",
                          instanceName="m")
    inputs = [refs["x_motor"], refs["v_motor"]]
    f_ref = [refs["f"]]
    last_force = None

    def cycle():
        nonlocal last_force
        slave.instantiate()
        if fmi_version == 2:
            slave.setReal(inputs, [0.01, 0.05])
            slave.setupExperiment(startTime=0.0)
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
            state = slave.getFMUstate()
            slave.serializeFMUstate(state)
            slave.freeFMUstate(state)
            slave.getFMUstate()  # left to fmi2FreeInstance
            last_force = slave.getReal(f_ref)[0]
        else:
            slave.setFloat64(inputs, [0.01, 0.05])
            slave.enterInitializationMode(startTime=0.0)
            slave.exitInitializationMode()
            slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-3)
            state = slave.getFMUState()
            slave.serializeFMUState(state)
            slave.freeFMUState(state)
            slave.getFMUState()  # left to fmi3FreeInstance
            last_force = slave.getFloat64(f_ref)[0]
        slave.terminate()
        # FMPy's freeInstance() also unloads the library; call the FMI function itself instead
        if fmi_version == 2:
            slave.fmi2FreeInstance(slave.component)
        else:
            slave.fmi3FreeInstance(slave.component)

    try:
        for _ in range(WARM_UP):
            cycle()
        force_after_warm_up = last_force
        before = rss_bytes()
        for _ in range(CYCLES - WARM_UP):
            cycle()
        after = rss_bytes()
    finally:
        slave.freeLibrary()
    # every cycle really ran the model, and the same way
    assert force_after_warm_up > 0.0 and last_force == force_after_warm_up
    growth = after - before
    assert growth < MAX_GROWTH, (
        f"resident memory grew by {growth / 1024:.0f} kB over {CYCLES - WARM_UP} cycles "
        f"({before / 2**20:.1f} MB -> {after / 2**20:.1f} MB); allowed {MAX_GROWTH / 1024:.0f} kB")
