"""FMUs built by the project's Modelica->FMU toolchain, run in the engine and by fmpy: an
engine run must equal ``fmpy.simulate_fmu`` at the same step to 1e-12."""

import numpy as np
import pytest

from cosim.engine import (
    Causality, ComponentError, Execution, FmuComponent, Jacobi, Recorder, System, Table,
)

from cosim.toolchain.builder import build_fmu

pytestmark = pytest.mark.slow

LAG = """model Lag
  parameter Real T(unit = "s") = 0.5;
  input Real u(start = 0);
  output Real y(start = 0, fixed = true);
equation
  der(y) = (u - y) / T;
end Lag;
"""


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def lag_fmu(request, tmp_path):
    model = tmp_path / "Lag.mo"
    model.write_text(LAG)
    return build_fmu(model, tmp_path / f"fmi{request.param}", fmi_version=request.param)


def test_engine_run_equals_fmpy_simulate(lag_fmu):
    import fmpy

    h, stop, start_values = 1e-3, 1.0, {"u": 1.0, "T": 0.25}
    reference = fmpy.simulate_fmu(str(lag_fmu), start_time=0.0, stop_time=stop, step_size=h,
                                  output_interval=h, start_values=start_values, output=["y"])
    lag = FmuComponent(lag_fmu, "lag", start_values=start_values)
    assert lag.variables["u"].causality is Causality.INPUT
    assert lag.variables["T"].unit == "s"
    table = Table()
    Execution(System([lag], []), Jacobi(), h, 0.0, stop,
              observers=[Recorder(["lag.y"], sinks=[table])]).run()
    np.testing.assert_allclose(table.times, reference["time"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(table.column("lag.y"), reference["y"], rtol=0, atol=1e-12)
    assert abs(table.column("lag.y")[-1] - (1 - np.exp(-stop / 0.25))) < 1e-2


def test_state_restore_repeats_a_step_exactly(lag_fmu):
    lag = FmuComponent(lag_fmu, "lag", start_values={"u": 1.0})
    assert lag.can_save_state
    y, out = lag.resolve(["y"]), np.zeros(1)
    lag.setup(0.0, 1.0)
    lag.exit_initialization()
    state = lag.get_state()
    lag.do_step(0.0, 0.1)
    lag.get(y, out)
    first = out[0]
    lag.set_state(state)
    lag.do_step(0.0, 0.1)
    lag.get(y, out)
    lag.terminate()
    assert out[0] == first > 0.0


def test_unknown_variable_is_rejected_by_name(lag_fmu):
    lag = FmuComponent(lag_fmu, "lag")
    with pytest.raises(Exception, match="component 'lag' has no variable 'nope'"):
        lag.resolve(["nope"])


def test_an_fmu_error_names_component_time_function_and_log(lag_fmu):
    """Stepping from a communication point the FMU has already left is an FMI error."""
    lag = FmuComponent(lag_fmu, "lag")
    lag.setup(0.0, 1.0)
    lag.exit_initialization()
    lag.do_step(0.0, 0.1)
    with pytest.raises(ComponentError) as raised:
        lag.do_step(0.0, 0.1)
    lag.terminate()
    error = raised.value
    assert (error.component, error.time) == ("lag", 0.0)
    assert error.function in ("fmi2DoStep", "fmi3DoStep")
    assert error.log and "[Error]" in error.log[-1]


def test_adaptive_run_rolls_fmus_back_and_equals_its_replay(lag_fmu):
    """Two lags in a chain with error-controlled steps: rejected steps are rolled back
    through FMU states, so the result equals a run of the accepted steps as a sequence.
    The coupling error shows only in the end of the chain, which is watched."""
    from cosim.engine import Adaptive, Connection

    def chain():
        first = FmuComponent(lag_fmu, "first", start_values={"u": 1.0, "T": 0.1})
        second = FmuComponent(lag_fmu, "second", start_values={"T": 0.5})
        return System([first, second], [Connection("first.y", "second.u")])

    base, stop = 2.0**-12, 2.0
    table = Table()
    summary = Execution(chain(), Adaptive(Jacobi(), absolute_tolerance=1e-3, initial_step=1.0,
                                                 watch=("second.y",)), base,
                        0.0, stop, observers=[Recorder(["second.y"], sinks=[table])]).run()
    assert summary.rejected_steps > 0 and table.times[-1] == stop
    ticks = np.diff(np.round(table.times / base).astype(int)).tolist()
    sequence = [part for h in ticks for part in ([h // 2, h // 2] if h > 1 else [1])]
    replay = Table()
    Execution(chain(), Jacobi(), base, 0.0, stop, step_sequence=sequence,
              observers=[Recorder(["second.y"], sinks=[replay])]).run()
    kept = np.isin(replay.times, table.times)
    assert np.array_equal(replay.values[kept], table.values)
    assert summary.steps < stop / base / 4


def test_a_handle_resolved_on_a_buffer_uses_it_and_calls_outside_a_run_fail(lag_fmu):
    """get/set with the array a handle was resolved on copy nothing (the FMU reads and
    writes that array); other arrays still work. Before setup and after terminate the FMU
    calls raise a ComponentError instead of reaching a freed instance."""
    lag = FmuComponent(lag_fmu, "lag")
    signals = np.zeros(3)
    y = lag.resolve(["y"], signals[1:2])
    u = lag.resolve(["u"], np.zeros(1))
    with pytest.raises(ValueError, match="contiguous float64"):
        lag.resolve(["u", "T"], signals[::2])
    with pytest.raises(ComponentError, match="not instantiated"):
        lag.get(y, signals[1:2])
    lag.setup(0.0, 1.0)
    lag.exit_initialization()
    u.buffer[0] = 2.0
    lag.set(u, u.buffer)
    lag.do_step(0.0, 0.1)
    lag.get(y, y.buffer)
    assert signals[0] == signals[2] == 0.0 and 0.0 < signals[1] < 2.0
    out = np.zeros(1)
    lag.get(y, out)
    assert out[0] == signals[1]
    lag.set(u, np.array([0.0]))
    lag.get(u, out)
    assert out[0] == 0.0
    lag.terminate()
    with pytest.raises(ComponentError, match="lag' failed in fmi[23]DoStep.*not instantiated"):
        lag.do_step(0.1, 0.1)
