"""Benchmark: the biped walking scenario (walking.yaml: the biped plant and its controller,
all nine muscles per leg, 36 FMUs) at a 1 ms step.

Prints, side by side in one run, wall time, real-time factor (simulated s per wall-clock s)
and time per communication step for the engine's three ways of stepping the FMUs: the
native group shared with a worker thread (the default), the native group on one thread, and
every FMU called from Python. Then where the time goes on one thread, where the parts add up
to the wall time: the FMUs (the native group's calls: the inputs, set, doStep and get of all
36 FMUs, in C), the Python leg component (dynamics and controller), the master (events,
bookkeeping, the Python side of the calls) and the set-up and end of the run. The parts are
clocked by wrapping those calls for one extra run. Last, the walk recording the scenario's
default outputs (212 of them, every step) to a CSV and to Parquet, and with every observer
`cosim run` has (the CSV and the run-health statistics), next to the walk without recording,
wall and CPU time. Run by hand: `python benchmarks/bench_walking.py`.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

from cosim.engine import CsvWriter, Execution, FmuComponent, ParquetWriter, Recorder
from cosim.engine.group import Group
from cosim.scenario import health
from cosim.scenario.loader import load_built
from cosim.scenario.system import algorithm

ROOT = Path(__file__).resolve().parents[1]
MODES = {"native, worker thread": dict(native=True, one_thread=False),
         "native, one thread": dict(native=True, one_thread=True),
         "Python calls": dict(native=False, one_thread=True)}


def execution(scenario_file: Path, native: bool = True, one_thread: bool = False,
              observers: tuple = (), recording=None) -> tuple[Execution, object]:
    """The run; ``recording(built)``: the observers recording the built scenario, or None."""
    scenario, built, _ = load_built(scenario_file)
    if recording is not None:
        observers = (*observers, *recording(built))
    sim = scenario.simulation
    coupling = dataclasses.replace(algorithm(scenario), native=native, one_thread=one_thread)
    return Execution(built.system, coupling, sim.step, sim.start_time, sim.stop_time, events=built.events,
                     observers=observers), scenario


class Stopwatch:
    """Observer noting when stepping starts and when the last step ended (the rest of a run is
    set-up and tear-down: extracting, loading, instantiating, initialising and freeing the
    FMUs, removing their extraction)."""

    def simulation_started(self, run) -> None:
        self.started = time.perf_counter()

    def step_completed(self, tick: int, time_: float) -> None:
        self.finished = time.perf_counter()

    def simulation_finished(self, end_time: float) -> None:
        pass

    def simulation_aborted(self, time_: float, reason: str) -> None:
        pass


def timed_run(scenario_file: Path, mode: dict, recording=None) -> tuple[float, float, float, int, float]:
    """(wall time of the run, of its stepping alone, simulated time (s), steps, CPU time of
    the process (s)); ``recording``: see `execution`."""
    watch = Stopwatch()
    ex, scenario = execution(scenario_file, **mode, observers=(watch,), recording=recording)
    start, cpu = time.perf_counter(), time.process_time()
    summary = ex.run()
    wall = time.perf_counter() - start
    cpu = time.process_time() - cpu
    simulated = scenario.simulation.stop_time - scenario.simulation.start_time
    return wall, watch.finished - watch.started, simulated, summary.steps, cpu


def clocked(owner, name: str, spent: dict, key: str) -> None:
    """Replace owner.name by a wrapper adding its wall time to spent[key]."""
    inner = getattr(owner, name)

    def wrapper(*args, inner=inner):
        start = time.perf_counter()
        result = inner(*args)
        spent[key] += time.perf_counter() - start
        return result

    setattr(owner, name, wrapper)


def breakdown(scenario_file: Path) -> dict[str, float]:
    """Seconds in the FMUs' native group, in the leg's do_step, stepping and in all (one thread)."""
    watch = Stopwatch()
    ex, _ = execution(scenario_file, native=True, one_thread=True, observers=(watch,))
    spent = {"fmu": 0.0, "leg": 0.0}
    for component in ex.system.components:
        if not isinstance(component, FmuComponent):
            clocked(component, "do_step", spent, "leg")
    originals = Group.start, Group.finish
    try:
        clocked(Group, "start", spent, "fmu")
        clocked(Group, "finish", spent, "fmu")
        start = time.perf_counter()
        ex.run()
        spent["all"] = time.perf_counter() - start
        spent["stepping"] = watch.finished - watch.started
    finally:
        Group.start, Group.finish = originals
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "walking.yaml")
    parser.add_argument("--repeat", type=int, default=3, help="runs per mode (the best is shown)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    n_fmus = sum(isinstance(c, FmuComponent) for c in execution(args.scenario)[0].system.components)
    timed_run(args.scenario, MODES["native, one thread"])  # warm-up: numba cache, FMU extraction
    results = {name: min(timed_run(args.scenario, mode) for _ in range(args.repeat)) for name, mode in MODES.items()}
    _, _, simulated, steps, _ = results["native, worker thread"]
    print(f"scenario {args.scenario.name}: {n_fmus} FMUs, {steps} steps of {simulated / steps * 1e3:g} ms, "
          f"load average {load:.2f} on {os.cpu_count()} cpus, best of {args.repeat}")
    print(f"  {'FMUs stepped by':<24} {'wall [s]':>9} {'real-time factor':>17} {'set-up+end [s]':>15} "
          f"{'per step [us]':>14}")
    for name, (wall, stepping, _, _, _) in results.items():
        print(f"  {name:<24} {wall:9.3f} {simulated / wall:17.2f} {wall - stepping:15.3f} "
              f"{stepping / steps * 1e6:14.1f}")
    print("  (real-time factor: simulated time over the run's whole wall time, set-up included;\n"
          "   target >= 10 with the default, the worker thread)")
    parts = breakdown(args.scenario)
    total = parts["all"]
    master = parts["stepping"] - parts["fmu"] - parts["leg"]
    print(f"  where the time goes on one thread (one clocked run, {total:.3f} s):")
    for name, seconds in ((f"FMUs: inputs, set, doStep, get ({n_fmus} FMUs, C)", parts["fmu"]),
                          ("leg component (dynamics + controller)", parts["leg"]),
                          ("master (events, bookkeeping, Python calls)", master),
                          ("set-up and end (spread over the steps)", total - parts["stepping"])):
        print(f"    {name:<44} {seconds / steps * 1e6:8.1f} us/step  {100 * seconds / total:5.1f} %")
    recording(args.scenario, args.repeat)


def recording(scenario_file: Path, repeat: int) -> None:
    """The default stepping without recording, and recording the default outputs every step."""
    folder = Path(tempfile.mkdtemp(prefix="bench-walking-"))

    def csv(built) -> tuple:
        return (Recorder(built.outputs, [CsvWriter(folder / "walk.csv")]),)

    variants = {"no recording": None,
                "default outputs -> CSV": csv,
                "default outputs -> Parquet": lambda built: (
                    Recorder(built.outputs, [ParquetWriter(folder / "walk.parquet")]),),
                "CSV + health (cosim run)": lambda built: (
                    *csv(built), health.observer(health.watches(built.system)))}
    mode = MODES["native, worker thread"]
    print("  recording (native, worker thread; cosim run: the CSV and the run-health statistics):")
    print(f"    {'':<28} {'wall [s]':>9} {'real-time factor':>17} {'CPU [s]':>8}")
    for name, make in variants.items():
        wall, _, simulated, _, cpu = min(timed_run(scenario_file, mode, make) for _ in range(repeat))
        print(f"    {name:<28} {wall:9.3f} {simulated / wall:17.2f} {cpu:8.3f}")
    outputs = len(load_built(scenario_file)[1].outputs)
    print(f"    ({outputs} outputs and the time per row, every step; target >= 8x real time as cosim run)")


if __name__ == "__main__":
    main()
