"""Time grid, initialisation, events, ended-early CSVs and reproducibility."""

import numpy as np
import pandas as pd
import pytest
from tests.engine.engine_models import Affine, FailsAt, Integrator, Source

from cosim.engine import (
    ComponentError, ConfigurationError, Connection, CsvWriter, Execution, GaussSeidel, Jacobi, Ramp, Recorder,
    SetValue, Statistics, System, Table,
)


def test_time_is_start_plus_k_times_h_without_drift():
    start, h, steps = 0.1, 1e-3, 100_000
    table = Table()
    execution = Execution(System([Source("s")], []), Jacobi(), h, start, start + steps * h,
                          observers=[Recorder(["s.y"], sinks=[table])])
    execution.run()
    k = np.arange(steps + 1)
    assert np.array_equal(table.times, start + k * h)
    accumulated = np.cumsum(np.full(steps, h)) + start  # what summing h would give
    assert not np.array_equal(accumulated, table.times[1:])
    assert table.times[-1] == start + steps * h


def test_initialisation_settles_a_chain_of_feedthrough_components():
    """c.y = 2*(b.y) = 2*(a.y + 1) with a.y = 3 before the first step, declared backwards."""
    a, b, c = (Affine("a", {"offset": 3.0, "slope": 0.0}), Affine("b", {"offset": 1.0}),
               Affine("c", {"slope": 2.0}))
    system = System([c, b, a], [Connection("a.y", "b.u"), Connection("b.y", "c.u")])
    table = Table()
    Execution(system, Jacobi(), 0.5, 0.0, 1.0,
              observers=[Recorder(["c.y"], sinks=[table])]).run()
    assert table.column("c.y")[0] == 8.0


def test_jacobi_uses_outputs_of_the_previous_point_and_gauss_seidel_the_newest():
    """Source y = t feeds an integrator; it sees y(t_k) (Jacobi) or y(t_k + h) (Gauss-Seidel)."""
    for algorithm, offset in ((Jacobi(), 0), (GaussSeidel(), 1)):
        system = System([Integrator("i"), Source("s")], [Connection("s.y", "i.u")])
        table = Table()
        Execution(system, algorithm, 0.25, 0.0, 1.0,
                  observers=[Recorder(["i.last_input"], sinks=[table])]).run()
        expected = [0.0] + [0.25 * (k + offset) for k in range(4)]
        assert table.column("i.last_input").tolist() == expected


def test_set_and_ramp_events_change_the_input_from_their_step_on():
    """Unconnected input set to 2 at t=0.3; connected input ramped 0 -> 1 over [0.5, 0.9]."""
    held, ramped, source = Integrator("held"), Integrator("ramped"), Source("s")
    system = System([held, ramped, source], [Connection("s.y", "ramped.u")])
    events = [SetValue(0.3, "held.u", 2.0), Ramp(0.5, 0.9, "ramped.u", 1.0, start_value=0.0)]
    table = Table()
    Execution(system, Jacobi(), 0.1, 0.0, 1.2, events=events,
              observers=[Recorder(["held.last_input", "ramped.last_input"], sinks=[table])]).run()
    step_start = np.round(np.arange(12) * 0.1, 12)
    # the value seen in the step starting at t_k is recorded at t_{k+1}
    seen_held = table.column("held.last_input")[1:]
    np.testing.assert_array_equal(seen_held, np.where(step_start >= 0.3 - 1e-12, 2.0, 0.0))
    seen_ramped = table.column("ramped.last_input")[1:]
    expected = np.where(step_start < 0.5 - 1e-12, step_start,  # driven by s.y = t
                        np.clip((step_start - 0.5) / 0.4, 0.0, 1.0))
    np.testing.assert_allclose(seen_ramped, expected, atol=1e-12)


@pytest.mark.parametrize("error, expected", [
    (RuntimeError("solver diverged"), ComponentError),
    (KeyboardInterrupt(), KeyboardInterrupt),
])
def test_a_failing_run_keeps_its_rows_and_says_it_ended_early(tmp_path, error, expected):
    path = tmp_path / "out.csv"
    failing = FailsAt("f", fail_time=0.5, error=error)
    system = System([Integrator("i"), failing], [Connection("f.y", "i.u")])
    execution = Execution(system, Jacobi(), 0.1, 0.0, 1.0,
                          observers=[Recorder(["f.y", "i.y"], sinks=[CsvWriter(path)])])
    with pytest.raises(expected) as raised:
        execution.run()
    if expected is ComponentError:
        assert raised.value.component == "f" and raised.value.time == 0.5
        assert "solver diverged" in str(raised.value)
    frame = pd.read_csv(path, comment="#")
    assert list(frame.columns) == ["time", "f.y", "i.y"]
    np.testing.assert_allclose(frame["time"], np.arange(6) * 0.1)
    np.testing.assert_allclose(frame["f.y"], np.arange(6) * 0.1)
    last_line = path.read_text().splitlines()[-1]
    assert last_line.startswith("# run ended early at t=0.5 s: ")
    assert type(error).__name__ in last_line


def test_two_runs_give_byte_identical_csvs(tmp_path):
    def run(path):
        source, integrator = Source("s", {"slope": 0.7}), Integrator("i")
        system = System([integrator, source], [Connection("s.y", "i.u")])
        Execution(system, GaussSeidel(extrapolation_order=2), 1e-3, 0.0, 1.0,
                  events=[Ramp(0.2, 0.4, "s.slope", 3.0)],
                  observers=[Recorder(["s.y", "i.y"], sinks=[CsvWriter(path)], every=7)]).run()
        return path.read_bytes()

    first, second = run(tmp_path / "a.csv"), run(tmp_path / "b.csv")
    assert first == second
    frame = pd.read_csv(tmp_path / "a.csv")
    assert frame["time"].iloc[-1] == 1.0 and len(frame) == 1 + 1000 // 7 + 1


def test_recorder_exposes_units_per_column():
    recorder = Recorder(["s.y", "i.y"], sinks=[Table()])
    system = System([Source("s"), Integrator("i")], [Connection("s.y", "i.u")])
    Execution(system, Jacobi(), 0.5, 0.0, 1.0, observers=[recorder]).run()
    assert recorder.units == {"time": "s", "s.y": "m/s", "i.y": "m"}


def test_progress_bar_counts_every_step_and_hides_when_asked(capsys):
    from cosim.engine import ProgressBar

    for disable, shown in ((False, True), (True, False)):
        Execution(System([Source("s")], []), Jacobi(), 0.25, 0.0, 1.0,
                  observers=[ProgressBar(disable=disable)]).run()
        assert ("4/4" in capsys.readouterr().err) is shown


def test_statistics_observer_agrees_with_the_recorded_samples():
    """Statistics of y = 2 t - 1 on [0, 1] (h = 0.1) and of a flag, against the same figures
    computed from a Recorder's table: extremes and their times, peak |y|, RMS with each sample
    held over its step (closed form sum_k y_k^2 h), time with y > 0.5 and with either of two
    flags set, a parameter read once; a flag group without variables is refused."""
    source = Source("s", {"slope": 2.0})
    shifted = Affine("a", {"offset": -1.0})
    system = System([source, shifted], [Connection("s.y", "a.u")])
    table = Table()
    stats = Statistics(["a.y"], flags={"high": ["a.y"], "either": ["s.y", "a.y"]}, constants=["a.offset"])
    Execution(system, GaussSeidel(), 0.1, 0.0, 1.0, observers=[Recorder(["a.y", "s.y"], sinks=[table]), stats]).run()
    t, y = table.times, table.column("a.y")
    result = stats.result()["a.y"]
    assert (result.minimum, result.time_of_minimum) == (y.min(), t[y.argmin()]) == (-1.0, 0.0)
    assert (result.maximum, result.time_of_maximum) == (y.max(), t[y.argmax()])
    assert result.peak == np.abs(y).max() == 1.0
    assert result.rms == pytest.approx(np.sqrt(np.sum(y[:-1] ** 2 * np.diff(t)) / 1.0), rel=1e-14)
    assert stats.duration == pytest.approx(1.0, rel=1e-14)
    assert stats.flag_times()["high"] == pytest.approx(np.sum(np.diff(t)[y[:-1] > 0.5]), rel=1e-12)
    either = (y[:-1] > 0.5) | (table.column("s.y")[:-1] > 0.5)
    assert stats.flag_times()["either"] == pytest.approx(np.sum(np.diff(t)[either]), rel=1e-12) == pytest.approx(0.7)
    assert stats.constants == {"a.offset": -1.0}
    with pytest.raises(ConfigurationError, match="flag group 'none' has no variables"):
        Statistics(["a.y"], flags={"none": []})
