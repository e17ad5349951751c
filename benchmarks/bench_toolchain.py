"""Toolchain benchmark, run by hand (not a test):  python benchmarks/bench_toolchain.py [--steps N]

Prints
  1. the wall time to build every FMU of modelica/ from clean (fresh temporary folder, no
     cache), for FMI 2 and for FMI 3;
  2. the cost of one fmi2DoStep of each FMU at a 1 ms communication step, called from C (a small
     driver written and compiled with gcc at run time, which dlopens the FMU's .so) and from
     FMPy (FMU2Slave.doStep in a Python loop), and the ratio FMPy / C.
Both callers run the same trajectory (same constant inputs, the same N steps from t = 0), so the
FMU does the same internal work in both; the difference is the calling overhead.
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
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402

from cosim.toolchain.builder import build_all  # noqa: E402

STEP = 1e-3
INPUTS = {  # constant inputs that keep each model moving
    "DCMotor": {"V": 1.0},
    "MotorDrive": {"x_ref": 1e-3, "f_load": 100.0},
    "Muscle": {"x_motor": 0.01, "v_motor": 0.05},
}

DRIVER_C = r"""
/* bench_driver: dlopens an FMI 2 Co-Simulation binary and times fmi2DoStep.
 * usage: bench_driver <so> <guid> <n_steps> <step> [vr=value ...]; prints ns per doStep. */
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
    long n, k;
    double h, t = 0.0, t0, t1;
    int i;
    if (argc < 5) { fprintf(stderr, "usage: %s so guid n_steps step [vr=value ...]\n", argv[0]); return 1; }
    so = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!so) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    n = atol(argv[3]);
    h = atof(argv[4]);
    {
        LOAD(fmi2Instantiate) LOAD(fmi2SetupExperiment) LOAD(fmi2EnterInitializationMode)
        LOAD(fmi2ExitInitializationMode) LOAD(fmi2SetReal) LOAD(fmi2DoStep) LOAD(fmi2Terminate)
        LOAD(fmi2FreeInstance)
        c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &callbacks, fmi2False, fmi2False);
        if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
        for (i = 5; i < argc; i++) {
            unsigned vr; double value;
            if (sscanf(argv[i], "%u=%lf", &vr, &value) != 2) { fprintf(stderr, "bad input %s\n", argv[i]); return 1; }
            CHECK(fmi2SetReal(c, &vr, 1, &value))
        }
        CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
        CHECK(fmi2EnterInitializationMode(c))
        CHECK(fmi2ExitInitializationMode(c))
        t0 = now();
        for (k = 0; k < n; k++) {
            CHECK(fmi2DoStep(c, t, h, fmi2True))
            t = (k + 1) * h;  /* the same time grid as the Python loop */
        }
        t1 = now();
        CHECK(fmi2Terminate(c))
        fmi2FreeInstance(c);
    }
    printf("%.1f\n", (t1 - t0) / n * 1e9);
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


def c_step_ns(exe: Path, so: Path, guid: str, refs: dict[str, int], inputs: dict[str, float], n: int) -> float:
    args = [str(exe), str(so), guid, str(n), repr(STEP)] + [f"{refs[k]}={v!r}" for k, v in inputs.items()]
    result = subprocess.run(args, check=True, capture_output=True, text=True)
    return float(result.stdout.strip())


def fmpy_step_ns(fmu: Path, unzipped: str, inputs: dict[str, float], n: int) -> float:
    md = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                      instanceName="bench")
    slave.instantiate()
    slave.setReal([refs[k] for k in inputs], list(inputs.values()))
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    t = 0.0
    start = time.perf_counter()
    for k in range(n):
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        t = (k + 1) * STEP
    elapsed = time.perf_counter() - start
    slave.terminate()
    slave.freeInstance()
    return elapsed / n * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="doStep calls per measurement (default 2000 = 2 s)")
    parser.add_argument("--repeat", type=int, default=3, help="measurements per FMU and caller; the best is kept")
    args = parser.parse_args()

    print("Build from clean (fresh temporary folder, force=True)")
    for version, (seconds, count) in build_times().items():
        print(f"  FMI {version}: {count} FMUs in {seconds:6.2f} s")

    with tempfile.TemporaryDirectory(prefix="bench-step-") as scratch:
        work = Path(scratch)
        build_all(ROOT / "modelica", work / "fmus", fmi_version=2, force=True)
        exe = compile_driver(work)
        print(f"\nOne fmi2DoStep at h = {STEP * 1e3:g} ms, {args.steps} steps from t = 0, best of {args.repeat}")
        print(f"  {'FMU':<11} {'C [us/step]':>12} {'FMPy [us/step]':>15} {'FMPy/C':>7}")
        for model, inputs in INPUTS.items():
            fmu = work / "fmus" / f"{model}.fmu"
            md = read_model_description(str(fmu))
            refs = {v.name: v.valueReference for v in md.modelVariables}
            unzipped = extract(str(fmu), unzipdir=str(work / model))
            with zipfile.ZipFile(fmu) as z:
                assert f"binaries/linux64/{model}.so" in z.namelist()
            so = Path(unzipped) / "binaries" / "linux64" / f"{model}.so"
            c_ns = min(c_step_ns(exe, so, md.guid, refs, inputs, args.steps) for _ in range(args.repeat))
            py_ns = min(fmpy_step_ns(fmu, unzipped, inputs, args.steps) for _ in range(args.repeat))
            print(f"  {model:<11} {c_ns / 1e3:12.2f} {py_ns / 1e3:15.2f} {py_ns / c_ns:7.2f}")


if __name__ == "__main__":
    main()
