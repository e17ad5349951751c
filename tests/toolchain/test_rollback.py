"""Rollback and reset of the project's FMUs (FMI 2 and FMI 3), through FMPy's low-level classes.

After get-state / step N / set-state, the N steps must repeat bit for bit (exact equality of
every Real variable, outputs, states, derivatives and internals alike), whether the state is
restored directly, after a serialise / deserialise round trip, or deserialised into a second,
independently initialised instance. After reset and a new initialisation, a run repeats exactly.
"""

from pathlib import Path

import numpy as np
import pytest

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

STEP = 1e-3
WARM_UP = 30   # steps before the state is taken
N = 40         # steps recorded after it

# constant inputs that keep every model moving over the recorded window
INPUTS = {
    "DCMotor": {"V": 1.0, "tau_load": 1e-3},
    "MotorDrive": {"x_ref": 1e-3, "f_load": 100.0},
    "Muscle": {"x_motor": 0.01, "v_motor": 0.05},
}


class Slave:
    """The few calls the tests need, the same for FMI 2 and FMI 3."""

    def __init__(self, fmu: Path, unzipped: str, version: int, name: str):
        md = read_model_description(str(fmu))
        self.version = version
        self.refs = {v.name: v.valueReference for v in md.modelVariables}
        self.all_refs = sorted(self.refs.values())
        if version == 2:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped,
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        else:
            self.fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzipped,
                                 modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.time = 0.0

    def initialize(self, inputs: dict[str, float]) -> None:
        self.set(inputs)
        if self.version == 2:
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=0.0)
        self.fmu.exitInitializationMode()
        self.time = 0.0

    def set(self, values: dict[str, float]) -> None:
        refs, vals = [self.refs[k] for k in values], list(values.values())
        (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(refs, vals)

    def values(self) -> list[float]:
        return list((self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(self.all_refs))

    def run(self, n: int) -> np.ndarray:
        """n steps; row k: every Real variable after step k."""
        rows = []
        for _ in range(n):
            self.fmu.doStep(currentCommunicationPoint=self.time, communicationStepSize=STEP)
            self.time += STEP
            rows.append(self.values())
        return np.array(rows)

    def get_state(self):
        return self.fmu.getFMUstate() if self.version == 2 else self.fmu.getFMUState()

    def set_state(self, state, time: float) -> None:
        (self.fmu.setFMUstate if self.version == 2 else self.fmu.setFMUState)(state)
        self.time = time

    def free_state(self, state) -> None:
        (self.fmu.freeFMUstate if self.version == 2 else self.fmu.freeFMUState)(state)

    def serialize(self, state) -> bytes:
        return self.fmu.serializeFMUstate(state) if self.version == 2 else self.fmu.serializeFMUState(state)

    def deserialize(self, data: bytes):
        return self.fmu.deSerializeFMUstate(data) if self.version == 2 else self.fmu.deserializeFMUState(data)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def make_slave(fmu_dir, fmi_version, tmp_path):
    created = []

    def make(model: str, name: str = "a") -> Slave:
        fmu = fmu_dir / f"{model}.fmu"
        unzipped = extract(str(fmu), unzipdir=str(tmp_path / f"{model}-{name}"))
        slave = Slave(fmu, unzipped, fmi_version, name)
        created.append(slave)
        return slave

    yield make
    for slave in created:
        slave.close()


def _assert_moves(rows: np.ndarray) -> None:
    """The window must change the model, else replaying it would prove nothing."""
    assert np.any(rows[0] != rows[-1]), "no variable changes over the recorded window"


MODELS = sorted(INPUTS)


@pytest.mark.parametrize("model", MODELS)
def test_set_state_repeats_the_steps_exactly(make_slave, model):
    s = make_slave(model)
    s.initialize(INPUTS[model])
    s.run(WARM_UP)
    t_state = s.time
    state = s.get_state()
    first = s.run(N)
    _assert_moves(first)
    s.set_state(state, t_state)
    second = s.run(N)
    np.testing.assert_array_equal(second, first)
    # a state can be restored more than once, also after stepping past it again
    s.set_state(state, t_state)
    np.testing.assert_array_equal(s.run(N), first)
    s.free_state(state)


@pytest.mark.parametrize("model", MODELS)
def test_serialized_state_repeats_the_steps_exactly(make_slave, model):
    s = make_slave(model)
    s.initialize(INPUTS[model])
    s.run(WARM_UP)
    t_state = s.time
    state = s.get_state()
    data = s.serialize(state)
    s.free_state(state)
    first = s.run(N)
    _assert_moves(first)
    restored = s.deserialize(data)
    assert s.serialize(restored) == data, "serialise(deserialise(bytes)) changed the bytes"
    s.set_state(restored, t_state)
    np.testing.assert_array_equal(s.run(N), first)
    s.free_state(restored)

    # the bytes carry everything: a second instance, initialised with other inputs, continues identically
    other = make_slave(model, "b")
    other.initialize({name: 0.0 for name in INPUTS[model]})
    into_other = other.deserialize(data)
    other.set_state(into_other, t_state)
    np.testing.assert_array_equal(other.run(N), first)
    other.free_state(into_other)


@pytest.mark.parametrize("model", MODELS)
def test_reset_and_reinitialisation_repeat_the_run_exactly(make_slave, model):
    s = make_slave(model)
    s.initialize(INPUTS[model])
    initial = s.values()
    first = s.run(WARM_UP + N)
    _assert_moves(first)
    s.fmu.reset()
    s.initialize(INPUTS[model])
    assert s.values() == initial
    np.testing.assert_array_equal(s.run(WARM_UP + N), first)
