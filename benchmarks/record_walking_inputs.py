"""Records the inputs one MotorDrive and one Muscle FMU see in the biped walk with a push
(walking_push.yaml), for the doStep benchmark of bench_toolchain.py. Run by hand:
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
OUT = ROOT / "benchmarks" / "data" / "walking_inputs.csv"


def main() -> None:
    scenario, built, _ = load_built(ROOT / "scenarios" / "walking_push.yaml")
    components = {c.name: c for c in built.system.components}
    columns, rows, starts = [], {}, []
    for model, name in COMPONENTS.items():
        component = components[name]
        inputs = [n for n, v in component.variables.items() if v.causality.name.lower() == "input"]
        starts += [f"# {model}.{k} = {v!r}" for k, v in component.start_values.items()]
        columns += [f"{model}.{n}" for n in inputs]
        inner = component.do_step

        def recorded(t, h, inner=inner, component=component, inputs=inputs):
            handle = component.resolve(inputs)
            values = handle.buffer.copy()
            component.get(handle, values)
            rows.setdefault(round(t / h), {})[component.name] = list(values)
            inner(t, h)

        component.do_step = recorded
    sim = scenario.simulation
    coupling = dataclasses.replace(algorithm(scenario), native=False)
    Execution(built.system, coupling, sim.step, sim.start_time, sim.stop_time, events=built.events).run()
    with open(OUT, "w") as f:
        f.write("\n".join(starts) + "\n" + ",".join(columns) + "\n")
        for k in sorted(rows):
            f.write(",".join(f"{v:.17g}" for name in COMPONENTS.values() for v in rows[k][name]) + "\n")
    print(f"{len(rows)} steps, {len(columns)} inputs -> {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
