"""Observers: notified by the execution after each step; they never sit in stepping code.

``Recorder`` samples chosen variables every n completed steps and hands rows to sinks (``CsvWriter``,
``Table``); ``Statistics`` accumulates extremes, RMS and time with flags set without
keeping samples; ``ProgressBar`` shows progress with tqdm.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TextIO

import numpy as np
from tqdm import tqdm

from .errors import ConfigurationError
from .system import System, VariableRef


@dataclass(frozen=True)
class RunInfo:
    """What observers learn when a run starts (times in s).

    ``step_size`` is the time base and ``step_count`` the run length in its ticks; in a
    fixed-step run they are the step and the number of steps.
    """

    system: System
    start_time: float
    step_size: float
    step_count: int


class Observer(Protocol):
    """Receives the execution's notifications.

    ``step_completed(step, time)`` comes after the initialisation (step 0) and after each
    completed (accepted) step; ``step`` is the time reached in ticks of ``RunInfo.step_size``,
    which in a fixed-step run is the number of completed steps.
    """

    def simulation_started(self, run: RunInfo) -> None: ...

    def step_completed(self, step: int, time: float) -> None: ...

    def simulation_finished(self, time: float) -> None: ...

    def simulation_aborted(self, time: float, reason: str) -> None: ...


class Sink(Protocol):
    """Destination of recorded rows ``[time, value, ...]``."""

    def begin(self, columns: tuple[str, ...]) -> None: ...

    def write(self, row: np.ndarray) -> None: ...

    def finish(self) -> None: ...

    def abort(self, time: float, reason: str) -> None: ...


@dataclass(eq=False)
class _Probe:
    """The recorded variables of one component and where they go in the row."""

    component: object
    handle: object
    values: np.ndarray
    columns: np.ndarray


def _probes(system: System, variables: Sequence[str], first_column: int = 0) -> list[_Probe]:
    """Probes reading ``variables`` ("component.variable") into the columns ``first_column``,
    ``first_column + 1``, ... of a row, one probe (one get call) per component."""
    grouped: dict[str, list[tuple[int, str]]] = {}
    for column, reference in enumerate(variables, start=first_column):
        _, variable = system.variable(reference)
        grouped.setdefault(VariableRef.parse(reference).component, []).append((column, variable.name))
    probes = []
    for name, entries in grouped.items():
        component = system.components[system.position(name)]
        values = np.zeros(len(entries))
        probes.append(_Probe(
            component=component,
            handle=component.resolve([variable for _, variable in entries], values),
            values=values,
            columns=np.array([column for column, _ in entries], dtype=np.intp),
        ))
    return probes


def _read(probes: list[_Probe], row: np.ndarray) -> None:
    for probe in probes:
        probe.component.get(probe.handle, probe.values)
        row[probe.columns] = probe.values


class Recorder:
    """Samples ``variables`` ("component.variable") after every ``every``-th completed step.

    Steps are counted as they are notified, so a variable-step run records every
    ``every``-th accepted step. The initial values and the final step are always recorded.
    """

    def __init__(self, variables: Sequence[str], sinks: Sequence[Sink], every: int = 1) -> None:
        if every < 1:
            raise ConfigurationError(f"recording interval must be at least 1 step, not {every}")
        self.variables = tuple(variables)
        self.columns = ("time", *self.variables)
        self.units: dict[str, str] = {}
        self._sinks = tuple(sinks)
        self._every = every
        self._probes: list[_Probe] = []
        self._row = np.zeros(len(self.columns))
        self._last_step = 0
        self._count = 0

    def simulation_started(self, run: RunInfo) -> None:
        self.units = {"time": "s"}
        for reference in self.variables:
            self.units[reference] = run.system.variable(reference)[1].unit
        self._probes = _probes(run.system, self.variables, first_column=1)
        self._last_step = run.step_count
        self._count = 0
        for sink in self._sinks:
            sink.begin(self.columns)

    def step_completed(self, step: int, time: float) -> None:
        count = self._count
        self._count = count + 1
        if count % self._every and step != self._last_step:
            return
        row = self._row
        row[0] = time
        _read(self._probes, row)
        for sink in self._sinks:
            sink.write(row)

    def simulation_finished(self, time: float) -> None:
        for sink in self._sinks:
            sink.finish()

    def simulation_aborted(self, time: float, reason: str) -> None:
        for sink in self._sinks:
            sink.abort(time, reason)


class CsvWriter:
    """Writes rows to a CSV file as they come (header ``time,component.variable,...``).

    Values are written with ``repr`` (shortest exact round trip), so equal runs give
    byte-identical files. The file is flushed every ``flush_every`` rows; a run that ends
    early appends ``# run ended early at t=... s: <reason>``, which
    ``pandas.read_csv(path, comment="#")`` skips.
    """

    def __init__(self, path: str | Path, flush_every: int = 1) -> None:
        self.path = Path(path)
        self._flush_every = flush_every
        self._file: TextIO | None = None
        self._unflushed = 0

    def begin(self, columns: tuple[str, ...]) -> None:
        self._file = self.path.open("w", encoding="utf-8", newline="\n")
        self._file.write(",".join(columns) + "\n")
        self._file.flush()

    def write(self, row: np.ndarray) -> None:
        self._file.write(",".join(map(repr, row.tolist())) + "\n")
        self._unflushed += 1
        if self._unflushed >= self._flush_every:
            self._file.flush()
            self._unflushed = 0

    def finish(self) -> None:
        self._file.close()

    def abort(self, time: float, reason: str) -> None:
        one_line = " ".join(reason.split())
        self._file.write(f"# run ended early at t={time!r} s: {one_line}\n")
        self._file.close()


class Table:
    """Keeps recorded rows in memory: ``times`` (s) and ``values`` (rows x variables)."""

    def __init__(self) -> None:
        self.columns: tuple[str, ...] = ()
        self._rows: list[np.ndarray] = []
        self.ended_early: str | None = None

    def begin(self, columns: tuple[str, ...]) -> None:
        self.columns = columns
        self._rows = []

    def write(self, row: np.ndarray) -> None:
        self._rows.append(row.copy())

    def finish(self) -> None:
        pass

    def abort(self, time: float, reason: str) -> None:
        self.ended_early = reason

    @property
    def times(self) -> np.ndarray:
        return np.array([row[0] for row in self._rows])

    @property
    def values(self) -> np.ndarray:
        return np.array([row[1:] for row in self._rows]).reshape(len(self._rows), -1)

    def column(self, variable: str) -> np.ndarray:
        """Recorded values of ``variable`` ("component.variable")."""
        return np.array([row[self.columns.index(variable)] for row in self._rows])


@dataclass(frozen=True)
class SignalStatistics:
    """One variable over a run: extremes with the time they were reached (s), peak |x| and
    RMS (each sample held until the next). NaN samples are skipped by the extremes."""

    minimum: float
    time_of_minimum: float
    maximum: float
    time_of_maximum: float
    peak: float
    rms: float


class Statistics:
    """Running statistics of ``variables`` ("component.variable") over the completed steps
    (the initial values included), without keeping the samples:

    - per variable a `SignalStatistics`;
    - per named group of ``flags`` (variables read as set when > 0.5) the time (s) during
      which any of them is set (`flag_times`);
    - ``constants``: variables read once after the initialisation (e.g. parameters).

    A sample at t_k stands for the interval [t_k, t_k+1) (the last one for none), so
    times and RMS cover the run's length ``duration`` (s).
    """

    def __init__(self, variables: Sequence[str], flags: Mapping[str, Sequence[str]] | None = None,
                 constants: Sequence[str] = ()) -> None:
        flags = dict(flags or {})
        self.variables = tuple(dict.fromkeys([*variables, *(v for group in flags.values() for v in group)]))
        position = {v: k for k, v in enumerate(self.variables)}
        self._groups = {name: np.array([position[v] for v in group], dtype=np.intp) for name, group in flags.items()}
        self._constant_names = tuple(constants)
        self.constants: dict[str, float] = {}
        self.duration = 0.0

    def simulation_started(self, run: RunInfo) -> None:
        n = len(self.variables)
        self._probes = _probes(run.system, self.variables)
        self._row, self._previous = np.zeros(n), np.zeros(n)
        self._minimum, self._maximum = np.full(n, np.inf), np.full(n, -np.inf)
        self._time_of_minimum, self._time_of_maximum = np.zeros(n), np.zeros(n)
        self._peak, self._square = np.zeros(n), np.zeros(n)
        self._flag_time = np.zeros(len(self._groups))
        self._time: float | None = None
        self.duration = 0.0
        values = np.zeros(len(self._constant_names))
        _read(_probes(run.system, self._constant_names), values)
        self.constants = dict(zip(self._constant_names, values.tolist()))

    def step_completed(self, step: int, time: float) -> None:
        row, previous = self._previous, self._row  # swap: the last sample becomes the previous
        self._row, self._previous = row, previous
        _read(self._probes, row)
        if self._time is not None:
            dt = time - self._time
            self.duration += dt
            self._square += dt * previous * previous
            for k, group in enumerate(self._groups.values()):
                if np.any(previous[group] > 0.5):
                    self._flag_time[k] += dt
        self._time = time
        lower, higher = row < self._minimum, row > self._maximum
        self._minimum[lower], self._time_of_minimum[lower] = row[lower], time
        self._maximum[higher], self._time_of_maximum[higher] = row[higher], time
        np.fmax(self._peak, np.abs(row), out=self._peak)

    def simulation_finished(self, time: float) -> None:
        pass

    def simulation_aborted(self, time: float, reason: str) -> None:
        pass

    def flag_times(self) -> dict[str, float]:
        """Per flag group the time (s) during which any of its variables was set."""
        return dict(zip(self._groups, self._flag_time.tolist()))

    def result(self) -> dict[str, SignalStatistics]:
        """Per variable its statistics so far (RMS 0 before any step)."""
        rms = np.sqrt(self._square / self.duration) if self.duration > 0 else np.zeros_like(self._square)
        return {name: SignalStatistics(*(float(a[k]) for a in (self._minimum, self._time_of_minimum, self._maximum,
                                                                 self._time_of_maximum, self._peak, rms)))
                for k, name in enumerate(self.variables)}


class ProgressBar:
    """A tqdm bar over the run (in ticks of the time base); hidden when stderr is not a terminal or ``disable``."""

    def __init__(self, disable: bool | None = None, updates: int = 200) -> None:
        self._disable = disable
        self._updates = updates
        self._bar: tqdm | None = None
        self._stride = 1

    def simulation_started(self, run: RunInfo) -> None:
        disable = not sys.stderr.isatty() if self._disable is None else self._disable
        self._bar = tqdm(total=run.step_count, unit="step", disable=disable, file=sys.stderr)
        self._stride = max(1, run.step_count // self._updates)

    def step_completed(self, step: int, time: float) -> None:
        if step - self._bar.n >= self._stride:
            self._bar.update(step - self._bar.n)

    def simulation_finished(self, time: float) -> None:
        self._bar.update(self._bar.total - self._bar.n)
        self._bar.close()

    def simulation_aborted(self, time: float, reason: str) -> None:
        self._bar.close()
