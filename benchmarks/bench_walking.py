"""Benchmark: the two-leg walking scenario (all nine muscles per leg, 36 FMUs) at a 1 ms step.

Prints wall time, real-time factor (simulated s per wall-clock s), time per communication
step, and where the time goes: inside the FMUs' doStep (C, through FMPy), in the Python leg
component (dynamics and controller), and the master (exchange, get/set, bookkeeping). The
shares are measured by wrapping each component's do_step with a clock for one run, next to
an unwrapped run for the wall time. Run by hand: `python benchmarks/bench_walking.py`.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from cosim.engine import Execution, FmuComponent
from cosim.scenario.loader import load_built
from cosim.scenario.system import algorithm

ROOT = Path(__file__).resolve().parents[1]


def execution(scenario_file: Path) -> tuple[Execution, object]:
    scenario, built, _ = load_built(scenario_file)
    sim = scenario.simulation
    return Execution(built.system, algorithm(scenario), sim.step, sim.start_time, sim.stop_time,
                     events=built.events), scenario


def timed_run(scenario_file: Path) -> tuple[float, float, int]:
    ex, scenario = execution(scenario_file)
    start = time.perf_counter()
    summary = ex.run()
    return time.perf_counter() - start, scenario.simulation.stop_time - scenario.simulation.start_time, summary.steps


def breakdown(scenario_file: Path) -> dict[str, float]:
    """Seconds spent in FMU do_step, in the leg's do_step, and in all (wrapped run)."""
    ex, _ = execution(scenario_file)
    spent = {"fmu": 0.0, "leg": 0.0}
    for component in ex.system.components:
        kind = "fmu" if isinstance(component, FmuComponent) else "leg"
        inner = component.do_step

        def clocked(t, h, inner=inner, kind=kind):
            start = time.perf_counter()
            inner(t, h)
            spent[kind] += time.perf_counter() - start

        component.do_step = clocked
    start = time.perf_counter()
    ex.run()
    spent["all"] = time.perf_counter() - start
    return spent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenario", type=Path, default=ROOT / "scenarios" / "walking_push.yaml")
    parser.add_argument("--repeat", type=int, default=2, help="runs of the wall-time measurement (best is shown)")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    runs = [timed_run(args.scenario) for _ in range(args.repeat)]
    wall, simulated, steps = min(runs)
    parts = breakdown(args.scenario)
    n_fmus = sum(isinstance(c, FmuComponent) for c in execution(args.scenario)[0].system.components)
    print(f"scenario {args.scenario.name}: {n_fmus} FMUs, {steps} steps of {simulated / steps * 1e3:g} ms, "
          f"load average {load:.2f} on {os.cpu_count()} cpus")
    print(f"  wall time            {wall:8.3f} s   (best of {args.repeat})")
    print(f"  real-time factor     {simulated / wall:8.2f}     (simulated s per wall-clock s; target >= 10)")
    print(f"  per communication    {wall / steps * 1e6:8.1f} us")
    total = parts["all"]
    master = total - parts["fmu"] - parts["leg"]
    print(f"  where the time goes (one clocked run, {total:.3f} s):")
    for name, seconds in (("FMU doStep (36 FMUs, C via FMPy)", parts["fmu"]),
                          ("leg component (dynamics + controller)", parts["leg"]),
                          ("master (exchange, get/set, events, bookkeeping)", master)):
        print(f"    {name:<48} {seconds / steps * 1e6:8.1f} us/step  {100 * seconds / total:5.1f} %")


if __name__ == "__main__":
    main()
