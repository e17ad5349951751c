"""Observers: notified by the execution after each step; they never sit in stepping code.

``Recorder`` samples chosen variables every n completed steps and hands rows in blocks to sinks
(``CsvWriter``, ``ParquetWriter``, ``Table``); ``Statistics`` accumulates extremes, RMS and
time with flags set without keeping samples; both take their values from the run's
``Sampler``, which reads every variable its observers ask for once per step (a ``Gather``);
``ProgressBar`` shows progress. Recorded rows are float64, or objects (floats, ``str``, ``bytes``) when a
STRING or BINARY variable is recorded (read through ``resolve_objects``, not the gather).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Protocol

import numpy as np
import orjson

from cosim import progress

from . import group
from .errors import ConfigurationError
from .system import System, VariableRef
from .variables import VariableType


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
    sampler: Sampler
    """Where observers read the system's variables after a step (one read for all of them)."""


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
    """Destination of recorded rows ``[time, value, ...]``, handed over in blocks (2-D arrays,
    one row per recorded step; the array is reused after ``write`` returns)."""

    def begin(self, columns: tuple[str, ...], types: tuple[VariableType, ...] = ()) -> None:
        """``types``: the type of each column after time."""

    def write(self, rows: np.ndarray) -> None: ...

    def finish(self) -> None: ...

    def abort(self, time: float, reason: str) -> None: ...


@dataclass(eq=False)
class _Probe:
    """Variables of one component read through its own ``get`` into ``values``."""

    component: object
    handle: object
    values: np.ndarray


class Gather:
    """Reads ``variables`` ("component.variable") of a system into a float array, in order:
    every FMU's in one native call (`group.Reader`; per component through Python without a
    C compiler), every other component's through its ``get``, then one ``take``."""

    def __init__(self, system: System, variables: Sequence[str]) -> None:
        grouped: dict[str, list[tuple[int, str]]] = {}
        for column, reference in enumerate(variables):
            _, variable = system.variable(reference)
            grouped.setdefault(VariableRef.parse(reference).component, []).append((column, variable.name))
        components = [system.components[system.position(name)] for name in grouped]
        library = group.library() if any(c.steps_natively for c in components) else None
        self._gathered = np.zeros(len(variables))
        self._order = np.zeros(len(variables), dtype=np.intp)
        self._probes: list[_Probe] = []
        self._handles = []  # the native members point into them
        readers, members, offset = [], [], 0
        for component, entries in zip(components, grouped.values()):
            values = self._gathered[offset:offset + len(entries)]
            for position, (column, _) in enumerate(entries):
                self._order[column] = offset + position
            offset += len(entries)
            handle = component.resolve([variable for _, variable in entries], values)
            member = component.group_member(None, handle) if (
                library is not None and component.steps_natively) else None
            if member is not None:  # None: a type the native reader does not get (not Float64)
                readers.append(component)
                members.append(member)
                self._handles.append(handle)
            else:
                self._probes.append(_Probe(component, handle, values))
        self._reader = group.Reader(library, readers, members) if members else None

    def read(self, out: np.ndarray) -> None:
        """The current values into ``out`` (contiguous float64, one per variable)."""
        for probe in self._probes:
            probe.component.get(probe.handle, probe.values)
        if self._reader is not None:
            failure = self._reader.read()
            if failure is not None:
                raise failure
        self._gathered.take(self._order, out=out)


class Sampler:
    """The numeric variables the observers of a run ask for (`columns`), read after a step by
    one `Gather` the first time an observer asks for values of that step (`read`): the
    recorder and the health statistics of a run share one native read of the FMUs per step."""

    def __init__(self, system: System) -> None:
        self._system = system
        self._position: dict[str, int] = {}
        self._gather: Gather | None = None
        self._values = np.zeros(0)
        self._step: int | None = None

    def columns(self, variables: Sequence[str]) -> np.ndarray:
        """Where ``variables`` ("component.variable") lie among the sampled values (for `read`)."""
        for reference in variables:
            if reference not in self._position:
                self._position[reference] = len(self._position)
                self._gather = None  # made again, with every variable, at the next read
        return np.array([self._position[reference] for reference in variables], dtype=np.intp)

    def read(self, step: int, columns: np.ndarray, out: np.ndarray) -> None:
        """The values of ``columns`` after the completed ``step`` (the observers' ``step``)
        into ``out``."""
        if step != self._step or self._gather is None:
            if self._gather is None:
                self._gather = Gather(self._system, list(self._position))
                self._values = np.zeros(len(self._position))
            self._gather.read(self._values)
            self._step = step
        self._values.take(columns, out=out)


class Recorder:
    """Samples ``variables`` ("component.variable") after every ``every``-th completed step.

    Steps are counted as they are notified, so a variable-step run records every
    ``every``-th accepted step. The initial values and the final step are always recorded.
    Rows are buffered and handed to the sinks ``block_rows`` at a time (and whatever is
    buffered when the run finishes or ends early); each row is read from the run's `Sampler`.
    """

    def __init__(self, variables: Sequence[str], sinks: Sequence[Sink], every: int = 1,
                 block_rows: int = 100) -> None:
        if every < 1:
            raise ConfigurationError(f"recording interval must be at least 1 step, not {every}")
        self.variables = tuple(variables)
        self.columns = ("time", *self.variables)
        self.units: dict[str, str] = {}
        self.types: dict[str, VariableType] = {}
        self._sinks = tuple(sinks)
        self._every = every
        self._block = np.zeros((max(1, block_rows), len(self.columns)))
        self._filled = 0
        self._last_step = 0
        self._count = 0

    def simulation_started(self, run: RunInfo) -> None:
        self.units = {"time": "s"}
        types = []
        for reference in self.variables:
            _, variable = run.system.variable(reference)
            self.units[reference] = variable.unit
            types.append(variable.type)
        self.types = dict(zip(self.variables, types))
        numeric = [reference for reference, kind in zip(self.variables, types) if kind.numeric]
        self._numbers = np.zeros(len(numeric))
        self._number_columns = np.array([1 + i for i, kind in enumerate(types) if kind.numeric], dtype=np.intp)
        self._objects = []
        for column, (reference, kind) in enumerate(zip(self.variables, types), start=1):
            if not kind.numeric:
                component, variable = run.system.variable(reference)
                self._objects.append((column, component, component.resolve_objects([variable.name])))
        self._block = np.zeros(self._block.shape, dtype=object if self._objects else np.float64)
        self._sampler, self._sampled = run.sampler, run.sampler.columns(numeric)
        self._last_step = run.step_count
        self._count = 0
        self._filled = 0
        for sink in self._sinks:
            sink.begin(self.columns, tuple(types))

    def step_completed(self, step: int, time: float) -> None:
        count = self._count
        self._count = count + 1
        if count % self._every and step != self._last_step:
            return
        row = self._block[self._filled]
        row[0] = time
        if self._objects:
            self._sampler.read(step, self._sampled, self._numbers)
            row[self._number_columns] = self._numbers
            for column, component, handle in self._objects:
                row[column] = component.get_objects(handle)[0]
        else:
            self._sampler.read(step, self._sampled, row[1:])
        self._filled += 1
        if self._filled == len(self._block):
            self._hand_over()

    def _hand_over(self) -> None:
        if self._filled:
            for sink in self._sinks:
                sink.write(self._block[:self._filled])
            self._filled = 0

    def simulation_finished(self, time: float) -> None:
        self._hand_over()
        for sink in self._sinks:
            sink.finish()

    def simulation_aborted(self, time: float, reason: str) -> None:
        self._hand_over()
        for sink in self._sinks:
            sink.abort(time, reason)


def csv_rows(rows: np.ndarray) -> bytes:
    """CSV lines of float64 ``rows``, every value as Python's ``repr`` writes it (the shortest
    string that reads back to the same double): exact, and byte-identical to a
    ``",".join(map(repr, row))`` writer.

    orjson (Rust, ~15x faster than ``repr``) prints the same shortest digits in the same layout
    for every finite value except 1e-9 <= |x| < 1e-4 (``0.00001`` for 1e-05, ``1e-7`` for
    1e-07) and writes inf/nan as ``null``: those values go through orjson as NaN and their
    ``repr`` replaces the ``null`` (tests/engine/test_observers.py checks the whole range
    against ``repr``), found by its ``n``, the only one of the text (one numpy comparison of
    the bytes: a third of the time of ``bytes.split(b"null")``). pyarrow's CSV writer prints
    shortest doubles too, but in another layout (``1`` for 1.0) and 5x slower than orjson."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    magnitude = np.abs(rows)
    other = (magnitude < 1e-4) & (magnitude >= 1e-9) | ~np.isfinite(rows)
    marked = np.where(other, np.nan, rows)
    text = b"\n".join([orjson.dumps(row, option=orjson.OPT_SERIALIZE_NUMPY)[1:-1] for row in marked])
    if other.any():
        at = np.flatnonzero(np.frombuffer(text, np.uint8) == ord("n")).tolist()
        view = memoryview(text)
        merged = [b""] * (2 * len(at) + 1)
        merged[0::2] = [view[start:end] for start, end in zip([0, *(a + len(b"null") for a in at)], [*at, len(text)])]
        merged[1::2] = "\0".join(map(repr, rows[other].tolist())).encode().split(b"\0")
        text = b"".join(merged)
    return text + b"\n"


class CsvWriter:
    """Writes rows to a CSV file block by block (header ``time,component.variable,...``),
    flushed after every block.

    Float values are written as ``repr`` writes them (`csv_rows`: shortest exact round trip),
    so equal runs give byte-identical files; integers and enumerations as whole numbers,
    Booleans as 0/1, strings in double quotes (a quote doubled, RFC 4180), binaries as
    hexadecimal digits. A run that ends early appends
    ``# run ended early at t=... s: <reason>``, which ``pandas.read_csv(path, comment="#")`` skips.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file: BinaryIO | None = None
        self._formats: tuple | None = None
        """Per column, its formatter; None if every column is a float (`csv_rows`)."""

    def begin(self, columns: tuple[str, ...], types: tuple[VariableType, ...] = ()) -> None:
        self._file = self.path.open("wb")
        self._file.write((",".join(columns) + "\n").encode("utf-8"))
        self._file.flush()
        self._formats = None
        if not all(kind.continuous for kind in types):
            self._formats = (repr, *map(_formatter, types))

    def write(self, rows: np.ndarray) -> None:
        if self._formats is None:
            self._file.write(csv_rows(rows))
        else:
            self._file.write("".join(",".join(f(v) for f, v in zip(self._formats, row)) + "\n"
                                     for row in rows.tolist()).encode("utf-8"))
        self._file.flush()

    def finish(self) -> None:
        self._file.close()

    def abort(self, time: float, reason: str) -> None:
        one_line = " ".join(reason.split())
        self._file.write(f"# run ended early at t={time!r} s: {one_line}\n".encode("utf-8"))
        self._file.close()


def _formatter(kind: VariableType):
    """How ``CsvWriter`` writes a value of type ``kind``."""
    if kind.continuous:
        return lambda value: repr(float(value))
    if kind is VariableType.STRING:
        return lambda value: '"' + value.replace('"', '""') + '"'
    if kind is VariableType.BINARY:
        return bytes.hex
    return lambda value: str(int(value))


ENDED_EARLY_KEY = b"cosim.ended_early"
"""Parquet key-value metadata of a run that ended early: ``t=... s: <reason>``."""


class ParquetWriter:
    """Writes rows to a Parquet file (float64 columns ``time``, ``component.variable``, ...),
    one row group per ``group_rows`` rows: compact and fast to read for large runs. A run that
    ends early keeps its rows and records ``t=... s: <reason>`` under the file's key-value
    metadata ``cosim.ended_early``. Needs pyarrow (``pip install cosim[parquet]``)."""

    def __init__(self, path: str | Path, group_rows: int = 10000) -> None:
        try:
            import pyarrow
            import pyarrow.parquet
        except ImportError:
            raise ConfigurationError("Parquet output needs pyarrow: pip install 'cosim[parquet]'") from None
        self._pa, self._pq = pyarrow, pyarrow.parquet
        pyarrow.array(np.zeros(1))  # the first conversion loads pyarrow's pandas shim (~1 s): not in the run
        self.path = Path(path)
        self._group_rows = group_rows
        self._pending: list[np.ndarray] = []
        self._rows = 0
        self._writer = None
        self._schema = None

    def begin(self, columns: tuple[str, ...], types: tuple[VariableType, ...] = ()) -> None:
        objects = [name for name, kind in zip(columns[1:], types) if not kind.numeric]
        if objects:
            raise ConfigurationError(f"Parquet output records numbers only, not {', '.join(objects)} "
                                     "(string / binary): use CSV")
        self._schema = self._pa.schema([(name, self._pa.float64()) for name in columns])
        self._writer = self._pq.ParquetWriter(self.path, self._schema)
        self._pending, self._rows = [], 0

    def write(self, rows: np.ndarray) -> None:
        self._pending.append(rows.copy())
        self._rows += len(rows)
        if self._rows >= self._group_rows:
            self._write_group()

    def _write_group(self) -> None:
        if self._pending:
            block = np.concatenate(self._pending)
            columns = [self._pa.array(np.ascontiguousarray(column)) for column in block.T]
            self._writer.write_table(self._pa.Table.from_arrays(columns, schema=self._schema))
            self._pending, self._rows = [], 0

    def finish(self) -> None:
        self._write_group()
        self._writer.close()

    def abort(self, time: float, reason: str) -> None:
        self._write_group()
        self._writer.add_key_value_metadata({ENDED_EARLY_KEY: f"t={time!r} s: {' '.join(reason.split())}"})
        self._writer.close()


class Table:
    """Keeps recorded rows in memory: ``times`` (s) and ``values`` (rows x variables)."""

    def __init__(self) -> None:
        self.columns: tuple[str, ...] = ()
        self._blocks: list[np.ndarray] = []
        self.ended_early: str | None = None

    def begin(self, columns: tuple[str, ...], types: tuple[VariableType, ...] = ()) -> None:
        self.columns = columns
        self._blocks = []

    def write(self, rows: np.ndarray) -> None:
        self._blocks.append(rows.copy())

    def finish(self) -> None:
        pass

    def abort(self, time: float, reason: str) -> None:
        self.ended_early = reason

    @property
    def rows(self) -> np.ndarray:
        """Every recorded row ``[time, value, ...]`` (rows x columns)."""
        return np.concatenate(self._blocks) if self._blocks else np.zeros((0, len(self.columns)))

    @property
    def times(self) -> np.ndarray:
        return self.rows[:, 0]

    @property
    def values(self) -> np.ndarray:
        return self.rows[:, 1:]

    def column(self, variable: str) -> np.ndarray:
        """Recorded values of ``variable`` ("component.variable")."""
        return self.rows[:, self.columns.index(variable)]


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
    times and RMS cover the run's length ``duration`` (s). The samples are read from the
    run's `Sampler` into a block of ``block_rows`` rows, which is folded into the figures when it is full and
    before any figure is read: a dozen numpy calls per block instead of per step, with the
    figures a sample-by-sample update gives, to the bit (sums added in the order of the samples).
    """

    def __init__(self, variables: Sequence[str], flags: Mapping[str, Sequence[str]] | None = None,
                 constants: Sequence[str] = (), block_rows: int = 100) -> None:
        flags = dict(flags or {})
        empty = [name for name, group in flags.items() if not group]
        if empty:
            raise ConfigurationError(f"statistics: the flag group '{empty[0]}' has no variables")
        self.variables = tuple(dict.fromkeys([*variables, *(v for group in flags.values() for v in group)]))
        position = {v: k for k, v in enumerate(self.variables)}
        self._groups = tuple(flags)
        self._flag_index = np.array([position[v] for group in flags.values() for v in group], dtype=np.intp)
        self._group_starts = np.cumsum([0] + [len(group) for group in flags.values()][:-1], dtype=np.intp)
        self._constant_names = tuple(constants)
        self.constants: dict[str, float] = {}
        self._block_rows = max(2, block_rows)
        self._filled = 0
        self._duration = 0.0

    def simulation_started(self, run: RunInfo) -> None:
        n = len(self.variables)
        for reference in (*self.variables, *self._constant_names):
            kind = run.system.variable(reference)[1].type
            if not kind.numeric:
                raise ConfigurationError(f"statistics of '{reference}': it is {kind.value}, not a number")
        self._sampler, self._sampled = run.sampler, run.sampler.columns(self.variables)
        self._block, self._times = np.zeros((self._block_rows, n)), np.zeros(self._block_rows)
        self._filled = 0
        self._carried = False
        """Row 0 of the block is the last sample of the block before (already in the extremes)."""
        self._minimum, self._maximum = np.full(n, np.inf), np.full(n, -np.inf)
        self._time_of_minimum, self._time_of_maximum = np.zeros(n), np.zeros(n)
        self._peak, self._square = np.zeros(n), np.zeros(n)
        self._flag_time = np.zeros(len(self._groups))
        self._duration = 0.0
        values = np.zeros(len(self._constant_names))
        Gather(run.system, self._constant_names).read(values)
        self.constants = dict(zip(self._constant_names, values.tolist()))

    def step_completed(self, step: int, time: float) -> None:
        filled = self._filled
        self._sampler.read(step, self._sampled, self._block[filled])
        self._times[filled] = time
        self._filled = filled + 1
        if self._filled == self._block_rows:
            self._fold()

    def _fold(self) -> None:
        """Fold the block's samples into the figures; its last sample stays as row 0."""
        if not self._filled:
            return
        rows, times = self._block[:self._filled], self._times[:self._filled]
        first = 1 if self._carried else 0
        fresh, fresh_times = rows[first:], times[first:]
        if len(fresh):
            self._extreme(fresh, fresh_times, np.fmin, np.less, self._minimum, self._time_of_minimum)
            self._extreme(fresh, fresh_times, np.fmax, np.greater, self._maximum, self._time_of_maximum)
            np.fmax(self._peak, np.fmax.reduce(np.abs(fresh), axis=0), out=self._peak)
        if len(rows) > 1:
            dt = np.diff(times)
            held = rows[:-1]  # each sample held over the interval it starts
            self._duration = float(_running_sum(np.array(self._duration), dt))
            self._square = _running_sum(self._square, held * dt[:, np.newaxis] * held)
            if self._groups:
                flagged = np.logical_or.reduceat(held[:, self._flag_index] > 0.5, self._group_starts, axis=1)
                self._flag_time = _running_sum(self._flag_time, np.where(flagged, dt[:, np.newaxis], 0.0))
        self._block[0], self._times[0] = rows[-1], times[-1]
        self._filled, self._carried = 1, True

    @staticmethod
    def _extreme(rows: np.ndarray, times: np.ndarray, reduce, beyond, extreme: np.ndarray,
                 when: np.ndarray) -> None:
        """Where a column of ``rows`` goes ``beyond`` ``extreme``, its first sample at the block's
        extreme (NaN samples skipped, as a sample-by-sample comparison skips them) and its time."""
        first = np.argmax(rows == reduce.reduce(rows, axis=0), axis=0)
        candidate = rows[first, np.arange(rows.shape[1])]
        better = beyond(candidate, extreme)
        np.copyto(extreme, candidate, where=better)
        np.copyto(when, times[first], where=better)

    @property
    def duration(self) -> float:
        """The time (s) the samples so far cover."""
        self._fold()
        return self._duration

    def simulation_finished(self, time: float) -> None:
        self._fold()

    def simulation_aborted(self, time: float, reason: str) -> None:
        self._fold()

    def flag_times(self) -> dict[str, float]:
        """Per flag group the time (s) during which any of its variables was set."""
        self._fold()
        return dict(zip(self._groups, self._flag_time.tolist()))

    def result(self) -> dict[str, SignalStatistics]:
        """Per variable its statistics so far (RMS 0 before any step)."""
        duration = self.duration
        rms = np.sqrt(self._square / duration) if duration > 0 else np.zeros_like(self._square)
        return {name: SignalStatistics(*(float(a[k]) for a in (self._minimum, self._time_of_minimum, self._maximum,
                                                                 self._time_of_maximum, self._peak, rms)))
                for k, name in enumerate(self.variables)}


def _running_sum(start: np.ndarray, terms: np.ndarray) -> np.ndarray:
    """start + terms[0] + terms[1] + ..., added in that order (``np.add.accumulate``, never
    pairwise: the sums a step-by-step update gives)."""
    return np.add.accumulate(np.concatenate((start[np.newaxis], terms)), axis=0)[-1]


class ProgressBar:
    """Progress over the run (in ticks of the time base): `cosim.progress.bar`, a tqdm bar in a
    terminal, a line every few seconds otherwise; ``disable``: True off, False on, None unless quiet."""

    def __init__(self, disable: bool | None = None, updates: int = 200) -> None:
        self._enabled = None if disable is None else not disable
        self._updates = updates
        self._bar = None
        self._stride = 1

    def simulation_started(self, run: RunInfo) -> None:
        self._bar = progress.bar(run.step_count, "run", "step", self._enabled)
        self._stride = max(1, run.step_count // self._updates)

    def step_completed(self, step: int, time: float) -> None:
        if step - self._bar.n >= self._stride:
            self._bar.update(step - self._bar.n)

    def simulation_finished(self, time: float) -> None:
        self._bar.update(self._bar.total - self._bar.n)
        self._bar.close()

    def simulation_aborted(self, time: float, reason: str) -> None:
        self._bar.close()
