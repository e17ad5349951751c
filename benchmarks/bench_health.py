"""Benchmark: the run-health overhead of `cosim run` on the walking system (36 FMUs).

- set-up: `health.watches` (which variables each check watches), median of 20 calls, ms;
- per step, at step 50 of a run (200 calls at a time, each told a step of its own, median of
  31 rounds, us): the recorder of the scenario's outputs with the health statistics, as
  `cosim run` observes a run (one read of the run's `Sampler` for both), and the statistics
  alone; the FMU reads of a `Gather` per observer against the one `Gather` of the union of
  their variables that the sampler makes, timed alternately.

Run by hand: `python benchmarks/bench_health.py`; for a before/after, run it again with
PYTHONPATH set to a checkout of the older commit (and COSIM_FMU_DIR to built FMUs).
"""

from __future__ import annotations

import argparse
import itertools
import os
import statistics
import time
from pathlib import Path

from cosim.scenario import health
from cosim.scenario.loader import load_built

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "walking_push.yaml"


def setup_time(system) -> float:
    """Median wall time of `health.watches` (s)."""
    times = []
    for _ in range(20):
        start = time.perf_counter()
        health.watches(system)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


class NullSink:
    def begin(self, columns, types=()) -> None:
        pass

    def write(self, rows) -> None:
        pass

    def finish(self) -> None:
        pass

    def abort(self, time_, reason) -> None:
        pass


def step_times(scenario, built, calls: int = 200, rounds: int = 31) -> dict[str, float]:
    """Per configuration, the median time (s) of one step of it (module docstring)."""
    import numpy as np

    from cosim.engine import Execution, Recorder
    from cosim.engine.observers import Gather
    from cosim.scenario.systems import engine_algorithm

    recorder, statistics_ = Recorder(built.outputs, [NullSink()]), health.observer(health.watches(built.system))
    steps = itertools.count(51)  # a new step for every call: the sampler reads again

    def both(step: int) -> None:
        recorder.step_completed(step, 0.05)
        statistics_.step_completed(step, 0.05)

    configurations = {"recorder + health statistics, as run": lambda: both(next(steps)),
                      "health statistics alone": lambda: statistics_.step_completed(next(steps), 0.05)}
    measured = {}

    def add_reads() -> None:
        """The reads alone (a Gather resolves FMU handles: made once the FMUs are instantiated)."""
        recorded = [v for v in built.outputs if built.system.variable(v)[1].type.numeric]
        groups = [recorded, list(statistics_.variables)]
        buffers = [np.zeros(len(g)) for g in groups]
        own = [Gather(built.system, g) for g in groups]
        union = list(dict.fromkeys(recorded + list(statistics_.variables)))
        shared, shared_buffer = Gather(built.system, union), np.zeros(len(union))
        configurations["reads: a Gather each"] = lambda: [g.read(out) for g, out in zip(own, buffers)]
        configurations["read: one Gather of both (the sampler's)"] = lambda: shared.read(shared_buffer)

    class Probe:
        def simulation_started(self, run_info) -> None:
            pass

        def step_completed(self, step: int, time_: float) -> None:
            if step != 50:
                return
            add_reads()
            for _ in range(rounds):
                for name, once in configurations.items():
                    start = time.perf_counter()
                    for _ in range(calls):
                        once()
                    measured.setdefault(name, []).append((time.perf_counter() - start) / calls)

        def simulation_finished(self, time_: float) -> None:
            pass

        def simulation_aborted(self, time_: float, reason: str) -> None:
            pass

    sim = scenario.simulation
    Execution(built.system, engine_algorithm(sim, True, built.watch), sim.step, sim.start_time, 0.06,
              observers=[recorder, statistics_, Probe()]).run()
    return {name: statistics.median(values) for name, values in measured.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.parse_args()
    scenario, built, _ = load_built(SCENARIO)
    n_variables = sum(len(c.variables) for c in built.system.components)
    print(f"{SCENARIO.name}: {len(built.system.components)} components, {n_variables} variables; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus")
    print(f"  health.watches (set-up): {setup_time(built.system) * 1e3:.2f} ms")
    for name, seconds in step_times(scenario, built).items():
        print(f"  {name:<40} {seconds * 1e6:6.2f} us/step")


if __name__ == "__main__":
    main()
