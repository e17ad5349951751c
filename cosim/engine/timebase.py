"""The run's time grid, owned by one object: t_k = start + k * tick (s), k = 0 .. count.

Time is an integer count of ticks (as in libcosim), so it never drifts; every other part of
the engine (the coupling, the events, the observers) reads this one ``TimeBase``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ConfigurationError


@dataclass(frozen=True)
class TimeBase:
    """``tick`` (s): the communication step of a fixed-step run, or the unit every step is a
    whole number of; ``count``: the run length in ticks, from ``start`` (s)."""

    start: float
    tick: float
    count: int

    @classmethod
    def spanning(cls, start: float, stop: float, tick: float) -> TimeBase:
        """The grid from ``start`` to ``stop`` (s), which must be a whole number of ``tick``s."""
        if not tick > 0:
            raise ConfigurationError(f"step size must be positive, not {tick} s")
        steps = (stop - start) / tick
        count = round(steps) if math.isfinite(steps) else 0
        if count < 1 or abs(steps - count) > 1e-9 * max(1.0, steps):
            raise ConfigurationError(
                f"stop_time - start_time = {stop - start} s must be a positive "
                f"whole number of steps of {tick} s"
            )
        return cls(start, tick, count)

    @property
    def stop(self) -> float:
        return self.time(self.count)

    def time(self, tick: int) -> float:
        """Simulation time (s) after ``tick`` ticks."""
        return self.start + tick * self.tick

    def first_tick_at(self, time: float) -> int:
        """The first tick at or after ``time`` (s) (a time within 1e-9 tick of a tick is on it)."""
        ticks = (time - self.start) / self.tick
        nearest = round(ticks)
        return nearest if abs(ticks - nearest) <= 1e-9 * max(1.0, abs(ticks)) else math.ceil(ticks)
