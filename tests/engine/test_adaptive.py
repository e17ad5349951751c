"""Error-controlled communication steps (``Adaptive``: step doubling with rollback).

The test problem is the coupled linear ODE x' = -a x + b y, y' = c x - d y split into two
exactly solved components (``LinearState``), with a = 10, d = 0.1 and x(0) = 1, y(0) = 0:
eigenvalues -9.95 and -0.15, so the exchanged signals have a fast transient at first and
change slowly later. The reference is the matrix-exponential solution.
"""

import numpy as np
import pytest
from tests.engine.engine_models import Integrator, LinearState, Source

from cosim.engine import (
    Adaptive, ConfigurationError, Connection, CsvWriter, Execution, GaussSeidel, Jacobi,
    PythonComponent, Ramp, Recorder, SetValue, System, Table,
)

A, B, C, D = 10.0, 1.0, -0.5, 0.1
X0, Y0 = 1.0, 0.0
STOP = 5.0
BASE = STOP / 2**16


class CountingState(LinearState):
    """A LinearState that counts its do_step calls (including rejected attempts)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.do_steps = 0

    def do_step(self, time, step_size):
        self.do_steps += 1
        super().do_step(time, step_size)


def exact(times):
    eigenvalues, vectors = np.linalg.eig(np.array([[-A, B], [C, -D]]))
    weights = np.linalg.solve(vectors, [X0, Y0])
    return (vectors @ (weights[:, None] * np.exp(np.outer(eigenvalues, times)))).real.T


def pair(events=(), extra=()):
    x = CountingState("x", {"decay": A, "gain": B, "x": X0})
    y = CountingState("y", {"decay": D, "gain": C, "x": Y0})
    return System([x, y, *extra], [Connection("x.x", "y.u"), Connection("y.x", "x.u")])


def run(algorithm, step_size, step_sequence=None, events=(), variables=("x.x", "y.x"),
        extra=(), every=1):
    system = pair(extra=extra)
    table = Table()
    summary = Execution(system, algorithm, step_size, 0.0, STOP, events=events,
                        observers=[Recorder(list(variables), sinks=[table], every=every)],
                        step_sequence=step_sequence).run()
    return table, summary, system.components[0].do_steps


def accepted_sequence(times, base):
    """The communication steps (in ticks) of an adaptive run recorded at its accepted steps:
    each accepted step of H ticks is two steps of H/2, a one-tick step is one."""
    ticks = np.diff(np.round(np.asarray(times) / base).astype(int))
    sequence = []
    for h in ticks.tolist():
        sequence += [h // 2, h // 2] if h > 1 else [1]
    return sequence


def global_error(table):
    return float(np.max(np.abs(table.values - exact(table.times))))


@pytest.mark.parametrize("base, tolerance", [
    (Jacobi(), 1e-3),
    (GaussSeidel(extrapolation_order=1), 1e-4),
], ids=["jacobi-hold", "gauss-seidel-linear"])
def test_adaptive_meets_its_tolerance_with_fewer_steps_than_the_fixed_step(base, tolerance):
    """Global error (every communication point) <= tolerance, and fewer communication steps
    and fewer component steps (H and H/2 attempts, rejections included) than the largest
    fixed step 5/4 * 2**-k s with at most the same global error."""
    table, summary, work = run(Adaptive(base, absolute_tolerance=tolerance), BASE)
    sequence = accepted_sequence(table.times, BASE)
    assert summary.steps == len(sequence)
    every_point, _, _ = run(base, BASE, step_sequence=sequence)
    error = global_error(every_point)
    assert error <= tolerance

    h = STOP / 4
    while True:
        fixed, fixed_summary, fixed_work = run(base, h)
        if global_error(fixed) <= error:
            break
        h /= 2
    assert summary.steps * 4 < fixed_summary.steps
    assert work * 2 < fixed_work
    assert summary.smallest_step < summary.largest_step
    # measured: Jacobi 1990 steps (2997 do_step calls) vs 16384 fixed (h = 3.05e-4 s),
    # error 8.5e-5; Gauss-Seidel 286 (438) vs 2048 (h = 2.44e-3 s), error 2.5e-6


@pytest.mark.parametrize("base", [Jacobi(), GaussSeidel(extrapolation_order=1),
                                  Jacobi(extrapolation_order=2)],
                         ids=["jacobi-hold", "gauss-seidel-linear", "jacobi-quadratic"])
def test_rejected_steps_leave_no_trace(base):
    """A first step of the whole run is rejected several times; the result equals, bit for
    bit, a run that takes the accepted communication steps as a fixed sequence."""
    adaptive = Adaptive(base, absolute_tolerance=1e-4, initial_step=STOP)
    table, summary, _ = run(adaptive, BASE)
    assert summary.rejected_steps >= 3
    sequence = accepted_sequence(table.times, BASE)
    replay, replay_summary, _ = run(base, BASE, step_sequence=sequence)
    accepted = np.isin(replay.times, table.times)
    assert accepted.sum() == len(table.times)
    assert np.array_equal(replay.times[accepted], table.times)
    assert np.array_equal(replay.values[accepted], table.values)
    assert replay_summary.steps == summary.steps


def test_adaptive_ends_at_stop_time_and_lands_on_event_times():
    """A gain change at an odd tick (a one-tick step is needed to land on it), a ramp of an
    integrator's input and a stop time that is not a power-of-two multiple of the base."""
    base = 2.0**-12
    odd = 1.0 + 37 * base
    events = [SetValue(odd, "x.gain", 0.5), Ramp(2.5, 3.25, "i.u", 1.0, start_value=0.0)]
    integrator = Integrator("i")
    system = pair(extra=(integrator,))
    table = Table()
    stop = 4.0 + 3 * base
    summary = Execution(system, Adaptive(Jacobi(), absolute_tolerance=1e-3), base, 0.0, stop,
                        events=events,
                        observers=[Recorder(["x.x", "i.last_input"], sinks=[table])]).run()
    times = table.times
    assert times[-1] == stop == summary.end_time
    assert odd in times and 2.5 in times and 3.25 in times
    assert summary.smallest_step == base
    ticks = np.round(times / base).astype(int)
    assert np.array_equal(times, ticks * base)
    # the input seen in the last communication step of each accepted step (its second
    # half, which starts at the midpoint, or the whole step if it is one tick long)
    lengths = np.diff(ticks)
    last_start = (ticks[:-1] + np.where(lengths > 1, lengths // 2, 0)) * base
    expected = np.clip((last_start - 2.5) / 0.75, 0.0, 1.0)
    np.testing.assert_allclose(table.column("i.last_input")[1:], expected, rtol=0, atol=1e-15)
    # the gain change shows: the replay without it differs only from the event time on
    replay = Table()
    Execution(pair(extra=(Integrator("i"),)), Jacobi(), base, 0.0, stop, events=events[1:],
              step_sequence=accepted_sequence(times, base),
              observers=[Recorder(["x.x"], sinks=[replay])]).run()
    before = replay.times <= odd
    kept = np.isin(replay.times, times)
    assert np.array_equal(replay.column("x.x")[before & kept], table.column("x.x")[times <= odd])
    assert not np.array_equal(replay.values[-1], table.values[-1, :1])


class NoState(PythonComponent):
    can_save_state = False


def test_a_component_without_state_saving_is_a_clear_error():
    system = System([Source("s"), NoState("frozen")], [])
    with pytest.raises(ConfigurationError, match="component 'frozen' cannot do"):
        Execution(system, Adaptive(Jacobi()), 0.01, 0.0, 1.0)


@pytest.mark.parametrize("options, message", [
    (dict(absolute_tolerance=0.0), "absolute_tolerance must be positive"),
    (dict(max_step=0.01), "max_step 0.01 s must be at least two steps"),
    (dict(safety=1.5), "safety must be in"),
])
def test_adaptive_options_are_checked(options, message):
    with pytest.raises(ConfigurationError, match=message):
        Execution(pair(), Adaptive(Jacobi(), **options), 0.01, 0.0, 1.0)


def test_a_step_sequence_must_cover_the_run():
    with pytest.raises(ConfigurationError, match="summing to the run length of 100 steps"):
        Execution(pair(), Jacobi(), 0.01, 0.0, 1.0, step_sequence=[50, 49])


def test_recorder_every_n_records_every_nth_accepted_step_and_the_last(tmp_path):
    all_steps, _, _ = run(Adaptive(Jacobi(), absolute_tolerance=1e-3), BASE)
    third, summary, _ = run(Adaptive(Jacobi(), absolute_tolerance=1e-3), BASE, every=3)
    expected = np.concatenate((all_steps.times[::3], all_steps.times[-1:]))
    assert np.array_equal(third.times, expected if len(all_steps.times) % 3 != 1
                          else all_steps.times[::3])
    assert third.times[-1] == STOP
    # and a CSV of an adaptive run is reproducible
    def csv(path):
        Execution(pair(), Adaptive(GaussSeidel(extrapolation_order=1), absolute_tolerance=1e-4), BASE,
                  0.0, STOP, observers=[Recorder(["x.x", "y.x"], sinks=[CsvWriter(path)])]).run()
        return path.read_bytes()
    assert csv(tmp_path / "a.csv") == csv(tmp_path / "b.csv")


def test_max_step_bounds_the_steps_and_the_summary_reports_them():
    table, summary, _ = run(Adaptive(Jacobi(), absolute_tolerance=1e-2, max_step=0.1), BASE)
    largest = np.max(np.diff(table.times))
    assert largest <= 0.1 and summary.largest_step == largest / 2
    assert summary.accepted_steps == len(table.times) - 1
    assert summary.steps_over_tolerance == 0
