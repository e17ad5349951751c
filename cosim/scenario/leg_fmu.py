"""The leg and its controller as an FMI 2.0 Co-Simulation FMU of their own (pythonfmu), so
that the whole leg system can leave cosim as a standard SSP package (`export.leg_package`).

The FMU carries its scenario in resources/leg.json (the validated scenario and the Muscle
model's parameter values) and runs `system.LegComponent` on it: the same variables, the
same float kernels, and the scenario's pushes applied by the engine's own `EventSchedule`
at each step start, so a run of the package is the scenario's run. It needs an interpreter
with cosim installed (pythonfmu FMUs run Python; `needsExecutionTool`).

This file is the FMU's script: pythonfmu copies it into the FMU and imports it there.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

from pythonfmu import Fmi2Causality, Fmi2Slave, Real

from cosim.engine import SetValue, System
from cosim.engine.events import EventSchedule
from cosim.engine.timebase import TimeBase
from cosim.engine.variables import Causality
from cosim.scenario.schema import Scenario
from cosim.scenario.system import LegComponent, push_events

CONFIG = "leg.json"
"""The FMU's resource file: {"scenario": validated scenario, "muscle_defaults": {...}}."""

CAUSALITIES = {Causality.INPUT: Fmi2Causality.input, Causality.OUTPUT: Fmi2Causality.output}


class _Unconnected:
    """What `EventSchedule.apply` is handed inside the FMU: the push inputs have no connection."""

    @staticmethod
    def disconnect(component: int, variable: str) -> bool:
        return False


class CosimLeg(Fmi2Slave):
    """The leg component (`system.LegComponent`) of the scenario in resources/leg.json."""

    author = "cosim"
    description = "The biarticular leg and its controller (cosim), moved by its muscle forces"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        config = json.loads((Path(self.resources) / CONFIG).read_text(encoding="utf-8"))
        self.scenario = Scenario.model_validate(config["scenario"])
        self.leg = LegComponent(self.scenario, config["muscle_defaults"])
        values = self.leg.values
        for variable in self.leg.variables.values():
            index = self.leg.index(variable.name)
            self.register_variable(Real(
                variable.name, causality=CAUSALITIES[variable.causality],
                getter=lambda i=index: float(values[i]), setter=lambda v, i=index: values.__setitem__(i, v)))
        self._events: EventSchedule | None = None

    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        sim = self.scenario.simulation
        self._time_base = TimeBase.spanning(start_time, sim.stop_time if stop_time is None else stop_time, sim.step)

    def enter_initialization_mode(self) -> None:
        """Set up the leg and the pushes that start within the master's run (it may end the
        run before the scenario does: the later pushes never come)."""
        grid = self._time_base
        self.leg.setup(grid.start, grid.stop)
        pushes = [e for e in push_events(self.scenario)
                  if grid.first_tick_at(e.time if isinstance(e, SetValue) else e.start_time) < grid.count]
        self._events = EventSchedule(System([self.leg], []), pushes, grid)

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One step; the time and step are taken on the scenario's grid (start + k * step, as
        cosim's engine computes them), since a master may round them otherwise (libcosim
        counts nanoseconds) and the gait plan is a function of time."""
        grid = self._time_base
        tick = grid.first_tick_at(current_time)
        time = grid.time(tick)
        ticks = round(step_size / grid.tick)
        h = ticks * grid.tick if ticks >= 1 and abs(step_size - ticks * grid.tick) <= 1e-9 * grid.tick else step_size
        self._events.apply(tick, time, _Unconnected)
        self.leg.do_step(time, h)
        return True

    def _get_fmu_state(self):
        return self.leg.get_state(), self._events.position()

    def _set_fmu_state(self, state) -> None:
        leg_state, position = state
        self.leg.set_state(leg_state)
        self._events.rewind(position)

    def to_xml(self, model_options=None) -> ET.Element:
        """pythonfmu's modelDescription, plus what it leaves out: no output depends directly
        on an input (`LegComponent.FEEDTHROUGH`), at initialisation either."""
        root = super().to_xml(model_options or {})
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        initial = ET.SubElement(structure, "InitialUnknowns")
        for unknown in outputs if outputs is not None else ():
            unknown.set("dependencies", "")
            ET.SubElement(initial, "Unknown", index=unknown.get("index"), dependencies="")
        return root
