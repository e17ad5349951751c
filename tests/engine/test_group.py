"""The native group stepper against the Python path, on real FMUs with a Python component in
the loop: the same outputs bit for bit (extrapolation orders 0, 1, 2, iterated, adaptive
steps; input derivatives to the FMI 2 FMUs and to a Python component), the same errors, the
fallback without a compiler and the reuse of the compiled library."""

import math
import zipfile
from dataclasses import replace

import numpy as np
import pytest

from cosim.engine import (
    Adaptive, Causality, ComponentError, Connection, Execution, FmuComponent, Iteration, Jacobi,
    PythonComponent, Recorder, System, Table, Variable,
)
from cosim.engine import group
from cosim.engine.coupling import coupling as make_coupling
from tests.engine.engine_models import LinearState

pytestmark = pytest.mark.slow

MUSCLES = 3
PATHS = {"python": Jacobi(native=False), "native": Jacobi(one_thread=True), "parallel": Jacobi()}


class Motion(PythonComponent):
    """Per muscle m: motor reference and joint motion as sinusoids of time; from
    ``fail_time`` (s) on, the outputs ``failing`` are NaN."""

    def __init__(self, name, fail_time=math.inf, failing=("x_ref_0",)):
        kinds = ("x_ref", "v_ref", "x_joint", "v_joint")
        super().__init__(name, variables=tuple(
            Variable(f"{kind}_{m}", Causality.OUTPUT) for m in range(MUSCLES) for kind in kinds))
        self._fail_time = fail_time
        self._failing = [self.index(name) for name in failing]

    def step(self, time, step_size):
        t = time + step_size
        for m in range(MUSCLES):
            phase = 2 * math.pi * (t + m / MUSCLES)
            x, v = 0.01 * math.sin(phase), 0.02 * math.pi * math.cos(phase)
            self.values[4 * m: 4 * m + 4] = (x + 0.005, v, x - 0.08, v)
        if t > self._fail_time:
            self.values[self._failing] = math.nan


def walking(fmu_dir, fail_time=math.inf, lag=False, drive=None, extra=(), failing=("x_ref_0",)):
    """Motion -> MotorDrive <-> Muscle per muscle; with ``lag``, drive_0.x reaches muscle_0
    through a Python first-order lag that uses the input's first derivative; ``drive``: the
    MotorDrive FMU (default: the built one); ``extra``: further connections; ``failing``: the
    motion's outputs that turn NaN at ``fail_time``."""
    components = [Motion("motion", fail_time, failing)]
    connections = []
    for m in range(MUSCLES):
        components += [FmuComponent(drive or fmu_dir / "MotorDrive.fmu", f"drive_{m}"),
                       FmuComponent(fmu_dir / "Muscle.fmu", f"muscle_{m}")]
        connections += [Connection(f"motion.{kind}_{m}", f"{target}_{m}.{kind}")
                        for kind, target in (("x_ref", "drive"), ("v_ref", "drive"),
                                             ("x_joint", "muscle"), ("v_joint", "muscle"))]
        connections += [Connection(f"drive_{m}.v", f"muscle_{m}.v_motor"),
                        Connection(f"muscle_{m}.f_motor", f"drive_{m}.f_load")]
        if lag and m == 0:
            components.append(LinearState("lag", {"decay": 300.0, "gain": 300.0, "x": 0.0},
                                          input_derivative_order=1))
            connections += [Connection("drive_0.x", "lag.u"), Connection("lag.x", "muscle_0.x_motor")]
        else:
            connections.append(Connection(f"drive_{m}.x", f"muscle_{m}.x_motor"))
    return System(components, [*connections, *extra])


class NativeProbe:
    """Observer: whether the coupling stepped the FMUs natively during the run."""

    def __init__(self, coupling):
        self.coupling, self.native = coupling, []

    def simulation_started(self, run):
        pass

    def step_completed(self, step, time):
        self.native.append(self.coupling.native)

    def simulation_finished(self, time):
        pass

    def simulation_aborted(self, time, reason):
        pass


def run(fmu_dir, algorithm, stop=0.3, fail_time=math.inf, capable_fmus=True, **options):
    """Outputs, error and native flags per step; without ``capable_fmus`` the FMUs are told
    to take no input derivatives."""
    system = walking(fmu_dir, fail_time, **options)
    if not capable_fmus:
        for component in system.components:
            if isinstance(component, FmuComponent):
                component.max_input_derivative_order = 0
    names = [f"{c.name}.{v}" for c in system.components[1:] for v in ("x", "i", "f", "stretch")
             if v in c.variables]
    table = Table()
    execution = Execution(system, algorithm, 1e-3, 0.0, stop,
                          observers=[Recorder(names, sinks=[table])])
    probe = NativeProbe(execution.coupling)
    execution._observers += (probe,)
    error = None
    try:
        execution.run()
    except ComponentError as raised:
        error = raised
    assert not execution.coupling.native  # closed after the run
    return np.array([table.column(name) for name in names]), error, probe.native


def test_native_and_python_paths_give_identical_outputs(fmu_dir):
    results = {path: run(fmu_dir, algorithm) for path, algorithm in PATHS.items()}
    assert not any(results["python"][2])
    for path in ("native", "parallel"):
        outputs, error, native = results[path]
        assert error is None and all(native)
        np.testing.assert_array_equal(outputs, results["python"][0])
    assert np.ptp(results["python"][0], axis=1).min() > 0  # every output moves


def test_a_failing_fmu_raises_the_same_error_through_the_native_group(fmu_dir):
    errors = {path: run(fmu_dir, algorithm, fail_time=0.0505)[1] for path, algorithm in PATHS.items()}
    python = errors["python"]
    assert python.component == "drive_0" and python.time == pytest.approx(0.051)
    assert python.log and "t = 0.051 s" in python.log[-1]  # the FMU's own message
    for path in ("native", "parallel"):
        error = errors[path]
        assert (error.component, error.function, error.time, error.log, str(error)) == (
            python.component, python.function, python.time, python.log, str(python))


def test_of_two_failing_fmus_the_first_in_order_is_reported(fmu_dir):
    """muscle_0 (the group's second member) and drive_1 (its third, claimed before it: the
    drives cost more) fail in the same step; a sequential pass fails at muscle_0."""
    errors = {path: run(fmu_dir, algorithm, fail_time=0.0505, failing=("x_joint_0", "x_ref_1"))[1]
              for path, algorithm in PATHS.items()}
    python = errors["python"]
    assert python.component == "muscle_0" and python.time == pytest.approx(0.051)
    for path in ("native", "parallel"):
        error = errors[path]
        assert (error.component, error.function, error.time, str(error)) == (
            python.component, python.function, python.time, str(python))


def test_a_do_step_at_a_wrong_time_fails_alike(fmu_dir):
    errors = []
    for algorithm in (Jacobi(native=False), Jacobi(one_thread=True)):
        system = walking(fmu_dir)
        coupling = make_coupling(system, algorithm, 1e-3)
        for component in system.components:
            component.setup(0.0, 1.0)
        try:
            coupling.initialize()
            for component in system.components:
                component.exit_initialization()
            coupling.step(0, 0.0)
            with pytest.raises(ComponentError) as raised:
                coupling.step(1, 0.0)  # the FMUs are at 1 ms already
            errors.append(raised.value)
        finally:
            coupling.close()
            for component in system.components:
                component.terminate()
    assert str(errors[0]) == str(errors[1])
    assert (errors[1].component, errors[1].function, errors[1].time) == ("drive_0", (
        "fmi2DoStep" if "fmi2" in str(fmu_dir) else "fmi3DoStep"), 0.0)


def test_without_a_compiler_the_engine_falls_back_to_python(fmu_dir, tmp_path, monkeypatch,
                                                            caplog):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    assert group.library() is None
    assert "native group stepper unavailable" in caplog.text
    outputs, error, native = run(fmu_dir, Jacobi(), stop=0.05)
    assert error is None and not any(native)
    monkeypatch.undo()
    np.testing.assert_array_equal(outputs, run(fmu_dir, Jacobi(), stop=0.05)[0])


def test_the_compiled_library_is_reused(tmp_path):
    built = group.build("gcc", tmp_path)
    stamp = built.stat().st_mtime_ns
    assert group.build("gcc", tmp_path) == built  # no compilation
    assert built.stat().st_mtime_ns == stamp
    assert sorted(p.name for p in tmp_path.iterdir()) == [built.name, built.name + ".sha256"]  # no scratch


EXTRAPOLATED = {
    "order 1": Jacobi(extrapolation_order=1),
    "order 2": Jacobi(extrapolation_order=2),
    "order 1, iterated": Jacobi(extrapolation_order=1, iteration=Iteration(tolerance=1e-9)),
}


def paths(algorithm):
    """The Python path, the native group on one thread and with its worker, for ``algorithm``."""
    return {"python": replace(algorithm, native=False),
            "native": replace(algorithm, one_thread=True), "parallel": algorithm}


@pytest.mark.parametrize("algorithm", EXTRAPOLATED.values(), ids=EXTRAPOLATED.keys())
def test_extrapolated_inputs_are_identical_on_the_native_path(fmu_dir, algorithm):
    stop = 0.1 if algorithm.iteration else 0.3
    results = {path: run(fmu_dir, variant, stop=stop, lag=True)
               for path, variant in paths(algorithm).items()}
    assert not any(results["python"][2])
    for path in ("native", "parallel"):
        outputs, error, native = results[path]
        assert error is None and all(native)
        np.testing.assert_array_equal(outputs, results["python"][0])
    assert np.ptp(results["python"][0], axis=1).min() > 0
    if "fmi2" in str(fmu_dir):  # the FMUs take the first derivatives, and they matter
        held = run(fmu_dir, replace(algorithm, one_thread=True), stop=stop, lag=True,
                   capable_fmus=False)[0]
        assert not np.array_equal(held, results["python"][0])


def test_adaptive_steps_with_extrapolation_are_identical_on_the_native_path(fmu_dir):
    def adaptive(native):
        return Adaptive(Jacobi(extrapolation_order=1, native=native, one_thread=True),
                        absolute_tolerance=1e-7, max_step=8e-3)
    python, native = (run(fmu_dir, adaptive(flag), stop=0.1, lag=True) for flag in (False, True))
    assert python[1] is None and native[1] is None and all(native[2])
    np.testing.assert_array_equal(native[0], python[0])


def drive_with_kd_as_input(fmu_dir, tmp_path):
    """MotorDrive.fmu with its parameter Kd declared an input: fmi2SetReal takes it (a
    tunable parameter, in its range [0, 1e5] V.s/m), fmi2SetRealInputDerivatives rejects it
    (not an input of the model)."""
    edited = tmp_path / "MotorDrive.fmu"
    with zipfile.ZipFile(fmu_dir / "MotorDrive.fmu") as source, \
            zipfile.ZipFile(edited, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                text = data.decode()
                line = next(line for line in text.splitlines() if 'name="Kd"' in line)
                data = text.replace(line, line.replace(
                    'causality="parameter" variability="tunable" initial="exact"',
                    'causality="input" variability="continuous"')).encode()
            target.writestr(item, data)
    return edited


def test_a_failing_set_input_derivatives_raises_the_same_error_through_the_group(fmu_dirs,
                                                                                 tmp_path):
    drive = drive_with_kd_as_input(fmu_dirs[2], tmp_path)
    errors = []
    for algorithm in paths(Jacobi(extrapolation_order=1)).values():
        system = walking(fmu_dirs[2], drive=drive,
                         extra=[Connection("motion.x_ref_1", "drive_1.Kd")])
        execution = Execution(system, algorithm, 1e-3, 0.0, 0.01)
        with pytest.raises(ComponentError) as raised:
            execution.run()
        errors.append(raised.value)
    python = errors[0]
    assert (python.component, python.function, python.time) == (
        "drive_1", "fmi2SetRealInputDerivatives", 0.0)
    variables = FmuComponent(drive, "probe").model.modelVariables
    reference = next(v.valueReference for v in variables if v.name == "Kd")
    assert f"value reference {reference} is not an input" in python.log[-1]  # the FMU's own message
    for error in errors[1:]:
        assert (error.component, error.function, error.time, error.log, str(error)) == (
            python.component, python.function, python.time, python.log, str(python))
