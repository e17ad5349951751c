"""Engine benchmark, run by hand (not a test):  python benchmarks/bench_engine.py [--quick]

The FMU-only subsystem of N muscles (per muscle a PrescribedMotion, a MotorDrive and a Muscle
FMU; PrescribedMotion, in benchmarks/models/, stands in for the leg with walking-gait
sinusoids), run at a fixed communication step by cosim's engine (Jacobi, order 0) and by
libcosim (libcosimpy, fixed-step algorithm), side by side. Per muscle m:

  motion_m.x_ref, v_ref    -> drive_m.x_ref, v_ref
  motion_m.x_joint, v_joint -> muscle_m.x_joint, v_joint
  drive_m.x, v             -> muscle_m.x_motor, v_motor
  muscle_m.f_motor         -> drive_m.f_load

Prints
  1. the build time of the three FMUs (FMI 2, fresh temporary folder);
  2. N = 18 at h = 1 ms over 2 s: wall time of libcosim and of the engine's three paths
     (native group with its worker thread, native group on one thread, Python calls), the
     ratios engine / libcosim and the largest difference of the final outputs;
  3. the cost against the number of muscles (N = 1, 2, 5, 9, 18) and against 1/h
     (h = 4, 2, 1, 0.5 ms): wall time, time per communication step and per FMU doStep;
  5. (printed before 4) the master overhead per step for 36 FMUs (18 MotorDrive + 18 Muscle)
     with a Python component in the loop, per path, for extrapolation order 0 and order 1
     (first input derivatives to the FMUs): per step minus the FMUs' own work (timed around
     the one-thread native group) minus the Python component; the worker thread's gain,
     waiting by a short spin or on a condition variable;
  4. where the engine's Python path's time goes per communication step (CPU time of the
     stepping thread):
     doStep inside C and get/set in C (timed in a minimal Python master that makes the same
     FMI calls on the same trajectory), FMPy's wrappers and fmu.py's per-call code (per-call
     benchmarks on live instances), the master's Python overhead (the rest); a cProfile of the
     engine's stepping loop.

Timing. Both masters are timed over steps 2..n only: libcosim initialises inside its first
``step()``, so instantiation, initialisation and the first step are timed separately
("setup") in both. The engine is timed by an observer that reads the clock after step 1 and
after the last step (its per-step cost, one Python call, is printed); libcosim runs without
an observer, its outputs are read after the timed steps through a last-value observer added
then. Every figure is the best of ``--repeat`` runs.
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import math
import os
import pstats
import sys
import tempfile
import time
from ctypes import POINTER, c_double
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from cosim.engine import (  # noqa: E402
    Causality, Connection, Execution, FmuComponent, Jacobi, PythonComponent, System, Variable,
)
from cosim.engine import group  # noqa: E402
from cosim.engine.group import Group  # noqa: E402
from cosim.toolchain.builder import build_all, build_fmu  # noqa: E402

log_output_level(CosimLogLevel.WARNING)

MOTION_MODEL = Path(__file__).resolve().parent / "models" / "PrescribedMotion.mo"
MODELS = {"motion": "PrescribedMotion", "drive": "MotorDrive", "muscle": "Muscle"}
N_MAX = 18            # two legs of nine muscles
STOP = 2.0            # s, two strides at 1 Hz
H_MAIN = 1e-3         # s
MUSCLE_COUNTS = (1, 2, 5, 9, 18)
STEP_SIZES = (4e-3, 2e-3, 1e-3, 0.5e-3)
N_FOR_STEP_SCAN = 9
N_FOR_BREAKDOWN = 9
PROFILE_STEPS = 1000
WIRES = (  # (source kind, output, target kind, input)
    ("motion", "x_ref", "drive", "x_ref"),
    ("motion", "v_ref", "drive", "v_ref"),
    ("motion", "x_joint", "muscle", "x_joint"),
    ("motion", "v_joint", "muscle", "v_joint"),
    ("drive", "x", "muscle", "x_motor"),
    ("drive", "v", "muscle", "v_motor"),
    ("muscle", "f_motor", "drive", "f_load"),
)
COMPARED = (("drive", "x"), ("drive", "v"), ("drive", "i"), ("drive", "V"),
            ("muscle", "f"), ("muscle", "f_motor"), ("muscle", "stretch"))
EXCHANGED = (0, 1, 5)  # of COMPARED: the connected outputs, the only ones libcosim exposes unobserved


# -- the subsystem ---------------------------------------------------------------------------


def instances(n: int) -> list[tuple[str, str, dict[str, float]]]:
    """(instance name, kind, start values) of N muscles; muscle m has phase 2 pi m / 18."""
    out = []
    for m in range(n):
        out.append((f"motion_{m}", "motion", {"phase": 2.0 * math.pi * m / N_MAX}))
        out.append((f"drive_{m}", "drive", {}))
        out.append((f"muscle_{m}", "muscle", {}))
    return out


def wires(n: int) -> list[tuple[str, str, str, str]]:
    return [(f"{src}_{m}", out, f"{dst}_{m}", inp) for m in range(n) for src, out, dst, inp in WIRES]


def compared(n: int, which: tuple[int, ...] = tuple(range(len(COMPARED)))) -> list[tuple[str, str]]:
    return [(f"{kind}_{m}", var) for m in range(n) for j, (kind, var) in enumerate(COMPARED) if j in which]


def exchanged_of(values: np.ndarray, n: int) -> np.ndarray:
    """The EXCHANGED entries of a final-values vector over all COMPARED outputs."""
    return values.reshape(n, len(COMPARED))[:, list(EXCHANGED)].reshape(-1)


def steps_of(h: float) -> int:
    return round(STOP / h)


# -- cosim's engine --------------------------------------------------------------------------


class _Stopwatch:
    """Observer: clock after step 1 and after the last step; final values of ``probes``."""

    def __init__(self, probes: list[tuple[str, str]], profile: cProfile.Profile | None = None) -> None:
        self._probes = probes
        self._profile = profile
        self.t_first = self.t_last = self.cpu_first = self.cpu_last = 0.0
        self.final: np.ndarray | None = None

    def simulation_started(self, run) -> None:
        self._last = run.step_count
        by_name = {c.name: c for c in run.system.components}
        self._reads = [(by_name[c], by_name[c].resolve([v]), np.zeros(1)) for c, v in self._probes]

    def step_completed(self, step: int, time_: float) -> None:
        if step == 1:
            if self._profile is not None:
                self._profile.enable()
            self.cpu_first = time.thread_time()
            self.t_first = time.perf_counter()
        if step == self._last:
            self.t_last = time.perf_counter()
            self.cpu_last = time.thread_time()
            if self._profile is not None:
                self._profile.disable()
            for component, handle, out in self._reads:
                component.get(handle, out)
            self.final = np.array([out[0] for _, _, out in self._reads])

    def simulation_finished(self, time_: float) -> None:
        pass

    def simulation_aborted(self, time_: float, reason: str) -> None:
        pass


class _RawFmu(FmuComponent):
    """FmuComponent whose get/set/do_step call the FMU's C functions through ctypes pointers
    cached at setup (no FMPy wrapper, no version branch, one status comparison). Used only to
    measure what FMPy's wrappers and fmu.py's per-call code cost; data flow is unchanged."""

    def setup(self, start_time: float, stop_time: float) -> None:
        super().setup(start_time, stop_time)
        instance, dll, name = self._instance, self._fmu.dll, self.name
        get_real, set_real, do_step = dll.fmi2GetReal, dll.fmi2SetReal, dll.fmi2DoStep

        def get(handle, out):
            if handle.count:
                if get_real(instance, handle.references, handle.count, handle.pointer) > 1:
                    raise RuntimeError(f"{name}: fmi2GetReal failed")
                out[:] = handle.buffer

        def set_(handle, values):
            if handle.count:
                handle.buffer[:] = values
                if set_real(instance, handle.references, handle.count, handle.pointer) > 1:
                    raise RuntimeError(f"{name}: fmi2SetReal failed")

        def step(time_, step_size):
            if do_step(instance, time_, step_size, 1) > 1:
                raise RuntimeError(f"{name}: fmi2DoStep failed")

        self.get, self.set, self.do_step = get, set_, step  # instance attributes shadow the methods


def engine_system(fmus: Path, n: int, component_class=FmuComponent) -> System:
    components = [component_class(fmus / f"{MODELS[kind]}.fmu", name, start_values=start)
                  for name, kind, start in instances(n)]
    connections = [Connection(f"{s}.{o}", f"{d}.{i}") for s, o, d, i in wires(n)]
    return System(components, connections)


PATHS = {"native, parallel": Jacobi(), "native, one thread": Jacobi(one_thread=True),
         "Python path": Jacobi(native=False)}
"""The engine's ways of stepping FMUs (Jacobi order 0): the native group with its worker
thread, the native group on the stepping thread only, and a Python call per FMI call."""


def run_engine(fmus: Path, n: int, h: float, component_class=FmuComponent,
               profile: cProfile.Profile | None = None, steps: int | None = None,
               algorithm: Jacobi = PATHS["native, parallel"]) -> dict:
    steps = steps or steps_of(h)
    t0 = time.perf_counter()
    system = engine_system(fmus, n, component_class)
    watch = _Stopwatch(compared(n), profile)
    execution = Execution(system, algorithm, step_size=h, start_time=0.0, stop_time=steps * h,
                          observers=[watch])
    gc.collect()
    execution.run()
    timed = watch.t_last - watch.t_first
    cpu = watch.cpu_last - watch.cpu_first
    return {"setup": watch.t_first - t0, "timed": timed, "per_step": timed / (steps - 1),
            "cpu": cpu, "cpu_step": cpu / (steps - 1), "final": watch.final, "steps": steps}


# -- libcosim --------------------------------------------------------------------------------


def run_libcosim(fmus: Path, n: int, h: float, observe: bool = False) -> dict:
    """Without ``observe`` no observer runs during the steps and ``final`` holds the EXCHANGED
    outputs only (a last-value observer added afterwards sees only variables libcosim already
    reads for the connections); with it a last-value observer, which reads every variable of
    every slave after each step, is attached from the start and ``final`` holds all COMPARED."""
    steps = steps_of(h)
    step_ns = round(h * 1e9)
    t0 = time.perf_counter()
    execution = CosimExecution.from_step_size(step_ns)
    index, refs = {}, {}
    for name, kind, start in instances(n):
        slave = CosimLocalSlave(fmu_path=str(fmus / f"{MODELS[kind]}.fmu"), instance_name=name)
        index[name] = execution.add_local_slave(slave)
        if index[name] < 0:
            raise RuntimeError(f"libcosim: cannot add {name}")
        if kind not in refs:
            refs[kind] = {v.name.decode(): v.reference for v in execution.slave_variables(index[name])}
        refs[name] = refs[kind]
        for variable, value in start.items():
            if not execution.real_initial_value(index[name], refs[name][variable], value):
                raise RuntimeError(f"libcosim: cannot set {name}.{variable}")
    for src, out, dst, inp in wires(n):
        if execution.connect_real_variables(index[src], refs[src][out], index[dst], refs[dst][inp]) != 0:
            raise RuntimeError(f"libcosim: cannot connect {src}.{out} -> {dst}.{inp}")
    observer = CosimObserver.create_last_value()
    if observe:
        execution.add_observer(observer)
    gc.collect()
    if not execution.step(1):  # initialises, then steps once
        raise RuntimeError("libcosim: first step failed")
    t1, cpu1 = time.perf_counter(), time.process_time()
    if not execution.step(steps - 1):
        raise RuntimeError("libcosim: step failed")
    t2, cpu2 = time.perf_counter(), time.process_time()
    reached = execution.status().current_time
    if reached != steps * step_ns:
        raise RuntimeError(f"libcosim stopped at {reached} ns, not {steps * step_ns} ns")
    threads = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else -1
    if not observe:
        execution.add_observer(observer)
    probes = compared(n) if observe else compared(n, EXCHANGED)
    final = np.array([observer.last_real_values(index[c], [refs[c][v]])[0] for c, v in probes])
    del execution
    return {"setup": t1 - t0, "timed": t2 - t1, "per_step": (t2 - t1) / (steps - 1), "final": final,
            "steps": steps, "threads": threads, "cpu": cpu2 - cpu1, "cpu_step": (cpu2 - cpu1) / (steps - 1)}


# -- a minimal Python master over the same FMUs (the floor for a Python engine) -------------


def run_lean(fmus: Path, n: int, h: float, instrument: bool = False) -> dict:
    """Jacobi, order 0, exactly the engine's exchange (so the same trajectory), written the
    way the hot loop could be: one np.take for all inputs, per FMU one fmi2SetReal for all its
    inputs and one fmi2GetReal straight into the signal array, cached ctypes pointers.
    With ``instrument`` the time inside doStep and inside get/set (C + ctypes) is summed."""
    steps = steps_of(h)
    system = engine_system(fmus, n)
    comps = list(system.components)
    position = {c.name: p for p, c in enumerate(comps)}
    outputs: list[list[str]] = [[] for _ in comps]
    for s, o, _, _ in wires(n):
        if o not in outputs[position[s]]:
            outputs[position[s]].append(o)
    column, offset = {}, 0
    for p, names in enumerate(outputs):
        for name in names:
            column[(p, name)] = offset
            offset += 1
    signals = np.zeros(offset)
    inputs_of: list[list[tuple[str, int]]] = [[] for _ in comps]
    for s, o, d, i in wires(n):
        inputs_of[position[d]].append((i, column[(position[s], o)]))
    sources = np.array([col for ins in inputs_of for _, col in ins], dtype=np.intp)
    held = np.zeros(len(sources))
    for c in comps:
        c.setup(0.0, steps * h)
    plan, first_out, first_in = [], 0, 0
    for p, c in enumerate(comps):
        dll = c._fmu.dll
        n_in, n_out = len(inputs_of[p]), len(outputs[p])
        in_handle = c.resolve([i for i, _ in inputs_of[p]])
        out_handle = c.resolve(outputs[p])
        plan.append((c._instance, dll.fmi2DoStep, dll.fmi2SetReal, dll.fmi2GetReal,
                     in_handle.references, n_in, held[first_in:].ctypes.data_as(POINTER(c_double)),
                     out_handle.references, n_out, signals[first_out:].ctypes.data_as(POINTER(c_double))))
        first_in += n_in
        first_out += n_out
    setters = [(inst, sr, ir, ni, ip) for inst, _, sr, _, ir, ni, ip, _, _, _ in plan if ni]
    steppers = [(inst, ds) for inst, ds, *_ in plan]
    getters = [(inst, gr, orf, no, op) for inst, _, _, gr, _, _, _, orf, no, op in plan if no]
    # initialisation exactly as cosim's Coupling.initialize: outputs, then set/get in order until settled
    for inst, gr, orf, no, op in getters:
        gr(inst, orf, no, op)
    by_position = {id(x[0]): x for x in plan}
    for _ in range(50):
        before = signals.copy()
        for inst, _, sr, gr, ir, ni, ip, orf, no, op in (by_position[id(c._instance)] for c in comps):
            if ni:
                np.take(signals, sources, out=held)
                sr(inst, ir, ni, ip)
            if no:
                gr(inst, orf, no, op)
        if np.array_equal(before, signals):
            break
    for c in comps:
        c.exit_initialization()
    take, perf = np.take, time.thread_time
    in_c = out_c = step_c = 0.0
    t_first = cpu_first = 0.0
    for k in range(steps):
        t = k * h
        if k == 1:
            t_first, cpu_first = time.perf_counter(), perf()
        if instrument:
            take(signals, sources, out=held)
            b = perf()
            for inst, sr, ir, ni, ip in setters:
                if sr(inst, ir, ni, ip) > 1:
                    raise RuntimeError("fmi2SetReal failed")
            c_ = perf()
            for inst, ds in steppers:
                if ds(inst, t, h, 1) > 1:
                    raise RuntimeError("fmi2DoStep failed")
            d = perf()
            for inst, gr, orf, no, op in getters:
                if gr(inst, orf, no, op) > 1:
                    raise RuntimeError("fmi2GetReal failed")
            e = perf()
            if k:
                in_c += c_ - b
                step_c += d - c_
                out_c += e - d
        else:
            take(signals, sources, out=held)
            for inst, sr, ir, ni, ip in setters:
                if sr(inst, ir, ni, ip) > 1:
                    raise RuntimeError("fmi2SetReal failed")
            for inst, ds in steppers:
                if ds(inst, t, h, 1) > 1:
                    raise RuntimeError("fmi2DoStep failed")
            for inst, gr, orf, no, op in getters:
                if gr(inst, orf, no, op) > 1:
                    raise RuntimeError("fmi2GetReal failed")
    t_last, cpu_last = time.perf_counter(), perf()
    final = np.array([0.0] * len(compared(n)))
    for j, (name, var) in enumerate(compared(n)):
        out = np.zeros(1)
        comps[position[name]].get(comps[position[name]].resolve([var]), out)
        final[j] = out[0]
    for c in comps:
        c.terminate()
    timed = t_last - t_first
    cpu = cpu_last - cpu_first
    return {"timed": timed, "per_step": timed / (steps - 1), "final": final, "steps": steps,
            "cpu": cpu, "cpu_step": cpu / (steps - 1),
            "set_c": in_c / (steps - 1), "dostep_c": step_c / (steps - 1), "get_c": out_c / (steps - 1),
            "calls": (len(setters), len(steppers), len(getters))}


# -- measurement helpers ----------------------------------------------------------------------


def best(runs: int, fn, *args, **kwargs) -> dict:
    results = [fn(*args, **kwargs) for _ in range(runs)]
    return min(results, key=lambda r: r["timed"])


def max_difference(a: np.ndarray, b: np.ndarray, n: int,
                   which: tuple[int, ...] = tuple(range(len(COMPARED)))) -> tuple[float, float, str]:
    """Largest |a - b|, the largest |a - b| / max(|a|, 1e-3), and the name of that output."""
    diff = np.abs(a - b)
    rel = diff / np.maximum(np.abs(a), 1e-3)
    j = int(np.argmax(rel))
    name = ".".join(compared(n, which)[j])
    return float(diff.max()), float(rel[j]), name


def observer_call_cost(steps: int) -> float:
    watch = _Stopwatch([])
    watch._last = steps + 10
    t0 = time.perf_counter()
    for k in range(2, steps + 2):
        watch.step_completed(k, 0.0)
    return (time.perf_counter() - t0) / steps


def us(seconds: float) -> str:
    return f"{seconds * 1e6:9.1f}"


# -- sections ---------------------------------------------------------------------------------


def build(out: Path) -> None:
    t0 = time.perf_counter()
    results = build_all(ROOT / "modelica", out, fmi_version=2, force=True, only=["MotorDrive", "Muscle"])
    build_fmu(MOTION_MODEL, out, fmi_version=2)
    names = ", ".join([r.model for r in results] + [MOTION_MODEL.stem])
    print(f"1. Build (FMI 2, fresh folder): {names} in {time.perf_counter() - t0:.2f} s")


def headline(fmus: Path, repeat: int) -> None:
    n, h = N_MAX, H_MAIN
    steps = steps_of(h)
    engines = {label: best(repeat, run_engine, fmus, n, h, algorithm=algorithm)
               for label, algorithm in PATHS.items()}
    engine = engines["native, parallel"]
    lib = best(repeat, run_libcosim, fmus, n, h)
    observed = run_libcosim(fmus, n, h, observe=True)
    d_ex = max_difference(exchanged_of(engine["final"], n), lib["final"], n, EXCHANGED)
    d_all = max_difference(engine["final"], observed["final"], n)
    print(f"\n2. N = {n} muscles ({3 * n} FMUs, {len(wires(n))} connections), h = {h * 1e3:g} ms, "
          f"{steps} steps ({STOP:g} s), Jacobi order 0, best of {repeat}")
    print(f"   timed: steps 2..{steps} ({steps - 1} steps); setup = instantiate + initialise + step 1, "
          f"not in the ratio")
    print(f"   {'master':<27} {'setup [s]':>9} {'timed [s]':>9} {'cpu/wall':>8} {'[us/step]':>10} "
          f"{'[us/doStep]':>11}")
    rows = (*((f"engine, {label}", r, None) for label, r in engines.items()),
            ("libcosim (no observer)", lib, lib["cpu"]),
            ("libcosim + last-value obs.", observed, observed["cpu"]))
    for label, r, cpu in rows:
        ratio = f"{cpu / r['timed']:8.2f}" if cpu is not None else f"{'-':>8}"
        print(f"   {label:<27} {r['setup']:9.3f} {r['timed']:9.3f} {ratio} {us(r['per_step']):>10} "
              f"{us(r['per_step'] / (3 * n)):>11}")
    print("   RATIO engine / libcosim (timed part, both without recording; target <= 1.0): "
          + ", ".join(f"{label} {r['timed'] / lib['timed']:.2f}" for label, r in engines.items()))
    for label, r in engines.items():
        if not np.array_equal(r["final"], engine["final"]):
            raise RuntimeError(f"engine, {label}: final values differ from the native parallel run")
    print("   final values: the three engine paths agree bit for bit")
    print(f"   final values, engine vs libcosim: exchanged outputs (x, v of every drive, f_motor of every "
          f"muscle): max |diff| = {d_ex[0]:.3g}, max relative {d_ex[1]:.3g} ({d_ex[2]})")
    print(f"   all {len(engine['final'])} outputs (x, v, i, V, f, f_motor, stretch of every muscle; vs the "
          f"observed libcosim run): max |diff| = {d_all[0]:.3g}, max relative {d_all[1]:.3g} ({d_all[2]})")
    print(f"   libcosim: {lib['threads']} threads in the process (its fixed-step algorithm steps the "
          f"slaves on a worker pool), os.cpu_count() = {os.cpu_count()}; the engine, native parallel: "
          f"the stepping thread and one worker")
    print(f"   engine stopwatch observer: {observer_call_cost(steps) * 1e9:.0f} ns per step (included); "
          f"load average at start {os.getloadavg()[0]:.1f} (shared machine: figures are best-of)")


def scaling(fmus: Path, repeat: int) -> None:
    print(f"\n3a. Cost against the number of muscles, h = {H_MAIN * 1e3:g} ms, {steps_of(H_MAIN)} steps, "
          f"best of {repeat}; wall times; ratio = engine / libcosim wall, (cpu) = the same on CPU time")
    header = (f"   {'N':>3} {'FMUs':>5} | {'engine [s]':>10} {'[us/step]':>10} {'[us/doStep]':>11} | "
              f"{'libcosim [s]':>12} {'[us/step]':>10} {'[us/doStep]':>11} | {'ratio':>5} {'(cpu)':>5}")
    print(header)
    for n in MUSCLE_COUNTS:
        e = best(repeat, run_engine, fmus, n, H_MAIN)
        c = best(repeat, run_libcosim, fmus, n, H_MAIN)
        print(f"   {n:>3} {3 * n:>5} | {e['timed']:10.3f} {us(e['per_step']):>10} {us(e['per_step'] / (3 * n)):>11} | "
              f"{c['timed']:12.3f} {us(c['per_step']):>10} {us(c['per_step'] / (3 * n)):>11} | "
              f"{e['timed'] / c['timed']:5.2f} {e['cpu'] / c['cpu']:5.2f}")
    n = N_FOR_STEP_SCAN
    print(f"\n3b. Cost against 1/h, N = {n} ({3 * n} FMUs), {STOP:g} s, best of {repeat}")
    print(header.replace(f"{'N':>3} {'FMUs':>5}", f"{'h[ms]':>5} {'steps':>5}"))
    for h in STEP_SIZES:
        e = best(repeat, run_engine, fmus, n, h)
        c = best(repeat, run_libcosim, fmus, n, h)
        print(f"   {h * 1e3:5.1f} {steps_of(h):>5} | {e['timed']:10.3f} {us(e['per_step']):>10} "
              f"{us(e['per_step'] / (3 * n)):>11} | {c['timed']:12.3f} {us(c['per_step']):>10} "
              f"{us(c['per_step'] / (3 * n)):>11} | {e['timed'] / c['timed']:5.2f} {e['cpu'] / c['cpu']:5.2f}")


def per_call_costs(fmus: Path) -> dict[str, dict[str, float]]:
    """ns per call of get / set / do_step through the engine's FmuComponent, through FMPy's
    FMU2Slave.fmi2* methods and through the raw ctypes pointer, on live instances with the
    handles the Coupling uses (connected outputs, all inputs); min of 5 tight loops."""
    system = engine_system(fmus, 1)
    comps = {c.name.split("_")[0]: c for c in system.components}
    outs = {k: [o for s_, o, _, _ in WIRES if s_ == k] for k in MODELS}
    ins = {k: [i for _, _, d, i in WIRES if d == k] for k in MODELS}
    for c in comps.values():
        c.setup(0.0, 10.0)
    for c in comps.values():
        c.exit_initialization()
    reps, rounds, perf = 4000, 9, time.perf_counter
    costs = {}

    def timed(fn, *args) -> float:
        best_ = math.inf
        for _ in range(rounds):
            t0 = perf()
            for _ in range(reps):
                fn(*args)
            best_ = min(best_, perf() - t0)
        return best_ / reps * 1e9

    for kind, c in comps.items():
        fmu, inst = c._fmu, c._instance
        for what, names in (("get", outs[kind]), ("set", ins[kind])):
            if not names:
                continue
            handle = c.resolve(list(dict.fromkeys(names)))
            values = np.zeros(handle.count)
            c.get(handle, values)  # for set: the current input values, so nothing changes
            raw = fmu.dll.fmi2GetReal if what == "get" else fmu.dll.fmi2SetReal
            wrapped = fmu.fmi2GetReal if what == "get" else fmu.fmi2SetReal
            engine_fn = c.get if what == "get" else c.set
            costs[f"{kind}.{what}"] = {
                "engine": timed(engine_fn, handle, values),
                "fmpy": timed(wrapped, inst, handle.references, handle.count, handle.pointer),
                "raw": timed(raw, inst, handle.references, handle.count, handle.pointer),
            }
    # do_step overhead on the cheapest FMU (PrescribedMotion: a linear clock state, the same work
    # every step), engine / FMPy / raw calls alternating in batches
    c = comps["motion"]
    fmu, inst, raw_step = c._fmu, c._instance, c._fmu.dll.fmi2DoStep
    h, k = H_MAIN, [0]
    batch = {"engine": math.inf, "fmpy": math.inf, "raw": math.inf}
    callers = {
        "engine": lambda t: c.do_step(t, h),
        "fmpy": lambda t: fmu.fmi2DoStep(inst, t, h, 1),
        "raw": lambda t: raw_step(inst, t, h, 1),
    }
    for _ in range(2 * rounds):
        for label, call in callers.items():
            t0 = perf()
            for _ in range(1000):
                call(k[0] * h)
                k[0] += 1
            batch[label] = min(batch[label], perf() - t0)
    lam = timed(lambda t: None, 0.0)  # the lambda frame around the calls above
    costs["motion.do_step"] = {label: v / 1000 * 1e9 - lam for label, v in batch.items()}
    for c in comps.values():
        c.terminate()
    return costs


def breakdown(fmus: Path, repeat: int) -> None:
    n, h = N_FOR_BREAKDOWN, H_MAIN
    python_path = {"algorithm": PATHS["Python path"]}
    variants = {"engine": (run_engine, python_path),
                "raw": (run_engine, {"component_class": _RawFmu, **python_path}),
                "lean": (run_lean, {"instrument": True}), "libcosim": (run_libcosim, {})}
    runs: dict[str, list[dict]] = {k: [] for k in variants}
    for _ in range(repeat):  # interleaved, so a busy spell of the machine hits every variant
        for key, (fn, kwargs) in variants.items():
            runs[key].append(fn(fmus, n, h, **kwargs))
    r = {key: min(v, key=lambda x: x["cpu"]) for key, v in runs.items()}
    clock = _clock_cost()
    lean_t = r["lean"]
    n_set, n_step, n_get = lean_t["calls"]
    dostep = lean_t["dostep_c"] - clock
    getset = lean_t["set_c"] + lean_t["get_c"] - 2 * clock
    costs = per_call_costs(fmus)
    per_muscle = {layer: 0.0 for layer in ("fmpy_layer", "engine_layer")}
    for key, c in costs.items():
        per_muscle["fmpy_layer"] += c["fmpy"] - c["raw"]
        per_muscle["engine_layer"] += c["engine"] - c["fmpy"]
    per_muscle["fmpy_layer"] += 2 * (costs["motion.do_step"]["fmpy"] - costs["motion.do_step"]["raw"])
    per_muscle["engine_layer"] += 2 * (costs["motion.do_step"]["engine"] - costs["motion.do_step"]["fmpy"])
    fmpy_layer = n * per_muscle["fmpy_layer"] * 1e-9
    engine_layer = n * per_muscle["engine_layer"] * 1e-9
    total = r["engine"]["cpu_step"]
    master = total - dostep - getset - fmpy_layer - engine_layer
    lean_step = lean_t["cpu_step"] - 5 * clock  # five clock reads per instrumented step
    floor = lean_step - dostep - getset  # same run: np.take + the Python loop
    spread = [x["cpu_step"] for x in runs["engine"]]
    print(f"\n4. Where the engine's time goes, N = {n} ({3 * n} FMUs), h = {h * 1e3:g} ms, "
          f"{steps_of(h)} steps: CPU time of the stepping thread per communication step "
          f"(thread_time, robust to the machine's load; best of {repeat}, interleaved)")
    print(f"   FMI calls per step (engine and minimal master alike): {n_step} fmi2DoStep, "
          f"{n_set} fmi2SetReal, {n_get} fmi2GetReal")
    print(f"   {'part':<70} {'[us/step]':>9} {'share':>6}")
    rows = [
        ("FMU doStep inside C (timed around the raw ctypes calls)", dostep),
        ("get/set: C body + raw ctypes call (one each per FMU per step)", getset),
        ("FMPy Python wrappers (FMU2Slave.fmi2* -> _FMU._call), per-call bench", fmpy_layer),
        ("fmu.py per-call code (version branch, try, buffer copy), per-call bench", engine_layer),
        ("Python master: algorithm.py/execution.py exchange + bookkeeping (rest)", master),
    ]
    for label, value in rows:
        print(f"   {label:<70} {us(value):>9} {value / total:6.1%}")
    print(f"   {'engine total':<70} {us(total):>9} {1:6.0%}")
    print(f"   run-to-run spread of the engine's CPU per step: {us(min(spread)).strip()} .. "
          f"{us(max(spread)).strip()} us (so parts below ~{us(max(spread) - min(spread)).strip()} us are noise)")
    print(f"   minimal Python master (same FMUs, same calls, one np.take per step), Python part "
          f"(np.take + loop, same run as its C figures): {us(floor).strip()} us/step")
    print("   per call [ns]      engine    FMPy     raw   (engine = FmuComponent, FMPy = FMU2Slave.fmi2*, raw = ctypes)")
    for key, c in costs.items():
        print(f"   {key:<16} {c['engine']:8.0f} {c['fmpy']:7.0f} {c['raw']:7.0f}")
    print(f"   CPU per step [us]: engine {us(total).strip()}, raw-pointer engine "
          f"{us(r['raw']['cpu_step']).strip()}, minimal Python master {us(lean_step).strip()}, "
          f"libcosim (all its threads) {us(r['libcosim']['cpu_step']).strip()}")
    print(f"   wall per step [us]: engine {us(r['engine']['per_step']).strip()}, raw-pointer engine "
          f"{us(r['raw']['per_step']).strip()}, minimal (instrumented) {us(r['lean']['per_step']).strip()}, "
          f"libcosim {us(r['libcosim']['per_step']).strip()}")
    d_raw = max_difference(r["engine"]["final"], r["raw"]["final"], n)
    d_lean = max_difference(r["engine"]["final"], r["lean"]["final"], n)
    print(f"   same trajectory: max |engine - raw-pointer engine| = {d_raw[0]:.3g}, "
          f"max |engine - minimal master| = {d_lean[0]:.3g}")
    profile_engine(fmus, n, h)


def _clock_cost() -> float:
    """CPU time one thread_time() read adds to an interval (the instrumented loop pays one per part)."""
    clock = time.thread_time
    best_ = math.inf
    for _ in range(5):
        t0 = clock()
        for _ in range(2000):
            clock()
        best_ = min(best_, (clock() - t0) / 2001)
    return best_


def profile_engine(fmus: Path, n: int, h: float) -> None:
    profile = cProfile.Profile()
    r = run_engine(fmus, n, h, profile=profile, steps=PROFILE_STEPS, algorithm=PATHS["Python path"])
    stats = pstats.Stats(profile)
    stats.calc_callees()
    steps = r["steps"]
    steps -= 1  # profiled: steps 2..n, as timed
    print(f"\n   cProfile of the engine's stepping loop (N = {n}, {steps} steps; the profiler inflates "
          f"Python-heavy parts): per step, top functions by own time")
    print(f"   {'own [us/step]':>13} {'cum [us/step]':>13} {'calls/step':>10}  function")
    entries = []
    for (file, line, func), (cc, nc, tt, ct, callers) in stats.stats.items():
        entries.append((tt, ct, nc, file, line, func))
    entries.sort(reverse=True)
    for tt, ct, nc, file, line, func in entries[:16]:
        where = _short(file, line, func)
        print(f"   {tt / steps * 1e6:13.1f} {ct / steps * 1e6:13.1f} {nc / steps:10.1f}  {where}")
    groups = {"FMPy _call (C doStep/get/set + ctypes + status check)": 0.0, "FMPy fmi2* methods": 0.0,
              "cosim/engine/fmu.py": 0.0, "cosim/engine/algorithm.py": 0.0,
              "cosim/engine/execution.py + events.py": 0.0, "numpy calls": 0.0}
    for tt, ct, nc, file, line, func in entries:
        if file.endswith("fmi1.py") and func == "_call":
            groups["FMPy _call (C doStep/get/set + ctypes + status check)"] += tt
        elif file.endswith("fmpy/fmi2.py"):
            groups["FMPy fmi2* methods"] += tt
        elif file.endswith("engine/fmu.py"):
            groups["cosim/engine/fmu.py"] += tt
        elif file.endswith("engine/algorithm.py"):
            groups["cosim/engine/algorithm.py"] += tt
        elif file.endswith(("engine/execution.py", "engine/events.py")):
            groups["cosim/engine/execution.py + events.py"] += tt
        elif "numpy" in func or "take" in func or "copyto" in func:
            groups["numpy calls"] += tt
    print("   own time by layer [us/step]: " + "; ".join(f"{k} {v / steps * 1e6:.1f}" for k, v in groups.items()))


def _short(file: str, line: int, func: str) -> str:
    if file == "~":
        return func
    path = Path(file)
    for base in (ROOT, Path(np.__file__).parents[1]):
        try:
            return f"{path.relative_to(base)}:{line}({func})"
        except ValueError:
            continue
    return f"{path.name}:{line}({func})"


# -- master overhead with a Python component in the loop --------------------------------------


class Motion(PythonComponent):
    """PrescribedMotion of N muscles in one Python component (numpy), as the leg stands in the
    walking scenario: x_ref_m, v_ref_m, x_joint_m, v_joint_m at the step's end."""

    KINDS = ("x_ref", "v_ref", "x_joint", "v_joint")

    def __init__(self, n: int) -> None:
        super().__init__("motion", variables=tuple(
            Variable(f"{kind}_{m}", Causality.OUTPUT) for m in range(n) for kind in self.KINDS))
        self._phase = 2.0 * math.pi * np.arange(n) / N_MAX
        self._outputs = self.values.reshape(n, len(self.KINDS))

    def setup(self, start_time: float, stop_time: float) -> None:
        super().setup(start_time, stop_time)
        self.step(start_time, 0.0)

    def step(self, time_: float, step_size: float) -> None:
        w, amp, f_mean, f_amp, lag, k = 2.0 * math.pi, 0.03, 250.0, 100.0, 2.0, 3000.0
        angle = w * (time_ + step_size) + self._phase
        out = self._outputs
        out[:, 2] = amp * np.sin(angle) - f_mean / k
        out[:, 3] = w * amp * np.cos(angle)
        out[:, 0] = out[:, 2] + (f_mean + f_amp * np.sin(angle + lag)) / k
        out[:, 1] = out[:, 3] + w * f_amp * np.cos(angle + lag) / k


def run_mixed(fmus: Path, n: int, algorithm: Jacobi, spin_us: float = group.SPIN_US,
              clocked: bool = False) -> dict:
    """The walking mix: N MotorDrive + N Muscle FMUs and one Python component (Motion) at
    1 ms. With ``clocked`` the time inside the native group's ``finish`` (in a one-thread
    group: every FMU's set, doStep and get) and in the Python component's do_step is summed."""
    components = [Motion(n)] + [FmuComponent(fmus / f"{MODELS[kind]}.fmu", f"{kind}_{m}")
                                for m in range(n) for kind in ("drive", "muscle")]
    connections = [Connection(f"motion.{o}_{m}" if s_ == "motion" else f"{s_}_{m}.{o}",
                              f"{d}_{m}.{i}") for m in range(n) for s_, o, d, i in WIRES]
    system = System(components, connections)
    spent = {"fmu": 0.0, "python": 0.0}

    def clock(kind, inner):
        def timed(*args):
            t0 = time.perf_counter()
            result = inner(*args)
            spent[kind] += time.perf_counter() - t0
            return result
        return timed

    finish = Group.finish
    if clocked:
        Group.finish = clock("fmu", finish)
        components[0].do_step = clock("python", components[0].do_step)
    saved_spin, group.SPIN_US = group.SPIN_US, spin_us
    watch = _Stopwatch([])
    steps = steps_of(H_MAIN)
    try:
        gc.collect()
        Execution(system, algorithm, H_MAIN, 0.0, STOP, observers=[watch]).run()
    finally:
        Group.finish, group.SPIN_US = finish, saved_spin
    per_step = (watch.t_last - watch.t_first) / (steps - 1)
    return {"timed": watch.t_last - watch.t_first, "per_step": per_step,
            "fmu": spent["fmu"] / steps, "python": spent["python"] / steps}


def overhead(fmus: Path, repeat: int) -> None:
    n, orders = N_MAX, (0, 1)
    print(f"\n5. Master overhead per communication step: {2 * n} FMUs of the project's models "
          f"({n} MotorDrive + {n} Muscle) and one Python component (PrescribedMotion of {n} muscles "
          f"in numpy), Jacobi with extrapolation order 0 and 1 (the FMUs take the first input "
          f"derivatives), h = {H_MAIN * 1e3:g} ms, {steps_of(H_MAIN)} steps, best of {repeat}")
    variants = {}
    for order in orders:
        def of(algorithm: Jacobi) -> Jacobi:
            return replace(algorithm, extrapolation_order=order)
        variants[order, "clocked"] = (of(PATHS["native, one thread"]), group.SPIN_US, True)
        variants.update({(order, label): (of(algorithm), group.SPIN_US, False)
                         for label, algorithm in PATHS.items()})
        variants[order, "condvar"] = (of(PATHS["native, parallel"]), 0.0, False)
    runs: dict[tuple, list[dict]] = {key: [] for key in variants}
    for _ in range(repeat):  # interleaved, so a busy spell of the machine hits every variant
        for key, (algorithm, spin, clocked) in variants.items():
            runs[key].append(run_mixed(fmus, n, algorithm, spin, clocked))
    r = {key: min(v, key=lambda x: x["timed"]) for key, v in runs.items()}
    work = {order: r[order, "clocked"]["fmu"] + r[order, "clocked"]["python"] for order in orders}
    for order in orders:
        print(f"   order {order}: FMU work (set + doStep + get in C, timed around the one-thread "
              f"group): {us(r[order, 'clocked']['fmu']).strip()} us/step; Python component: "
              f"{us(r[order, 'clocked']['python']).strip()} us/step")
    print(f"   {'':<44} {'order 0':>20}  {'order 1':>20}")
    print(f"   {'path':<44} " + "  ".join(f"{'[us/step]':>9} {'overhead':>10}" for _ in orders))
    rows = (("Python path", "Python path"), ("native, one thread", "native, one thread"),
            ("native, one thread, clocked (same run)", "clocked"))
    for label, key in rows:
        print(f"   {label:<44} " + "  ".join(
            f"{us(r[order, key]['per_step'])} {us(r[order, key]['per_step'] - work[order])[-10:]}"
            for order in orders))
    for label, key in ((f"native, parallel (spin {group.SPIN_US:g} us, then sleep)", "native, parallel"),
                       ("native, parallel (condition variable only)", "condvar")):
        print(f"   {label:<44} " + "  ".join(
            f"{us(r[order, key]['per_step'])} {us(r[order, 'native, one thread']['per_step'] - r[order, key]['per_step'])[-10:]}"
            for order in orders) + "  (overlap gain vs one thread)")
    print("   (overhead = per step - FMU work - Python component, both from the clocked run of the "
          "same order; the parallel paths hide FMU work behind the Python component and split it "
          "over both cores)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=2,
                        help="runs per measurement, the best is kept (the breakdown uses one more)")
    parser.add_argument("--quick", action="store_true", help="one run per measurement")
    args = parser.parse_args()
    repeat = 1 if args.quick else args.repeat
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-engine-") as scratch:
        fmus = Path(scratch) / "fmus"
        build(fmus)
        headline(fmus, repeat)
        scaling(fmus, repeat)
        overhead(fmus, repeat)
        breakdown(fmus, repeat + 1)
    print(f"\nTotal benchmark time {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
