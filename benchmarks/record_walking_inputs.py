"""Records the inputs one MotorDrive and one Muscle FMU see in the biped walk with a push
(walking_push.yaml), for the doStep benchmark of bench_toolchain.py (which also records every
drive and muscle with `record` for its last table). Run by hand:
python benchmarks/record_walking_inputs.py

The FMUs are called from Python (``native=False``), so that the wrapped ``do_step`` sees every
step: the native group steps them in C and would record nothing. Both ways give the same
trajectory (the engine's paths agree bit for bit).

Writes benchmarks/data/walking_inputs.csv: one row per 1 ms communication step (the inputs
each FMU holds over the step), columns `<model>.<input>`; the first lines, starting with '#',
give the start values (parameters) each FMU was initialised with, as `# <model>.<name> = value`.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cosim.engine import Execution  # noqa: E402
from cosim.scenario.loader import load_built  # noqa: E402
from cosim.scenario.system import algorithm  # noqa: E402

COMPONENTS = {"MotorDrive": "drive_left_e1", "Muscle": "muscle_left_e1"}
SCENARIO = ROOT / "scenarios" / "walking_push.yaml"
OUT = ROOT / "benchmarks" / "data" / "walking_inputs.csv"


def record(prefixes: tuple[str, ...] = ("drive_", "muscle_")) -> dict[str, tuple[dict[str, float], list[str], list[list[float]]]]:
    """The inputs every FMU component whose name starts with one of ``prefixes`` holds over each
    step of the walk: component name -> (its start values, its input names, one row per step)."""
    scenario, built, _ = load_built(SCENARIO)
    recorded_rows: dict[str, dict[int, list[float]]] = {}
    inputs_of, starts_of = {}, {}
    for component in built.system.components:
        if not component.name.startswith(prefixes):
            continue
        inputs = [n for n, v in component.variables.items() if v.causality.name.lower() == "input"]
        inputs_of[component.name], starts_of[component.name] = inputs, dict(component.start_values)
        inner = component.do_step

        def recorded(t, h, inner=inner, component=component, inputs=inputs):
            handle = component.resolve(inputs)
            values = handle.buffer.copy()
            component.get(handle, values)
            recorded_rows.setdefault(component.name, {})[round(t / h)] = list(values)  # a repeated step: its last pass
            inner(t, h)

        component.do_step = recorded
    sim = scenario.simulation
    coupling = dataclasses.replace(algorithm(scenario), native=False)
    Execution(built.system, coupling, sim.step, sim.start_time, sim.stop_time, events=built.events).run()
    return {name: (starts_of[name], inputs_of[name], [rows[k] for k in sorted(rows)])
            for name, rows in recorded_rows.items()}


def main() -> None:
    recording = record(tuple(COMPONENTS.values()))
    columns, starts = [], []
    for model, name in COMPONENTS.items():
        start, inputs, _ = recording[name]
        starts += [f"# {model}.{k} = {v!r}" for k, v in start.items()]
        columns += [f"{model}.{n}" for n in inputs]
    steps = zip(*(recording[name][2] for name in COMPONENTS.values()))
    with open(OUT, "w") as f:
        f.write("\n".join(starts) + "\n" + ",".join(columns) + "\n")
        for step in steps:
            f.write(",".join(f"{v:.17g}" for row in step for v in row) + "\n")
    print(f"{len(recording[COMPONENTS['MotorDrive']][2])} steps, {len(columns)} inputs -> {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
