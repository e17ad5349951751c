"""The execution owns simulation time: it sets up components, initialises, applies events
before each step, steps the coupling and notifies observers after each step.

Time is ``start_time + k * step_size`` computed from the integer step count k, never
accumulated. If anything fails (or Ctrl-C), observers are told the run ended early, the
components are terminated and the exception is re-raised.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from .algorithm import Algorithm, Coupling, CouplingStatistics
from .errors import ConfigurationError
from .events import Event, EventSchedule
from .observers import Observer, RunInfo
from .system import System


@dataclass(frozen=True)
class RunSummary:
    """Outcome of a completed run (times in s)."""

    steps: int
    end_time: float
    coupling: CouplingStatistics


class Execution:
    """A run of ``system`` with ``algorithm`` at a fixed communication step (s)."""

    def __init__(
        self,
        system: System,
        algorithm: Algorithm,
        step_size: float,
        start_time: float,
        stop_time: float,
        events: Sequence[Event] = (),
        observers: Sequence[Observer] = (),
    ) -> None:
        if not step_size > 0:
            raise ConfigurationError(f"step size must be positive, not {step_size} s")
        steps = (stop_time - start_time) / step_size
        self.step_count = round(steps)
        if self.step_count < 1 or abs(steps - self.step_count) > 1e-9 * max(1.0, steps):
            raise ConfigurationError(
                f"stop_time - start_time = {stop_time - start_time} s must be a positive "
                f"whole number of steps of {step_size} s"
            )
        self.system = system
        self.start_time = start_time
        self.step_size = step_size
        self.coupling = Coupling(system, algorithm, step_size)
        self._events = EventSchedule(system, events, start_time, step_size, self.step_count)
        self._observers = tuple(observers)
        self._stop_time = stop_time

    def time(self, step: int) -> float:
        """Simulation time (s) after ``step`` steps."""
        return self.start_time + step * self.step_size

    def run(self) -> RunSummary:
        """Run to the stop time; return what the coupling did."""
        components = self.system.components
        started: list = []
        notified: tuple[Observer, ...] = ()
        self._time_reached = self.start_time
        try:
            for component in components:
                component.setup(self.start_time, self._stop_time)
                started.append(component)
            self.coupling.initialize()
            for component in components:
                component.exit_initialization()
            run = RunInfo(self.system, self.start_time, self.step_size, self.step_count)
            for observer in self._observers:
                observer.simulation_started(run)
                notified += (observer,)
            for observer in self._observers:
                observer.step_completed(0, self.start_time)
            self._loop()
        except BaseException as error:
            time = self._time_reached
            reason = f"{type(error).__name__}: {error}"
            for observer in notified:
                observer.simulation_aborted(time, reason)
            self._terminate(started, quiet=True)
            raise
        self._terminate(started, quiet=False)
        end_time = self.time(self.step_count)
        for observer in self._observers:
            observer.simulation_finished(end_time)
        return RunSummary(self.step_count, end_time, self.coupling.statistics)

    def _loop(self) -> None:
        start, h = self.start_time, self.step_size
        coupling, events, observers = self.coupling, self._events, self._observers
        for step in range(self.step_count):
            time = start + step * h
            events.apply(step, time, coupling)
            coupling.step(step, time)
            time = start + (step + 1) * h
            self._time_reached = time
            for observer in observers:
                observer.step_completed(step + 1, time)

    @staticmethod
    def _terminate(components: list, quiet: bool) -> None:
        for component in components:
            try:
                component.terminate()
            except Exception:
                if not quiet:
                    raise
