"""Every FMI 2 / FMI 3 variable type through the engine, on the test FMUs of tests/engine/fmus
(compiled from C in the session fixture ``test_fmus``).

Independent truths: FMPy's own Co-Simulation master (``fmpy.simulate_fmu`` at the same
output step, which for CS is the communication step) for each FMU alone; libcosim
(libcosimpy, FMI 2) for coupled systems with held inputs; the models' closed forms (time
event, bouncing ball); and the engine's own Python stepping against its native stepper.
Integer, Boolean, enumeration, String and Binary values are compared exactly. Float values
are compared exactly up to the rounding of the FMU's own clock: a test FMU's time after a
step is t + h computed inside it, and the masters hand it different but equal-in-decimal
arguments (FMPy t_{k+1} - t_k, libcosim integer nanoseconds, cosim h), which can differ in
the last bit: ``_assert_same`` allows 4 ulp of the signal's magnitude (about 1e-15 relative).
"""

from __future__ import annotations

import math

import fmpy
import numpy as np
import pandas as pd
import pytest

from cosim.engine import Connection, Execution, Jacobi, Ramp, SetValue, System
from cosim.engine.errors import ComponentError, ConfigurationError, ConnectionCheckError
from cosim.engine.fmu import FmuComponent, describe_fmu
from cosim.engine.observers import CsvWriter, Recorder, Table
from cosim.engine.variables import Causality, VariableType

STEP = 0.05  # s
STOP = 1.0  # s
OBJECTS = (VariableType.STRING, VariableType.BINARY)


def _assert_same(actual, expected, name: str) -> None:
    """Equal, floats within 4 ulp of the signal's magnitude (see the module docstring)."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = max(1.0, float(np.max(np.abs(expected))))
    np.testing.assert_allclose(actual, expected, rtol=0, atol=4 * np.finfo(float).eps * scale,
                               err_msg=name)


def _outputs(component: FmuComponent) -> list[str]:
    return [n for n, v in component.variables.items() if v.causality is Causality.OUTPUT]


def _run(components, connections=(), recorded=None, events=(), step=STEP, stop=STOP, **jacobi):
    """A held-input Jacobi run; (table, summary). ``recorded``: every output by default."""
    system = System(components, connections)
    recorded = recorded or [f"{c.name}.{n}" for c in components for n in _outputs(c)]
    table = Table()
    execution = Execution(system, Jacobi(**jacobi), step, 0.0, stop, events=events,
                          observers=[Recorder(recorded, [table])])
    return table, execution.run()


def _fmpy(path, start_values=None, stop=STOP, strings=()):
    """FMPy's run of one FMU, and per step after the first the values of ``strings``
    (String / Binary, which FMPy's recorder leaves out) read from FMPy's own instance."""
    model = fmpy.read_model_description(str(path))
    references = {v.name: (v.valueReference, v.type) for v in model.modelVariables}
    read: list[list] = []

    def step_finished(time, recorder):
        read.append([getattr(recorder.fmu, f"get{references[n][1]}")([references[n][0]])[0]
                     for n in strings])
        return True

    result = fmpy.simulate_fmu(str(path), start_time=0.0, stop_time=stop, output_interval=STEP,
                               start_values={n: v.hex() if isinstance(v, bytes) else v  # FMPy: hex
                                             for n, v in (start_values or {}).items()}, validate=True,
                               step_finished=step_finished if strings else None)
    return result, [[v.decode() if isinstance(v, bytes) and t == "String" else v
                     for v, t in zip(row, (references[n][1] for n in strings))] for row in read]


TYPED_STARTS = {"real_in": -0.5, "int_in": -3, "bool_in": True, "enum_in": 3, "str_in": "q,\"r\"",
                "str_prefix": "p"}
TYPED_STARTS_3 = {**TYPED_STARTS, "f32_in": 0.3, "i8_in": 27, "u8_in": 5, "i16_in": 1000,
                  "u16_in": 7, "u32_in": 3_000_000_000, "i64_in": -(2 ** 50) - 3,
                  "u64_in": 2 ** 52 + 1, "bin_in": b"\x07\x08"}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("model", ["typed", "timed", "ball", "stopper"])
def test_each_fmu_alone_matches_fmpy(test_fmus, model, version):
    path = test_fmus[version] / f"{model}.fmu"
    starts = (TYPED_STARTS if version == 2 else TYPED_STARTS_3) if model == "typed" else {}
    component = FmuComponent(path, "m", start_values=starts)
    table, summary = _run([component])
    objects = [n for n in _outputs(component) if component.variables[n].type in OBJECTS]
    reference, read = _fmpy(path, starts, strings=objects)
    rows = len(table.times)
    if model == "stopper":  # t_stop = 0.25 s: the step from 0.25 s is refused
        assert summary.terminated is not None and "by m " in summary.terminated
        assert summary.end_time == table.times[-1] == pytest.approx(0.25)
        # FMPy records once more after the request: FMI 2 at fmi2LastSuccessfulTime (the
        # same time again), FMI 3 at the end of the refused step (outputs not advanced)
        assert len(reference) == rows + 1
        assert reference["y"][-1] == reference["y"][-2]
        reference = reference[:rows]
    np.testing.assert_array_equal(table.times, reference["time"])
    for name in reference.dtype.names[1:]:
        expected = np.asarray(reference[name], dtype=np.float64)
        same = _assert_same if reference[name].dtype.kind == "f" else np.testing.assert_array_equal
        if expected.ndim == 2:  # an FMI 3 array: one column per element, name[i]
            for i in range(expected.shape[1]):
                same(table.column(f"m.{name}[{i + 1}]"), expected[:, i], name)
        else:
            same(table.column(f"m.{name}"), expected, name)
    for j, name in enumerate(objects):
        assert list(table.column(f"m.{name}")[1:]) == [row[j] for row in read], name
    assert len(reference.dtype.names) + len(objects) > 2


def test_typed_outputs_follow_their_formulas(test_fmus):
    """Start values of every type reach the FMU: the outputs after one step, by the model's
    formulas (typed.c), k = 1 step."""
    component = FmuComponent(test_fmus[3] / "typed.fmu", "m", start_values=TYPED_STARTS_3)
    table, _ = _run([component], step=STEP, stop=STEP)
    value = {name: table.column(f"m.{name}")[-1] for name in _outputs(component)}
    assert value["real_out"] == 2.0 * -0.5 + STEP
    assert value["int_out"] == -3 + 2
    assert value["bool_out"] == 1  # true != (t >= 0.5 s)
    assert value["enum_out"] == 3 % 3 + 1
    assert value["str_out"] == 'pq,"r"1'
    assert value["f32_out"] == float(np.float32(1.5 * float(np.float32(0.3)) + np.float32(STEP)))
    assert (value["i8_out"], value["u8_out"], value["i16_out"]) == (26, 6, 997)
    assert (value["u32_out"], value["i64_out"], value["u64_out"]) == (
        3_000_001_000, -(2 ** 50) - 3 - 1000003, 2 ** 52 + 2)
    assert value["bin_out"] == b"\x08\x07"
    assert [value[f"matrix_out[{i}]"] for i in (1, 2, 3, 4)] == [-3, -6, -9, -12]


def test_time_event_lands_inside_the_step(test_fmus):
    """x' = 1.5 before t_event = 0.35 s and -2 after (rates from resources/rates.txt): with
    steps of 0.1 s the event lies inside a step, which the FMU splits there."""
    table, _ = _run([FmuComponent(test_fmus[2] / "timed.fmu", "m")], step=0.1)
    t = table.times
    exact = np.where(t <= 0.35, 1.5 * t, 1.5 * 0.35 - 2.0 * (t - 0.35))
    np.testing.assert_allclose(table.column("m.x"), exact, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(table.column("m.events"), (t > 0.35).astype(float))
    np.testing.assert_array_equal(table.column("m.switched"), (t >= 0.35).astype(float))


def test_state_event_is_located_inside_the_step(test_fmus):
    """The ball dropped from 1 m (g = 9.81 m/s^2, e = 0.8) hits the floor at sqrt(2/g) s,
    inside a step, and flies up at 0.8 times its impact speed."""
    table, _ = _run([FmuComponent(test_fmus[3] / "ball.fmu", "m")])
    impact = math.sqrt(2.0 / 9.81)
    rebound = 0.8 * 9.81 * impact
    t = table.times
    after = t - impact
    h = np.where(t < impact, 1.0 - 0.5 * 9.81 * t ** 2, rebound * after - 0.5 * 9.81 * after ** 2)
    assert (h > 0).all() and table.column("m.bounces")[-1] == 1
    np.testing.assert_allclose(table.column("m.h"), h, rtol=0, atol=1e-12)


CONNECTED = ("real", "int", "bool", "str")
"""The connected types: libcosim refuses to connect FMI 2 enumerations (-1), so they are
left out here (connected in ``test_native_stepper_falls_back...`` and the typed runs)."""


def _coupled_fmi2(fmus):
    """timed.x -> a.real_in, ball.bounces -> a.int_in, timed.switched -> a.bool_in, every
    output of a -> the same input of b; b with its own start values."""
    components = [FmuComponent(fmus / "timed.fmu", "timed"), FmuComponent(fmus / "ball.fmu", "ball"),
                  FmuComponent(fmus / "typed.fmu", "a"),
                  FmuComponent(fmus / "typed.fmu", "b", start_values={"str_prefix": "B", "int_offset": 5})]
    connections = [("timed", "x", "a", "real_in"), ("ball", "bounces", "a", "int_in"),
                   ("timed", "switched", "a", "bool_in")]
    connections += [("a", f"{name}_out", "b", f"{name}_in") for name in CONNECTED]
    return components, connections


def _libcosim(fmus, connections, recorded):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_step_size(round(STEP * 1e9))
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    files = {"timed": "timed", "ball": "ball", "a": "typed", "b": "typed"}
    index = {name: execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmus / f"{file}.fmu"),
                                                             instance_name=name))
             for name, file in files.items()}
    model = {name: {v.name: v for v in fmpy.read_model_description(str(fmus / f"{file}.fmu")).modelVariables}
             for name, file in files.items()}
    def connect_integers(*arguments):
        """libcosimpy 0.0.6's connect_integer_variables calls a wrapper it stored under another
        name (``__connect_int_variables``): call libcosim's C function through that one."""
        return execution._CosimExecution__connect_int_variables(execution._CosimExecution__ptr, *arguments)

    connect = {"Real": execution.connect_real_variables, "Integer": connect_integers,
               "Enumeration": connect_integers,
               "Boolean": execution.connect_boolean_variables, "String": execution.connect_string_variables}
    for source, output, target, input_ in connections:
        variable = model[source][output]
        assert connect[variable.type](index[source], variable.valueReference, index[target],
                                      model[target][input_].valueReference) == 0
    assert execution.string_initial_value(index["b"], model["b"]["str_prefix"].valueReference, "B")
    assert execution.integer_initial_value(index["b"], model["b"]["int_offset"].valueReference, 5)
    last = {"Real": observer.last_real_values, "Integer": observer.last_integer_values,
            "Enumeration": observer.last_integer_values, "Boolean": observer.last_boolean_values,
            "String": observer.last_string_values}
    rows = []
    for _ in range(round(STOP / STEP)):
        assert execution.step()
        row = []
        for reference in recorded:
            name, variable = reference.split(".")
            scalar = model[name][variable]
            value = last[scalar.type](index[name], [scalar.valueReference])[0]
            row.append(value.decode() if isinstance(value, bytes) else value)
        rows.append(row)
    return rows


def test_coupled_fmi2_system_matches_libcosim(test_fmus):
    components, connections = _coupled_fmi2(test_fmus[2])
    recorded = [f"{c.name}.{n}" for c in components for n in _outputs(c)
                if c.variables[n].type is not VariableType.ENUMERATION]  # libcosim: no enumerations
    table, _ = _run(components, [Connection(f"{s}.{o}", f"{t}.{i}") for s, o, t, i in connections],
                    recorded)
    reference = _libcosim(test_fmus[2], connections, recorded)
    theirs = [[float(v) if not isinstance(v, str) else v for v in row] for row in reference]
    for j, name in enumerate(recorded):
        ours = list(table.column(name)[1:])
        column = [row[j] for row in theirs]
        _, variable = System(components, []).variable(name)
        if variable.type is VariableType.REAL:
            _assert_same(ours, column, name)
        else:
            assert ours == column, name
    moved = {name for j, name in enumerate(recorded) if len({row[j] for row in theirs}) > 1}
    assert {"a.int_out", "a.bool_out", "b.str_out", "b.int_out", "ball.bounces"} <= moved


def test_native_stepper_falls_back_per_fmu_with_identical_results(test_fmus):
    """Ball and timed (reals only connected) step in C; typed (integers, strings connected)
    from Python: the run equals an all-Python run bit for bit."""
    fmus = test_fmus[3]

    def run(native: bool):
        components = [FmuComponent(fmus / "ball.fmu", "ball"), FmuComponent(fmus / "timed.fmu", "timed"),
                      FmuComponent(fmus / "typed.fmu", "a")]
        connections = [Connection("ball.h", "a.real_in"), Connection("ball.bounces", "a.int_in")]
        table, native_seen = Table(), []

        class NativeProbe:
            """Whether the coupling steps FMUs natively, after each step."""
            def simulation_started(self, run): pass
            def step_completed(self, step, time): native_seen.append(execution.coupling.native)
            def simulation_finished(self, time): pass
            def simulation_aborted(self, time, reason): pass

        recorded = [f"a.{n}" for n in ("real_out", "int_out", "str_out")] + ["ball.h", "timed.x"]
        execution = Execution(System(components, connections), Jacobi(native=native), STEP, 0.0,
                              STOP, observers=[Recorder(recorded, [table]), NativeProbe()])
        execution.run()
        return table, native_seen

    native, seen = run(True)
    python, unseen = run(False)
    assert all(seen) and not any(unseen)
    assert len(native.rows) and all(
        [repr(v) for v in a] == [repr(v) for v in b] for a, b in zip(native.rows, python.rows))
    assert len(native.rows) == len(python.rows) == round(STOP / STEP) + 1


def test_mismatched_types_are_one_line_naming_both_ends(test_fmus):
    a = FmuComponent(test_fmus[3] / "typed.fmu", "a")
    b = FmuComponent(test_fmus[3] / "typed.fmu", "b")
    for source, target, types in (("a.int_out", "b.real_in", ("integer", "real")),
                                  ("a.f32_out", "b.real_in", ("float32", "real")),
                                  ("a.str_out", "b.bin_in", ("string", "binary")),
                                  ("a.u64_out", "b.i64_in", ("uint64", "int64"))):
        with pytest.raises(ConnectionCheckError) as error:
            System([a, b], [Connection(source, target)])
        message = str(error.value)
        assert "\n" not in message and source in message and target in message
        assert all(t in message for t in types), message


def test_events_of_every_type_and_their_mistakes(test_fmus):
    component = FmuComponent(test_fmus[3] / "typed.fmu", "m")
    events = [SetValue(0.2, "m.bool_in", True), SetValue(0.2, "m.str_in", "new"),
              SetValue(0.2, "m.bin_in", b"\x01\x02"), SetValue(0.2, "m.u8_in", 0),
              SetValue(0.2, "m.enum_in", 1), Ramp(0.2, 0.4, "m.f32_in", 2.0)]
    table, _ = _run([component], events=events)
    after = list(table.times).index(pytest.approx(0.25))
    assert table.column("m.str_out")[after] == "xnew5" and table.column("m.bin_out")[after] == b"\x02\x01"
    assert table.column("m.bool_out")[after] == 1.0 and table.column("m.enum_out")[after] == 2.0
    assert table.column("m.u8_out")[after] == 5.0  # 0 + k, k = 5 steps
    for event, words in ((Ramp(0.2, 0.4, "m.int_in", 3.0), "only float variables can be ramped"),
                         (SetValue(0.2, "m.int_in", 2.5), "whole number"),
                         (SetValue(0.2, "m.u8_in", 256), "[0, 255]"),
                         (SetValue(0.2, "m.bool_in", 2), "true/false"),
                         (SetValue(0.2, "m.str_in", 3.0), "needs a str"),
                         (SetValue(0.2, "m.i64_in", 2 ** 53 + 1), "2**53")):
        with pytest.raises(ConfigurationError) as error:
            _run([FmuComponent(test_fmus[3] / "typed.fmu", "m")], events=[event])
        assert words in str(error.value) and "m." in str(error.value)
    with pytest.raises(ConfigurationError, match="start value: uint8 variable 'u8_in' needs a whole"):
        FmuComponent(test_fmus[3] / "typed.fmu", "m", start_values={"u8_in": -1})


def test_an_int64_beyond_the_float64_range_is_refused_not_rounded(test_fmus):
    """u64_out = 2**53 - 40 + k: exact until k = 40, then 2**53 + 1 has no float64."""
    with pytest.raises(ComponentError) as error:
        _run([FmuComponent(test_fmus[3] / "typed.fmu", "m")], recorded=["m.u64_out"], step=0.01)
    message = str(error.value)
    assert "u64_out" in message and str(2 ** 53 + 1) in message and "2**53" in message


def test_array_elements_are_recorded_but_not_set(test_fmus):
    a = FmuComponent(test_fmus[3] / "typed.fmu", "a")
    assert a.variables["matrix_out[4]"].element_of == "matrix_out"
    with pytest.raises(ConfigurationError, match="array elements"):
        a.set(a.resolve(["matrix_out[2]"]), np.zeros(1))


def test_csv_writes_every_type(test_fmus, tmp_path):
    component = FmuComponent(test_fmus[3] / "typed.fmu", "m", start_values={"str_in": 'a,"b"'})
    recorded = ["m.real_out", "m.int_out", "m.bool_out", "m.str_out", "m.bin_out", "m.u64_out"]
    path = tmp_path / "out.csv"
    Execution(System([component], []), Jacobi(), STEP, 0.0, 0.1,
              observers=[Recorder(recorded, [CsvWriter(path)])]).run()
    lines = path.read_text().splitlines()
    assert lines[1] == f'0.0,2.5,7,0,"xa,""b""0",fe0100,{2 ** 53 - 40}'
    frame = pd.read_csv(path)
    assert list(frame["m.str_out"]) == ['xa,"b"0', 'xa,"b"1', 'xa,"b"2']


def test_info_lists_every_type(test_fmus):
    text = describe_fmu(test_fmus[3] / "typed.fmu")
    for type_name in ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32",
                      "Int64", "UInt64", "Boolean", "Enumeration", "String", "Binary", "Float64[3]",
                      "Int32[4]"):
        assert f" {type_name} " in text, type_name


def test_gauss_seidel_hands_strings_on_within_the_step(test_fmus):
    """a before b: b's str_in is a's str_out of the same step ("B" + it + k, typed.c), and
    an enumeration passes on (b.enum_out = a.enum_out % 3 + 1 = 3 % 3 + 1)."""
    from cosim.engine import GaussSeidel

    fmus = test_fmus[2]
    a = FmuComponent(fmus / "typed.fmu", "a")
    b = FmuComponent(fmus / "typed.fmu", "b", start_values={"str_prefix": "B"})
    table = Table()
    connections = [Connection("a.str_out", "b.str_in"), Connection("a.enum_out", "b.enum_in")]
    Execution(System([a, b], connections), GaussSeidel(order=("a", "b")), STEP, 0.0, 0.2,
              observers=[Recorder(["a.str_out", "b.str_out", "a.enum_out", "b.enum_out"], [table])]).run()
    assert set(table.column("a.enum_out")) == {3.0} and set(table.column("b.enum_out")) == {1.0}
    for k, (first, second) in enumerate(zip(table.column("a.str_out"), table.column("b.str_out"))):
        assert first == f"xab{k}" and second == f"B{first}{k}"


def test_extrapolation_holds_discrete_inputs(test_fmus):
    """With first-order extrapolation the real input is extrapolated, the integer one held:
    a.int_out = bounces of the previous point + 2 k, as with order 0."""
    fmus = test_fmus[3]

    def run(order: int) -> Table:
        components = [FmuComponent(fmus / "ball.fmu", "ball"), FmuComponent(fmus / "typed.fmu", "a")]
        table, _ = _run(components, [Connection("ball.bounces", "a.int_in"), Connection("ball.h", "a.real_in")],
                        ["a.int_out", "a.real_out"], extrapolation_order=order, native=False)
        return table

    held, extrapolated = run(0), run(1)
    np.testing.assert_array_equal(extrapolated.column("a.int_out"), held.column("a.int_out"))
    assert held.column("a.int_out")[-1] == 1 + 2 * round(STOP / STEP)
    assert not np.array_equal(extrapolated.column("a.real_out"), held.column("a.real_out"))


def test_statistics_refuse_strings(test_fmus):
    from cosim.engine.observers import Statistics

    component = FmuComponent(test_fmus[2] / "typed.fmu", "m")
    execution = Execution(System([component], []), Jacobi(), STEP, 0.0, 0.1,
                          observers=[Statistics(["m.int_out", "m.str_out"])])
    with pytest.raises(ConfigurationError, match="statistics of 'm.str_out': it is string"):
        execution.run()
