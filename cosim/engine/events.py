"""Scenario events: set or ramp an input or parameter from a given time on.

Like libcosim's override, an event on a connected input takes that input over: from the
event's step on, the connection no longer drives it. Times are counted in ticks of the time
base (the fixed step, or the base of a variable-step run). An event applies before the first
step that starts at or after its time (rounded up to a tick if it is off the grid). A ramp
holds its value during a step, taking the value at the step start.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .component import Component
from .errors import ConfigurationError
from .system import System, VariableRef
from .timebase import TimeBase
from .variables import Causality

if TYPE_CHECKING:
    from .coupling import Coupling


@dataclass(frozen=True)
class SetValue:
    """Hold ``variable`` ("component.variable") at ``value`` from ``time`` (s) on."""

    time: float
    variable: str
    value: float


@dataclass(frozen=True)
class Ramp:
    """Move ``variable`` linearly to ``end_value`` between ``start_time`` and ``end_time`` (s).

    It starts from ``start_value``, or from the variable's value at ``start_time`` if None,
    and holds ``end_value`` afterwards.
    """

    start_time: float
    end_time: float
    variable: str
    end_value: float
    start_value: float | None = None


Event = SetValue | Ramp


@dataclass(eq=False)
class _Target:
    component: Component
    position: int
    variable: str
    handle: object
    value: np.ndarray

    @property
    def key(self) -> tuple[int, str]:
        return self.position, self.variable


@dataclass(eq=False)
class _ActiveRamp:
    event: Ramp
    target: _Target
    start_value: float
    last_step: int


class EventSchedule:
    """The events of one run, turned into ticks of the time base and resolved handles."""

    def __init__(self, system: System, events: Sequence[Event], time_base: TimeBase) -> None:
        self._first_step_at = time_base.first_tick_at
        step_count = time_base.count
        self._pending: list[tuple[int, int, Event, _Target]] = []
        for number, event in enumerate(events):
            begin = event.time if isinstance(event, SetValue) else event.start_time
            if isinstance(event, Ramp) and not event.end_time > event.start_time:
                raise ConfigurationError(
                    f"ramp of '{event.variable}': end_time {event.end_time} s must be after "
                    f"start_time {event.start_time} s"
                )
            step = self._first_step_at(begin)
            if not 0 <= step < step_count:
                raise ConfigurationError(
                    f"event on '{event.variable}' at t={begin} s lies outside the run"
                )
            self._pending.append((step, number, event, self._target(system, event.variable)))
        self._pending.sort(key=lambda item: (item[0], item[1]))
        self._next = 0
        self._ramps: list[_ActiveRamp] = []
        ends = [self._first_step_at(e.end_time) for e in events if isinstance(e, Ramp)]
        self.boundaries: tuple[int, ...] = tuple(sorted(
            {item[0] for item in self._pending} | {t for t in ends if t < step_count}
        ))
        """Ticks at which an event starts or a ramp ends (a variable step lands on them)."""
        self.empty = not self._pending
        """True if the run has no events (``apply`` never does anything)."""

    def apply(self, step: int, time: float, coupling: Coupling) -> None:
        """Apply the events due before the step starting at tick ``step``, time ``time`` (s).

        Calling it again at the same tick only rewrites the ramps' values.
        """
        pending = self._pending
        while self._next < len(pending) and pending[self._next][0] <= step:
            _, _, event, target = pending[self._next]
            self._next += 1
            coupling.disconnect(target.position, target.variable)
            if isinstance(event, SetValue):
                self._ramps = [r for r in self._ramps if r.target.key != target.key]
                self._write(target, event.value)
            else:
                self._start_ramp(event, target)
        if self._ramps:
            self._advance_ramps(step, time)

    def position(self) -> tuple:
        """Where the schedule stands (the events applied, the ramps running), for `rewind`."""
        return self._next, tuple(self._ramps)

    def rewind(self, position: tuple) -> None:
        """Go back to a `position` (when a component that applies its own events is restored)."""
        self._next, ramps = position
        self._ramps = list(ramps)

    def _start_ramp(self, event: Ramp, target: _Target) -> None:
        if event.start_value is None:
            target.component.get(target.handle, target.value)
            start_value = float(target.value[0])
        else:
            start_value = event.start_value
        self._ramps = [r for r in self._ramps if r.target.key != target.key]
        self._ramps.append(
            _ActiveRamp(event, target, start_value, self._first_step_at(event.end_time))
        )

    def _advance_ramps(self, step: int, time: float) -> None:
        finished = []
        for ramp in self._ramps:
            event = ramp.event
            if step >= ramp.last_step:
                self._write(ramp.target, event.end_value)
                finished.append(ramp)
                continue
            fraction = (time - event.start_time) / (event.end_time - event.start_time)
            self._write(ramp.target, ramp.start_value + (event.end_value - ramp.start_value) * fraction)
        if finished:
            self._ramps = [r for r in self._ramps if r not in finished]

    @staticmethod
    def _write(target: _Target, value: float) -> None:
        target.value[0] = value
        target.component.set(target.handle, target.value)

    @staticmethod
    def _target(system: System, reference: str) -> _Target:
        component, variable = system.variable(reference)
        if variable.causality not in (Causality.INPUT, Causality.PARAMETER):
            raise ConfigurationError(
                f"event target '{reference}' is {variable.causality.value}; "
                "only inputs and parameters can be set"
            )
        if not variable.changeable:
            raise ConfigurationError(
                f"event target '{reference}' is a {variable.variability.value} parameter: it cannot "
                "change after initialisation (give it as a start value instead)"
            )
        position = system.position(VariableRef.parse(reference).component)
        value = np.zeros(1)
        return _Target(component, position, variable.name,
                       component.resolve([variable.name], value), value)
