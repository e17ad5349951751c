"""Error-controlled communication steps: step doubling on the tick grid (``Adaptive``), an
algorithm of its own around a Jacobi or Gauss-Seidel coupling (after libcosim's
error-controlled algorithm).

From the saved states of every component, one step of H is taken, the states are restored
and two steps of H/2 are taken; the error estimate compares the exchanged (and watched)
outputs of the two. Accepted: the half steps are kept; rejected: components and exchange
history are restored and H shrinks. Steps are power-of-two numbers of ticks, clipped to
land on event times and on the stop time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .algorithm import Adaptive
from .coupling import Coupling
from .errors import ConfigurationError
from .events import EventSchedule
from .system import System
from .timebase import TimeBase


@dataclass(frozen=True)
class StepCounts:
    """What a step plan did: communication steps, accepted and rejected doubled steps,
    accepted ones above the tolerance, and the smallest/largest step (ticks)."""

    steps: int
    accepted: int
    rejected: int
    over_tolerance: int
    smallest: int
    largest: int


class StepDoubling:
    """The ``Adaptive`` algorithm on ``system`` over ``time_base`` (see module docstring)."""

    def __init__(self, adaptive: Adaptive, system: System, time_base: TimeBase) -> None:
        check(adaptive, system, time_base)
        self._adaptive, self._system, self._time_base = adaptive, system, time_base

    def run(self, coupling: Coupling, events: EventSchedule, notify: Callable[[int], None]) -> StepCounts:
        """Step from the start to the end of the time base; ``notify(tick)`` after each
        accepted step."""
        adaptive, time_base = self._adaptive, self._time_base
        start, base, total = time_base.start, time_base.tick, time_base.count
        components = self._system.components
        states: list = [None] * len(components)
        signals = coupling.signals
        probes = []
        for component, variable in map(self._system.variable, adaptive.watch):
            value = np.zeros(1)
            probes.append((component, component.resolve([variable.name], value), value))
        fine = np.zeros(len(signals) + len(probes))
        coarse, scale = np.zeros_like(fine), np.zeros_like(fine)
        atol, rtol = adaptive.absolute_tolerance, adaptive.relative_tolerance
        order = adaptive.order if adaptive.order is not None else (
            adaptive.base.extrapolation_order + 1)
        exponent = -1.0 / (order if adaptive.per_unit_step else order + 1)
        if adaptive.per_unit_step:
            atol, rtol = atol / total, rtol / total
        largest_h = _power_of_two_ticks(adaptive.max_step, base, total)
        wanted = min(largest_h, _power_of_two_ticks(adaptive.initial_step, base, largest_h))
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
                notify(tick)
                continue
            for position, component in enumerate(components):
                states[position] = component.get_state(states[position])
            coupling.save_history()
            while True:
                half = h >> 1
                coupling.step(index, time, h)
                _measure(signals, probes, coarse)
                _restore(components, states, coupling, events, tick, time)
                coupling.step(index, time, half)
                middle = tick + half
                events.apply(middle, start + middle * base, coupling)
                coupling.step(index + 1, start + middle * base, half)
                _measure(signals, probes, fine)
                error = _error_norm(fine, coarse, scale, atol, rtol)
                if adaptive.per_unit_step:
                    error /= h
                if error <= 1.0 or h == 2:
                    break
                rejected += 1
                factor = adaptive.safety * error ** exponent
                h = max(2, h >> max(1, min(4, -math.floor(math.log2(factor)))))
                _restore(components, states, coupling, events, tick, time)
            accepted += 1
            if error > 1.0:
                over += 1
            tick, index = tick + h, index + 2
            smallest, largest = min(smallest, half), max(largest, half)
            factor = adaptive.safety * error ** exponent if error > 0.0 else 2.0
            proposed = h << 1 if factor >= 2.0 else (h if factor >= 1.0 else max(2, h >> 1))
            wanted = min(largest_h, max(proposed, wanted) if clipped and error <= 1.0
                         else proposed)
            notify(tick)
        return StepCounts(index, accepted, rejected, over, smallest, largest)


def check(adaptive: Adaptive, system: System, time_base: TimeBase) -> None:
    """Raise ConfigurationError for settings the step doubling cannot run with."""
    if isinstance(adaptive.base, Adaptive):
        raise ConfigurationError("the base of an adaptive algorithm must be Jacobi or GaussSeidel")
    if not (adaptive.absolute_tolerance > 0 and adaptive.relative_tolerance >= 0):
        raise ConfigurationError(
            f"adaptive absolute_tolerance must be positive and relative_tolerance not negative, "
            f"not {adaptive.absolute_tolerance} and {adaptive.relative_tolerance}"
        )
    if not 0 < adaptive.safety <= 1:
        raise ConfigurationError(f"adaptive safety must be in (0, 1], not {adaptive.safety}")
    if adaptive.order is not None and adaptive.order < 1:
        raise ConfigurationError(f"adaptive order must be at least 1, not {adaptive.order}")
    for step, label in ((adaptive.max_step, "max_step"), (adaptive.initial_step, "initial_step")):
        if step is not None and not step >= 2 * time_base.tick:
            raise ConfigurationError(
                f"adaptive {label} {step} s must be at least two steps of the time base {time_base.tick} s"
            )
    for reference in adaptive.watch:
        system.variable(reference)
    for component in system.components:
        if not component.can_save_state:
            raise ConfigurationError(
                f"adaptive communication steps need state saving (rollback), which "
                f"component '{component.name}' cannot do"
            )


def _restore(components, states, coupling: Coupling, events: EventSchedule, tick: int, time: float) -> None:
    for component, state in zip(components, states):
        component.set_state(state)
    coupling.restore_history()
    events.apply(tick, time, coupling)


def _measure(signals: np.ndarray, probes: list, out: np.ndarray) -> None:
    """The exchanged outputs, then the watched outputs, into ``out``."""
    count = len(signals)
    out[:count] = signals
    for i, (component, handle, value) in enumerate(probes, start=count):
        component.get(handle, value)
        out[i] = value[0]


def _error_norm(signals: np.ndarray, coarse: np.ndarray, scale: np.ndarray, atol: float, rtol: float) -> float:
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


def _power_of_two_ticks(step: float | None, tick: float, default: int) -> int:
    """The largest power-of-two number of ticks (at least 2) not above ``step`` (s)."""
    ticks = default if step is None else math.floor(step / tick * (1 + 1e-12))
    return 1 << max(1, ticks.bit_length() - 1) if ticks >= 2 else 2
