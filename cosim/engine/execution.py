"""The execution owns simulation time: it sets up components, initialises, applies events
before each step, steps the coupling and notifies observers after each step.

Time is an integer count of ticks of the time base ``step_size``, and every time is
``start_time + k * step_size`` computed from that count k, never accumulated. A run takes
one of three step plans:

- fixed: every step is one tick (``step_size`` is the communication step);
- a given sequence (``step_sequence``): steps of whole numbers of ticks, in order;
- error-controlled (``Adaptive``): step doubling chooses each step, a power-of-two number
  of ticks, clipped to land on event times and the stop time. Observers are notified at
  the end of each accepted step (two communication steps of H/2, see ``Adaptive``).

If anything fails (or Ctrl-C), observers are told the run ended early, the coupling is
closed (its native worker stopped), the components are terminated and the exception is
re-raised. A component's request to terminate (``TerminationRequested``) is no failure: the
run ends cleanly at the last communication point every component reached (the start of the
step in which the request came) and the summary says who ended it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import repeat

import numpy as np

from .algorithm import Adaptive, Algorithm, Coupling, CouplingStatistics
from .errors import ConfigurationError, TerminationRequested
from .events import Event, EventSchedule
from .observers import Observer, RunInfo
from .system import System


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
    time (``end_time`` is then that time), else None."""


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
        if not step_size > 0:
            raise ConfigurationError(f"step size must be positive, not {step_size} s")
        steps = (stop_time - start_time) / step_size
        self.step_count = round(steps)
        """The run length in ticks of ``step_size``."""
        if self.step_count < 1 or abs(steps - self.step_count) > 1e-9 * max(1.0, steps):
            raise ConfigurationError(
                f"stop_time - start_time = {stop_time - start_time} s must be a positive "
                f"whole number of steps of {step_size} s"
            )
        self.system = system
        self.start_time = start_time
        self.step_size = step_size
        self._adaptive = algorithm if isinstance(algorithm, Adaptive) else None
        self._sequence: tuple[int, ...] | None = None
        if step_sequence is not None:
            self._sequence = self._check_sequence(step_sequence)
        if self._adaptive is not None:
            self._check_adaptive(system, self._adaptive)
            base = self._adaptive.base
        else:
            base = algorithm
        self.coupling = Coupling(system, base, step_size)
        self._events = EventSchedule(system, events, start_time, step_size, self.step_count)
        self._observers = tuple(observers)
        self._stop_time = stop_time
        self._counts = (self.step_count, self.step_count, 0, 0, 1, 1)

    def time(self, step: int) -> float:
        """Simulation time (s) after ``step`` ticks."""
        return self.start_time + step * self.step_size

    def run(self) -> RunSummary:
        """Run to the stop time; return what the coupling and the step control did."""
        components = self.system.components
        started: list = []
        notified: tuple[Observer, ...] = ()
        terminated: TerminationRequested | None = None
        self.time_reached = self.start_time  # s, the end of the last completed step (public: read after a failure)
        self._completed = 0  # communication steps completed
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
            try:
                if self._adaptive is not None:
                    self._adaptive_loop(self._adaptive)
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
        end_time = self.time(self.step_count) if terminated is None else self.time_reached
        for observer in self._observers:
            observer.simulation_finished(end_time)
        steps, accepted, rejected, over, smallest, largest = self._counts
        if terminated is not None:
            steps = self._completed
        return RunSummary(steps, end_time, self.coupling.statistics, accepted, rejected, over,
                          smallest * self.step_size, largest * self.step_size,
                          None if terminated is None else str(terminated))

    def _loop(self) -> None:
        """Fixed steps of one tick, or the given step sequence."""
        start, h = self.start_time, self.step_size
        coupling, observers = self.coupling, self._observers
        apply_events = None if self._events.empty else self._events.apply
        sequence = repeat(1, self.step_count) if self._sequence is None else self._sequence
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
            self._counts = (steps, steps, 0, 0, min(self._sequence), max(self._sequence))

    def _adaptive_loop(self, adaptive: Adaptive) -> None:
        """Step doubling on the tick grid; see ``Adaptive``."""
        start, base, total = self.start_time, self.step_size, self.step_count
        coupling, events, observers = self.coupling, self._events, self._observers
        components = self.system.components
        states: list = [None] * len(components)
        signals = coupling.signals
        probes = []
        for component, variable in map(self.system.variable, adaptive.watch):
            value = np.zeros(1)
            probes.append((component, component.resolve([variable.name], value), value))
        fine = np.zeros(len(signals) + len(probes))
        coarse, scale = np.zeros_like(fine), np.zeros_like(fine)
        atol, rtol = adaptive.tolerance, adaptive.relative_tolerance
        order = adaptive.order if adaptive.order is not None else (
            adaptive.base.extrapolation_order + 1)
        exponent = -1.0 / (order if adaptive.per_unit_step else order + 1)
        if adaptive.per_unit_step:
            atol, rtol = atol / total, rtol / total
        largest_h = self._power_of_two_ticks(adaptive.max_step, total)
        wanted = min(largest_h, self._power_of_two_ticks(adaptive.initial_step, largest_h))
        boundaries = (*events.boundaries, total)
        boundary = 0
        tick = index = 0
        accepted = rejected = over = 0
        smallest, largest = total, 0

        while tick < total:
            time = start + tick * base
            events.apply(tick, time, coupling)
            while boundaries[boundary] <= tick:
                boundary += 1
            room = boundaries[boundary] - tick
            h = wanted if wanted <= room else 1 << (room.bit_length() - 1)
            clipped = h < wanted
            if h == 1:
                coupling.step(index, time, 1)
                tick, index, smallest = tick + 1, index + 1, 1
                largest = max(largest, 1)
                self._notify(observers, tick, index)
                continue
            for position, component in enumerate(components):
                states[position] = component.get_state(states[position])
            coupling.save_history()
            while True:
                half = h >> 1
                coupling.step(index, time, h)
                self._measure(signals, probes, coarse)
                self._restore(components, states, coupling, events, tick, time)
                coupling.step(index, time, half)
                middle = tick + half
                events.apply(middle, start + middle * base, coupling)
                coupling.step(index + 1, start + middle * base, half)
                self._measure(signals, probes, fine)
                error = self._error_norm(fine, coarse, scale, atol, rtol)
                if adaptive.per_unit_step:
                    error /= h
                if error <= 1.0 or h == 2:
                    break
                rejected += 1
                factor = adaptive.safety * error ** exponent
                h = max(2, h >> max(1, min(4, -math.floor(math.log2(factor)))))
                self._restore(components, states, coupling, events, tick, time)
            accepted += 1
            if error > 1.0:
                over += 1
            tick, index = tick + h, index + 2
            smallest, largest = min(smallest, half), max(largest, half)
            factor = adaptive.safety * error ** exponent if error > 0.0 else 2.0
            proposed = h << 1 if factor >= 2.0 else (h if factor >= 1.0 else max(2, h >> 1))
            wanted = min(largest_h, max(proposed, wanted) if clipped and error <= 1.0
                         else proposed)
            self._notify(observers, tick, index)
        self._counts = (index, accepted, rejected, over, smallest, largest)

    def _notify(self, observers: tuple[Observer, ...], tick: int, index: int) -> None:
        time = self.start_time + tick * self.step_size
        self.time_reached, self._completed = time, index
        for observer in observers:
            observer.step_completed(tick, time)

    @staticmethod
    def _restore(components, states, coupling: Coupling, events: EventSchedule,
                 tick: int, time: float) -> None:
        for component, state in zip(components, states):
            component.set_state(state)
        coupling.restore_history()
        events.apply(tick, time, coupling)

    @staticmethod
    def _measure(signals: np.ndarray, probes: list, out: np.ndarray) -> None:
        """The exchanged outputs, then the watched outputs, into ``out``."""
        count = len(signals)
        out[:count] = signals
        for i, (component, handle, value) in enumerate(probes, start=count):
            component.get(handle, value)
            out[i] = value[0]

    @staticmethod
    def _error_norm(signals: np.ndarray, coarse: np.ndarray, scale: np.ndarray,
                    atol: float, rtol: float) -> float:
        """max |fine - coarse| / (atol + rtol * |fine|) over the exchanged outputs."""
        if not signals.size:
            return 0.0
        np.abs(signals, out=scale)
        scale *= rtol
        scale += atol
        np.subtract(signals, coarse, out=coarse)
        np.abs(coarse, out=coarse)
        coarse /= scale
        return float(coarse.max())

    def _power_of_two_ticks(self, step: float | None, default: int) -> int:
        """The largest power-of-two number of ticks (at least 2) not above ``step`` (s)."""
        ticks = default if step is None else math.floor(step / self.step_size * (1 + 1e-12))
        return 1 << max(1, ticks.bit_length() - 1) if ticks >= 2 else 2

    def _check_adaptive(self, system: System, adaptive: Adaptive) -> None:
        if self._sequence is not None:
            raise ConfigurationError("an adaptive run chooses its steps: give no step_sequence")
        if isinstance(adaptive.base, Adaptive):
            raise ConfigurationError("the base of an adaptive algorithm must be Jacobi or "
                                     "GaussSeidel")
        if not (adaptive.tolerance > 0 and adaptive.relative_tolerance >= 0):
            raise ConfigurationError(
                f"adaptive tolerance must be positive and relative_tolerance not negative, "
                f"not {adaptive.tolerance} and {adaptive.relative_tolerance}"
            )
        if not 0 < adaptive.safety <= 1:
            raise ConfigurationError(f"adaptive safety must be in (0, 1], not {adaptive.safety}")
        if adaptive.order is not None and adaptive.order < 1:
            raise ConfigurationError(f"adaptive order must be at least 1, not {adaptive.order}")
        for step, label in ((adaptive.max_step, "max_step"),
                            (adaptive.initial_step, "initial_step")):
            if step is not None and not step >= 2 * self.step_size:
                raise ConfigurationError(
                    f"adaptive {label} {step} s must be at least two steps of the time base "
                    f"{self.step_size} s"
                )
        for reference in adaptive.watch:
            system.variable(reference)
        for component in system.components:
            if not component.can_save_state:
                raise ConfigurationError(
                    f"adaptive communication steps need state saving (rollback), which "
                    f"component '{component.name}' cannot do"
                )

    def _check_sequence(self, sequence: Sequence[int]) -> tuple[int, ...]:
        steps = tuple(int(ticks) for ticks in sequence)
        if not steps or min(steps) < 1 or sum(steps) != self.step_count or any(
                s != t for s, t in zip(steps, sequence)):
            raise ConfigurationError(
                f"step_sequence must be positive whole numbers of steps of {self.step_size} s "
                f"summing to the run length of {self.step_count} steps"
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
