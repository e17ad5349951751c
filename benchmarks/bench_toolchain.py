"""Toolchain benchmark, run by hand (not a test):  python benchmarks/bench_toolchain.py [--steps N]

Prints
  1. the wall time to build every FMU of modelica/ from clean (fresh temporary folder, no
     cache), for FMI 2 and for FMI 3;
  2. the cost of one fmi2DoStep of each FMU at a 1 ms communication step, called from C (a small
     driver written and compiled with gcc at run time, which dlopens the FMU's .so) and from
     FMPy (FMU2Slave.doStep in a Python loop), and the ratio FMPy / C, on constant inputs;
  3. the same for MotorDrive and Muscle on the inputs one drive and one muscle see in the
     walking scenario (benchmarks/data/walking_inputs.csv, recorded by record_walking_inputs.py,
     2000 steps of 1 ms, with the scenario's start values);
  4. for MotorDrive and Muscle on the walking inputs, per solver.rtol (solver.atol = rtol, the
     absolute tolerance per unit of each state's nominal), with the inputs held over each step
     and interpolated to first order (du_k = (u_k - u_{k-1}) / h through
     fmi2SetRealInputDerivatives): the C cost of one doStep and the worst error of each output
     relative to its range, against the same inputs at rtol 1e-11 (the table the default
     tolerance is chosen from, README.md);
  5. with --every-component, the error of 4. for every one of the 18 drives and 18 muscles of
     the walk (their inputs recorded by record_walking_inputs.record, about 40 s), per rtol: the
     worst and median over the components and how many exceed 1e-4 of an output's range (one
     drive's inputs do not decide a default: its worst error over the walk is set at a few
     current transients and moves by 2-5x between neighbouring tolerances).
Both callers run the same trajectory (the same inputs set before every step, the same N steps
from t = 0), so the FMU does the same internal work in both; the difference is the calling
overhead. Only the doStep calls are timed (the input setting is not).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fmpy  # noqa: E402
import numpy as np  # noqa: E402
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from cosim.toolchain.builder import build_all  # noqa: E402
from record_walking_inputs import record  # noqa: E402

STEP = 1e-3
WALKING = ROOT / "benchmarks" / "data" / "walking_inputs.csv"
INPUTS = {  # constant inputs that keep each model moving
    "DCMotor": {"V": 1.0},
    "MotorDrive": {"x_ref": 1e-3, "f_load": 100.0},
    "Muscle": {"x_motor": 0.01, "v_motor": 0.05},
}

DRIVER_C = r"""
/* bench_driver: dlopens an FMI 2 Co-Simulation binary and times fmi2DoStep.
 * usage: bench_driver <so> <guid> <inputs> <step> <interpolate> [vr=value ...]; prints ns per doStep.
 * <inputs>: first line "n vr_1 .. vr_n", then one line of n values per step, set before it;
 * interpolate 1: their derivatives (u_k - u_{k-1}) / step are set too (0 at the first step). */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...)
{
    va_list args;
    (void)env;
    if (status < fmi2Warning) return;
    va_start(args, message);
    fprintf(stderr, "[%s %s] ", name, category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(so, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 2; }
#define CHECK(call) if ((call) > fmi2Warning) { fprintf(stderr, "failed: %s\n", #call); return 3; }

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv)
{
    void *so;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c;
    long k = 0;
    double h, t = 0.0, t0, spent = 0.0, u[64], u_prev[64], du[64];
    unsigned vrs[64];
    int i, n_in, interpolate, orders[64];
    FILE *inputs;
    if (argc < 6) { fprintf(stderr, "usage: %s so guid inputs step interpolate [vr=value ...]\n", argv[0]); return 1; }
    so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!so) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    inputs = fopen(argv[3], "r");
    if (!inputs || fscanf(inputs, "%d", &n_in) != 1 || n_in > 64) { fprintf(stderr, "bad %s\n", argv[3]); return 1; }
    for (i = 0; i < n_in; i++)
        if (fscanf(inputs, "%u", &vrs[i]) != 1) { fprintf(stderr, "bad %s\n", argv[3]); return 1; }
    h = atof(argv[4]);
    interpolate = atoi(argv[5]);
    for (i = 0; i < n_in; i++) orders[i] = 1;
    {
        LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2DoStep) LOAD(fmi2Terminate)
        LOAD(fmi2FreeInstance) LOAD(fmi2SetRealInputDerivatives)
        c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
        for (i = 6; i < argc; i++) {
            unsigned vr; double value;
            if (sscanf(argv[i], "%u=%lf", &vr, &value) != 2) { fprintf(stderr, "bad input %s\n", argv[i]); return 1; }
            CHECK(fmi2SetReal(c, &vr, 1, &value))
        }
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        CHECK(fmi2EnterInitializationMode(c))
        for (;; k++) {
            for (i = 0; i < n_in; i++)
                if (fscanf(inputs, "%lf", &u[i]) != 1) break;
            if (i < n_in) break;
            CHECK(fmi2SetReal(c, vrs, n_in, u))
            if (k == 0) CHECK(fmi2ExitInitializationMode(c))
            if (interpolate) {
                for (i = 0; i < n_in; i++) { du[i] = k > 0 ? (u[i] - u_prev[i]) / h : 0.0; u_prev[i] = u[i]; }
                CHECK(fmi2SetRealInputDerivatives(c, vrs, n_in, orders, du))
            }
            t0 = now();
            CHECK(fmi2DoStep(c, t, h, fmi2True))
            spent += now() - t0;
            t = (k + 1) * h;  /* the same time grid as the Python loop */
        }
        CHECK(fmi2Terminate(c))
        fmi2FreeInstance(c);
    }
    printf("%.1f\n", spent / k * 1e9);
    return 0;
}
"""


def build_times() -> dict[int, tuple[float, int]]:
    times = {}
    for version in (2, 3):
        with tempfile.TemporaryDirectory(prefix=f"bench-build-fmi{version}-") as out:
            start = time.perf_counter()
            results = build_all(ROOT / "modelica", Path(out), fmi_version=version, force=True)
            times[version] = (time.perf_counter() - start, len(results))
    return times


def compile_driver(work: Path) -> Path:
    source = work / "bench_driver.c"
    source.write_text(DRIVER_C)
    exe = work / "bench_driver"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(["gcc", "-std=c99", "-O2", "-I", str(headers), str(source), "-o", str(exe), "-ldl"],
                   check=True, capture_output=True, text=True)
    return exe


def walking_cases() -> list[tuple[str, dict[str, float], list[str], list[list[float]]]]:
    """(model, start values, input names, rows of inputs) per model of the walking recording."""
    starts: dict[str, dict[str, float]] = {}
    with open(WALKING) as f:
        lines = f.read().splitlines()
    while lines[0].startswith("#"):
        name, value = lines.pop(0)[1:].split("=")
        model, _, variable = name.strip().partition(".")
        starts.setdefault(model, {})[variable] = float(value)
    header, rows = lines[0].split(","), [[float(v) for v in line.split(",")] for line in lines[1:]]
    cases = []
    for model in starts:
        columns = [k for k, name in enumerate(header) if name.startswith(model + ".")]
        cases.append((model, starts[model], [header[k].partition(".")[2] for k in columns],
                      [[row[k] for k in columns] for row in rows]))
    return cases


def c_step_ns(exe: Path, so: Path, guid: str, refs: dict[str, int], start: dict[str, float], names: list[str],
              rows: list[list[float]], work: Path, interpolate: bool = False) -> float:
    inputs = work / "inputs.txt"
    inputs.write_text(" ".join(map(str, [len(names)] + [refs[k] for k in names])) + "\n"
                      + "\n".join(" ".join(repr(v) for v in row) for row in rows) + "\n")
    args = [str(exe), str(so), guid, str(inputs), repr(STEP), str(int(interpolate))] + [f"{refs[k]}={v!r}" for k, v in start.items()]
    result = subprocess.run(args, check=True, capture_output=True, text=True)
    return float(result.stdout.strip())


def open_slave(fmu: Path, unzipped: str, start: dict[str, float]):
    """(FMPy slave in initialisation mode with the start values set, value references by name)."""
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
    slave.instantiate()
    slave.setReal([refs[k] for k in start], list(start.values()))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    return slave, refs


def fmpy_step_ns(fmu: Path, unzipped: str, start: dict[str, float], names: list[str], rows: list[list[float]]) -> float:
    slave, refs = open_slave(fmu, unzipped, start)
    input_refs = [refs[k] for k in names]
    spent, t = 0.0, 0.0
    for k, row in enumerate(rows):
        slave.setReal(input_refs, row)
        if k == 0:
            slave.exitInitializationMode()
        before = time.perf_counter()
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        spent += time.perf_counter() - before
        t = (k + 1) * STEP
    slave.terminate()
    slave.freeInstance()
    return spent / len(rows) * 1e9


TOLERANCES = (1e-6, 1e-5, 1e-4, 1e-3)
REFERENCE_RTOL = 1e-11
WALKING_OUTPUTS = {"MotorDrive": ["x", "v", "i", "V", "w"], "Muscle": ["f", "f_motor", "stretch"]}


def fmpy_outputs(fmu: Path, unzipped: str, start: dict[str, float], names: list[str], rows: list[list[float]],
                 outputs: list[str], interpolate: bool) -> np.ndarray:
    """The outputs after every step of the walking replay (as the C driver steps it)."""
    slave, refs = open_slave(fmu, unzipped, start)
    input_refs, output_refs = [refs[k] for k in names], [refs[k] for k in outputs]
    recorded, previous = [], None
    for k, row in enumerate(rows):
        slave.setReal(input_refs, row)
        if k == 0:
            slave.exitInitializationMode()
        if interpolate:
            du = [0.0] * len(row) if previous is None else [(a - b) / STEP for a, b in zip(row, previous)]
            slave.setRealInputDerivatives(input_refs, [1] * len(row), du)
            previous = row
        slave.doStep(currentCommunicationPoint=k * STEP, communicationStepSize=STEP)
        recorded.append(slave.getReal(output_refs))
    slave.terminate()
    slave.freeInstance()
    return np.array(recorded)


def tolerance_table(exe: Path, work: Path, repeat: int) -> None:
    print(f"\nTolerance vs cost and error on the walking inputs (solver.atol = solver.rtol, per unit of nominal);"
          f"\nerror: worst |output - reference| / range of the reference over the replay, reference rtol {REFERENCE_RTOL:g}")
    print(f"  {'FMU':<11} {'inputs':<12} {'rtol':>7} {'C [us/step]':>12} {'worst err/range':>16}  per output")
    for model, start, names, rows in walking_cases():
        fmu = work / "fmus" / f"{model}.fmu"
        md = read_model_description(str(fmu))
        refs = {v.name: v.valueReference for v in md.modelVariables}
        unzipped = extract(str(fmu), unzipdir=str(work / model))
        so = Path(unzipped) / "binaries" / "linux64" / f"{model}.so"
        outputs = WALKING_OUTPUTS[model]
        for interpolate in (False, True):
            tight = {**start, "solver.rtol": REFERENCE_RTOL, "solver.atol": REFERENCE_RTOL}
            reference = fmpy_outputs(fmu, unzipped, tight, names, rows, outputs, interpolate)
            scale = np.ptp(reference, axis=0)
            for rtol in TOLERANCES:
                settings = {**start, "solver.rtol": rtol, "solver.atol": rtol}
                cost = min(c_step_ns(exe, so, md.guid, refs, settings, names, rows, work, interpolate) for _ in range(repeat))
                error = np.abs(fmpy_outputs(fmu, unzipped, settings, names, rows, outputs, interpolate) - reference).max(axis=0) / scale
                print(f"  {model:<11} {'interpolated' if interpolate else 'held':<12} {rtol:7.0e} {cost / 1e3:12.2f} "
                      f"{error.max():16.1e}  " + " ".join(f"{o}={e:.0e}" for o, e in zip(outputs, error)))


def component_table(work: Path) -> None:
    """5. (see the module docstring)."""
    recording = record()
    print("\nThe error of 4. over every drive and muscle of the walk (worst, median, components over 1e-4)")
    print(f"  {'FMU':<11} {'inputs':<12} {'rtol':>7} {'worst':>8} {'median':>8} {'> 1e-4':>7}  worst at")
    for model, prefix in (("MotorDrive", "drive_"), ("Muscle", "muscle_")):
        fmu = work / "fmus" / f"{model}.fmu"
        unzipped = extract(str(fmu), unzipdir=str(work / model))
        outputs = WALKING_OUTPUTS[model]
        for interpolate in (False, True):
            errors = {rtol: {} for rtol in TOLERANCES}
            for name, (start, names, rows) in recording.items():
                if not name.startswith(prefix):
                    continue
                tight = {**start, "solver.rtol": REFERENCE_RTOL, "solver.atol": REFERENCE_RTOL}
                reference = fmpy_outputs(fmu, unzipped, tight, names, rows, outputs, interpolate)
                for rtol in TOLERANCES:
                    settings = {**start, "solver.rtol": rtol, "solver.atol": rtol}
                    error = np.abs(fmpy_outputs(fmu, unzipped, settings, names, rows, outputs, interpolate) - reference)
                    errors[rtol][name] = (error.max(axis=0) / np.ptp(reference, axis=0)).max()
            for rtol, by_name in errors.items():
                worst = max(by_name, key=by_name.get)
                over = sum(e > 1e-4 for e in by_name.values())
                print(f"  {model:<11} {'interpolated' if interpolate else 'held':<12} {rtol:7.0e} {by_name[worst]:8.1e} "
                      f"{np.median(list(by_name.values())):8.1e} {over:3d}/{len(by_name):<3d}  {worst}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="doStep calls per constant-input measurement (default 2000 = 2 s)")
    parser.add_argument("--repeat", type=int, default=3, help="measurements per FMU and caller; the best is kept")
    parser.add_argument("--no-build-times", action="store_true", help="skip the build-from-clean timing")
    parser.add_argument("--tolerances-only", action="store_true", help="print only the tolerance table (4.)")
    parser.add_argument("--every-component", action="store_true",
                        help="also the tolerance errors over every drive and muscle of the walk (5., a few minutes)")
    args = parser.parse_args()

    if not args.no_build_times and not args.tolerances_only:
        print("Build from clean (fresh temporary folder, force=True)")
        for version, (seconds, count) in build_times().items():
            print(f"  FMI {version}: {count} FMUs in {seconds:6.2f} s")

    with tempfile.TemporaryDirectory(prefix="bench-step-") as scratch:
        work = Path(scratch)
        build_all(ROOT / "modelica", work / "fmus", fmi_version=2, force=True)
        exe = compile_driver(work)
        constant = [(model, {}, list(inputs), [list(inputs.values())] * args.steps) for model, inputs in INPUTS.items()]
        parts = () if args.tolerances_only else ((f"{args.steps} steps from t = 0, constant inputs", constant),
                                                 (f"walking inputs ({WALKING.relative_to(ROOT)})", walking_cases()))
        for title, cases in parts:
            print(f"\nOne fmi2DoStep at h = {STEP * 1e3:g} ms, {title}, best of {args.repeat}")
            print(f"  {'FMU':<11} {'C [us/step]':>12} {'FMPy [us/step]':>15} {'FMPy/C':>7}")
            for model, start, names, rows in cases:
                fmu = work / "fmus" / f"{model}.fmu"
                md = read_model_description(str(fmu))
                refs = {v.name: v.valueReference for v in md.modelVariables}
                unzipped = extract(str(fmu), unzipdir=str(work / model))
                with zipfile.ZipFile(fmu) as z:
                    assert f"binaries/linux64/{model}.so" in z.namelist()
                so = Path(unzipped) / "binaries" / "linux64" / f"{model}.so"
                c_ns = min(c_step_ns(exe, so, md.guid, refs, start, names, rows, work) for _ in range(args.repeat))
                py_ns = min(fmpy_step_ns(fmu, unzipped, start, names, rows) for _ in range(args.repeat))
                print(f"  {model:<11} {c_ns / 1e3:12.2f} {py_ns / 1e3:15.2f} {py_ns / c_ns:7.2f}")
        tolerance_table(exe, work, args.repeat)
        if args.every_component:
            component_table(work)


if __name__ == "__main__":
    main()
