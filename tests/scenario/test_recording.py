"""Recording a shipped scenario: the block recorder (one native read of every FMU, orjson
formatting) writes the same bytes as the writer it replaced, kept here as the reference:
every component read through its own ``get`` after each step and each row written with
``",".join(map(repr, row))`` (reruns: tests/scenario/test_run.py)."""

from pathlib import Path

import numpy as np
import pytest

from cosim.engine import CsvWriter, Execution, Recorder
from cosim.engine.system import VariableRef
from cosim.scenario.loader import load_built
from cosim.scenario.system import algorithm

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


class ReferenceWriter:
    """The recorder and CSV writer cosim had before blocks: per component ``get``, per row ``repr``."""

    def __init__(self, variables, path: Path) -> None:
        self.variables, self.path = tuple(variables), path

    def simulation_started(self, run) -> None:
        self.probes = []
        for column, reference in enumerate(self.variables, start=1):
            name = VariableRef.parse(reference).component
            component = run.system.components[run.system.position(name)]
            handle = component.resolve([run.system.variable(reference)[1].name])
            self.probes.append((component, handle, np.zeros(1), column))
        self.row = np.zeros(1 + len(self.variables))
        self.file = self.path.open("w", encoding="utf-8", newline="\n")
        self.file.write(",".join(("time", *self.variables)) + "\n")

    def step_completed(self, step, time) -> None:
        self.row[0] = time
        for component, handle, value, column in self.probes:
            component.get(handle, value)
            self.row[column] = value[0]
        self.file.write(",".join(map(repr, self.row.tolist())) + "\n")

    def simulation_finished(self, time) -> None:
        self.file.close()

    def simulation_aborted(self, time, reason) -> None:
        self.file.close()


@pytest.mark.slow
def test_walking_push_csv_is_byte_identical_to_the_previous_writer(tmp_path):
    scenario, built, _ = load_built(SCENARIOS / "walking_push.yaml")
    sim = scenario.simulation
    new, old = tmp_path / "new.csv", tmp_path / "old.csv"
    Execution(built.system, algorithm(scenario), sim.step, sim.start_time, sim.stop_time, events=built.events,
              observers=[Recorder(built.outputs, [CsvWriter(new)]), ReferenceWriter(built.outputs, old)]).run()
    assert len(built.outputs) > 200  # the default outputs, every step
    assert new.read_bytes() == old.read_bytes()
    assert len(new.read_text().splitlines()) == 1 + round((sim.stop_time - sim.start_time) / sim.step) + 1
