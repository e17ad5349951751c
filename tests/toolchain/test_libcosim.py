"""The project's FMI 2.0 FMUs run in a second, independent master: libcosim (OSP, C++) through
libcosimpy, against FMPy running the same FMU with the same communication step.

Tolerance: every compared signal must agree within 1e-9 times its range (max - min over the
run, FMPy's trajectory), i.e. relative to the signal's range; a signal whose range is zero must
agree within 1e-9 absolute. Each test also asserts that the signals it compares do move, so it
cannot pass on two constant trajectories.

Time alignment. FMPy's ``simulate_fmu`` returns a row at t = 0 (after initialisation) and one
after each ``doStep``: row k is the state at t_k = k h. libcosim's ``execution.step()``
initialises on its first call and then does one step; a last-value observer read after the k-th
``step()`` holds the outputs read right after that step, t_k = k h (checked through
``status().current_time``). So libcosim sample k (k = 1..N) is compared with FMPy row k.

Start values of inputs: FMPy sets them after fmi2SetupExperiment, before
fmi2EnterInitializationMode (and again in initialisation mode if needed); libcosim sets
``real_initial_value`` before or during initialisation mode (depending on its version), in
either case before fmi2ExitInitializationMode, where this FMU solves its consistent initial
state. Both masters therefore initialise from the same input values: Muscle's initial
equilibrium (s_tendon from K_tendon s = K stretch) depends on x_motor, so a master applying
the value only after initialisation would diverge from the first step on.
"""

from pathlib import Path

import numpy as np
import pytest

import fmpy
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

STEP = 1e-3          # communication step, s
STEP_NS = 1_000_000  # the same in libcosim's nanoseconds
N_STEPS = 200        # 0.2 s
RTOL_RANGE = 1e-9

log_output_level(CosimLogLevel.WARNING)


def _variables(execution: CosimExecution, index: int) -> dict[str, int]:
    """Name -> value reference, as libcosim itself read them from the modelDescription."""
    return {v.name.decode(): v.reference for v in execution.slave_variables(index)}


def _run_libcosim(fmu: Path, inputs: dict[str, float], outputs: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    execution = CosimExecution.from_step_size(STEP_NS)
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    slave = CosimLocalSlave(fmu_path=str(fmu), instance_name="model")
    index = execution.add_local_slave(slave)
    assert index >= 0
    refs = _variables(execution, index)
    for name, value in inputs.items():
        assert execution.real_initial_value(index, refs[name], value), name
    times, rows = [], []
    for _ in range(N_STEPS):
        assert execution.step(), "libcosim step failed"
        times.append(execution.status().current_time)
        rows.append(observer.last_real_values(index, [refs[n] for n in outputs]))
    data = np.array(rows)
    return np.array(times), {n: data[:, j] for j, n in enumerate(outputs)}


def _assert_close(name: str, reference: np.ndarray, other: np.ndarray, must_move: bool = True) -> None:
    span = float(np.max(reference) - np.min(reference))
    if must_move:
        assert span > 0.0, f"{name} is constant over the run: the comparison would prove nothing"
    tol = RTOL_RANGE * span if span > 0.0 else RTOL_RANGE
    err = float(np.max(np.abs(reference - other)))
    assert err <= tol, f"{name}: libcosim and FMPy differ by {err:.3g} (range {span:.3g}, allowed {tol:.3g})"


CASES = {
    # model: (constant inputs, compared outputs)
    "DCMotor": ({"V": 1.0}, ["phi", "w", "i"]),
    "MotorDrive": ({"x_ref": 1e-3, "f_load": 100.0}, ["x", "v", "i", "V", "w", "V_demand"]),
    # v_motor makes the damper push the mass off the initial equilibrium, so the run is not static
    "Muscle": ({"x_motor": 0.01, "v_motor": 0.05}, ["f", "f_motor", "stretch"]),
}


@pytest.mark.parametrize("model", sorted(CASES))
def test_single_fmu_libcosim_matches_fmpy(fmu_dirs, model):
    inputs, outputs = CASES[model]
    fmu = fmu_dirs[2] / f"{model}.fmu"
    result = fmpy.simulate_fmu(str(fmu), start_time=0.0, stop_time=N_STEPS * STEP, output_interval=STEP,
                               start_values=inputs, output=outputs, validate=True)
    assert len(result) == N_STEPS + 1
    times, lc = _run_libcosim(fmu, inputs, outputs)
    # sample k of libcosim is at k h, like row k of FMPy's result
    np.testing.assert_array_equal(times, np.arange(1, N_STEPS + 1) * STEP_NS)
    np.testing.assert_allclose(result["time"][1:], times * 1e-9, rtol=0, atol=1e-12)
    for name in outputs:
        _assert_close(f"{model}.{name}", result[name][1:], lc[name])


# ---- coupled: MotorDrive.x -> Muscle.x_motor, MotorDrive.v -> Muscle.v_motor, Muscle.f_motor -> MotorDrive.f_load

CONNECTIONS = [("drive", "x", "muscle", "x_motor"), ("drive", "v", "muscle", "v_motor"),
               ("muscle", "f_motor", "drive", "f_load")]
X_REF = 1e-3
RECORDED = {"drive": ["x", "v", "i", "V", "f_load"], "muscle": ["f", "f_motor", "stretch", "x_motor"]}


def _coupled_libcosim(fmu_dir: Path) -> dict[str, np.ndarray]:
    execution = CosimExecution.from_step_size(STEP_NS)
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    slaves = {"drive": CosimLocalSlave(fmu_path=str(fmu_dir / "MotorDrive.fmu"), instance_name="drive"),
              "muscle": CosimLocalSlave(fmu_path=str(fmu_dir / "Muscle.fmu"), instance_name="muscle")}
    index = {name: execution.add_local_slave(s) for name, s in slaves.items()}
    refs = {name: _variables(execution, i) for name, i in index.items()}
    for src, out, dst, inp in CONNECTIONS:
        assert execution.connect_real_variables(index[src], refs[src][out], index[dst], refs[dst][inp]) == 0
    assert execution.real_initial_value(index["drive"], refs["drive"]["x_ref"], X_REF)
    series = {f"{s}.{n}": [] for s, names in RECORDED.items() for n in names}
    for _ in range(N_STEPS):
        assert execution.step(), "libcosim step failed"
        for s, names in RECORDED.items():
            for n, value in zip(names, observer.last_real_values(index[s], [refs[s][n] for n in names])):
                series[f"{s}.{n}"].append(value)
    return {k: np.array(v) for k, v in series.items()}


def _libcosim_time(k: int) -> float:
    return k * STEP_NS / 1e9


def _coupled_jacobi_fmpy(fmu_dir: Path, tmp_path: Path) -> dict[str, np.ndarray]:
    """The exchange order of libcosim's fixed_step_algorithm, by hand over two FMU2Slaves:

    initialise: set start values; setupExperiment; enterInitializationMode; then as many
    iterations as there are simulators of (get outputs of every slave, set the connected inputs);
    exitInitializationMode; get outputs and set connected inputs once more.
    step k: every slave steps from t_k with the inputs set before (Jacobi, in parallel in
    libcosim); then the outputs are read (the recorded sample at t_{k+1}) and transferred to the
    connected inputs, to be held over the next step.

    Times as libcosim computes them: t_k = (k * 1e6 ns) / 1e9 and the step size t_{k+1} - t_k
    (not the constant 1e-3). With these the two runs are bit-identical; with h = 1e-3 and
    t_k = k * 1e-3 they differ by ~3e-11 of the range, because the FMU's adaptive substep
    control reacts to last-bit differences of h (FMPy's simulate_fmu also passes t_{k+1} - t_k,
    which is why the single-FMU comparisons above agree to ~1e-16).
    """
    slaves, refs = {}, {}
    for name, model in (("drive", "MotorDrive"), ("muscle", "Muscle")):
        path = fmu_dir / f"{model}.fmu"
        md = read_model_description(str(path))
        unzipped = extract(str(path), unzipdir=str(tmp_path / name))
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=name)
        slave.instantiate()
        slaves[name] = slave
        refs[name] = {v.name: v.valueReference for v in md.modelVariables}

    def transfer():
        values = {(src, out): slaves[src].getReal([refs[src][out]])[0] for src, out, _, _ in CONNECTIONS}
        for src, out, dst, inp in CONNECTIONS:
            slaves[dst].setReal([refs[dst][inp]], [values[(src, out)]])

    slaves["drive"].setReal([refs["drive"]["x_ref"]], [X_REF])
    for s in slaves.values():
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
    for _ in slaves:
        transfer()
    for s in slaves.values():
        s.exitInitializationMode()
    transfer()
    series = {f"{s}.{n}": [] for s, names in RECORDED.items() for n in names}
    for k in range(N_STEPS):
        t, t_next = _libcosim_time(k), _libcosim_time(k + 1)
        for s in slaves.values():
            s.doStep(currentCommunicationPoint=t, communicationStepSize=t_next - t)
        for s, names in RECORDED.items():
            for n, value in zip(names, slaves[s].getReal([refs[s][n] for n in names])):
                series[f"{s}.{n}"].append(value)
        transfer()
    for s in slaves.values():
        s.terminate()
        s.freeInstance()
    return {k: np.array(v) for k, v in series.items()}


def test_coupled_drive_and_muscle_libcosim_matches_hand_written_jacobi(fmu_dirs, tmp_path):
    lc = _coupled_libcosim(fmu_dirs[2])
    jacobi = _coupled_jacobi_fmpy(fmu_dirs[2], tmp_path)
    # the muscle does pull the drive back: the coupling is exercised, not just two open loops
    assert np.max(jacobi["drive.f_load"]) > 1.0
    for name in jacobi:
        _assert_close(name, jacobi[name], lc[name])
