"""The execution owns simulation time: it sets up components, initialises, applies events
before each step, steps the coupling and notifies observers after each step.

Time is an integer count of ticks of the run's one ``TimeBase`` (``step_size``), and every
time is ``start_time + k * step_size`` computed from that count k, never accumulated. A run
takes one of three step plans:

- fixed: every step is one tick (``step_size`` is the communication step);
- a given sequence (``step_sequence``): steps of whole numbers of ticks, in order;
- error-controlled (``Adaptive``, run by ``adaptive.StepDoubling``): each step a
  power-of-two number of ticks, clipped to land on event times and the stop time. Observers
  are notified at the end of each accepted step (two communication steps of H/2).

If anything fails (or Ctrl-C), observers are told the run ended early, the coupling is
closed (its native worker stopped), the components are terminated and the exception is
re-raised. A component's request to terminate (``TerminationRequested``) is no failure: the
run ends cleanly at the last communication point every component reached (the start of the
step in which the request came) and the summary says who ended it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import repeat

from .adaptive import StepCounts, StepDoubling
from .algorithm import Adaptive, Algorithm, CouplingStatistics
from .coupling import coupling
from .errors import ConfigurationError, TerminationRequested
from .events import Event, EventSchedule
from .observers import Observer, RunInfo, Sampler
from .system import System
from .timebase import TimeBase


@dataclass(frozen=True)
class RunSummary:
    """Outcome of a completed run (times in s).

    ``steps`` counts the communication steps of the result. In an adaptive run each
    accepted step is two of them (and a step of one tick, forced by an event time or the
    stop time at an odd tick, is one, taken without an error estimate);
    ``rejected_steps`` were restored and retried smaller, and ``steps_over_tolerance``
    were accepted at the smallest step with an estimate above the tolerance.
    ``smallest_step`` and ``largest_step`` are communication steps (s).
    """

    steps: int
    end_time: float
    coupling: CouplingStatistics
    accepted_steps: int = 0
    rejected_steps: int = 0
    steps_over_tolerance: int = 0
    smallest_step: float = 0.0
    largest_step: float = 0.0
    terminated: str | None = None
    """"terminated by <component> at t=... s" if a component ended the run before the stop
    time (``end_time`` is then that time and ``steps`` the steps completed, accepted ones in
    an adaptive run), else None."""


class Execution:
    """A run of ``system`` with ``algorithm`` from ``start_time`` to ``stop_time`` (s).

    ``step_size`` (s) is the communication step, or with ``step_sequence`` (whole numbers
    of ticks summing to the run length) or an ``Adaptive`` algorithm the time base that
    steps are counted in. The run length must be a whole number of ``step_size``.
    """

    def __init__(
        self,
        system: System,
        algorithm: Algorithm,
        step_size: float,
        start_time: float,
        stop_time: float,
        events: Sequence[Event] = (),
        observers: Sequence[Observer] = (),
        step_sequence: Sequence[int] | None = None,
    ) -> None:
        self.time_base = TimeBase.spanning(start_time, stop_time, step_size)
        self.system = system
        self._sequence: tuple[int, ...] | None = None
        self._doubling: StepDoubling | None = None
        if isinstance(algorithm, Adaptive):
            if step_sequence is not None:
                raise ConfigurationError("an adaptive run chooses its steps: give no step_sequence")
            self._doubling = StepDoubling(algorithm, system, self.time_base)
            algorithm = algorithm.base
        elif step_sequence is not None:
            self._sequence = self._check_sequence(step_sequence)
        self.coupling = coupling(system, algorithm, step_size)
        self._events = EventSchedule(system, events, self.time_base)
        self._observers = tuple(observers)
        count = self.time_base.count
        self._counts = StepCounts(count, count, 0, 0, 1, 1)

    @property
    def step_count(self) -> int:
        """The run length in ticks of ``step_size``."""
        return self.time_base.count

    def time(self, step: int) -> float:
        """Simulation time (s) after ``step`` ticks."""
        return self.time_base.time(step)

    def run(self) -> RunSummary:
        """Run to the stop time; return what the coupling and the step control did."""
        components = self.system.components
        time_base = self.time_base
        started: list = []
        notified: tuple[Observer, ...] = ()
        terminated: TerminationRequested | None = None
        self.time_reached = time_base.start  # s, the end of the last completed step (public: read after a failure)
        self._completed = 0  # steps completed (accepted ones in an adaptive run)
        try:
            for component in components:
                component.setup(time_base.start, time_base.stop)
                started.append(component)
            self.coupling.initialize()
            for component in components:
                component.exit_initialization()
            run = RunInfo(self.system, time_base.start, time_base.tick, time_base.count, Sampler(self.system))
            for observer in self._observers:
                observer.simulation_started(run)
                notified += (observer,)
            for observer in self._observers:
                observer.step_completed(0, time_base.start)
            try:
                if self._doubling is not None:
                    self._counts = self._doubling.run(self.coupling, self._events, self._notify)
                else:
                    self._loop()
            except TerminationRequested as request:
                terminated = request
        except BaseException as error:
            time = self.time_reached
            reason = f"{type(error).__name__}: {error}"
            for observer in notified:
                observer.simulation_aborted(time, reason)
            self.coupling.close()
            self._terminate(started, quiet=True)
            raise
        self.coupling.close()
        self._terminate(started, quiet=False)
        end_time = time_base.stop if terminated is None else self.time_reached
        for observer in self._observers:
            observer.simulation_finished(end_time)
        c = self._counts
        return RunSummary(c.steps if terminated is None else self._completed, end_time, self.coupling.statistics,
                          c.accepted, c.rejected, c.over_tolerance, c.smallest * time_base.tick,
                          c.largest * time_base.tick, None if terminated is None else str(terminated))

    def _loop(self) -> None:
        """Fixed steps of one tick, or the given step sequence."""
        start, h = self.time_base.start, self.time_base.tick
        coupling, observers = self.coupling, self._observers
        apply_events = None if self._events.empty else self._events.apply
        sequence = repeat(1, self.time_base.count) if self._sequence is None else self._sequence
        tick = 0
        for index, ticks in enumerate(sequence):
            time = start + tick * h
            if apply_events is not None:
                apply_events(tick, time, coupling)
            coupling.step(index, time, ticks)
            tick += ticks
            time = start + tick * h
            self.time_reached, self._completed = time, index + 1
            if observers:
                for observer in observers:
                    observer.step_completed(tick, time)
        if self._sequence is not None:
            steps = len(self._sequence)
            self._counts = StepCounts(steps, steps, 0, 0, min(self._sequence), max(self._sequence))

    def _notify(self, tick: int) -> None:
        time = self.time_base.time(tick)
        self.time_reached = time
        self._completed += 1
        for observer in self._observers:
            observer.step_completed(tick, time)

    def _check_sequence(self, sequence: Sequence[int]) -> tuple[int, ...]:
        steps = tuple(int(ticks) for ticks in sequence)
        if not steps or min(steps) < 1 or sum(steps) != self.time_base.count or any(
                s != t for s, t in zip(steps, sequence)):
            raise ConfigurationError(
                f"step_sequence must be positive whole numbers of steps of {self.time_base.tick} s "
                f"summing to the run length of {self.time_base.count} steps"
            )
        return steps

    @staticmethod
    def _terminate(components: list, quiet: bool) -> None:
        for component in components:
            try:
                component.terminate()
            except Exception:
                if not quiet:
                    raise
