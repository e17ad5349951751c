"""Recording: the block CSV formatter against Python's repr, partial results of a failing run
in blocks, and Parquet output against the in-memory table of the same run; the statistics
folded block by block against a sample-by-sample reference, to the bit; the run's sampler
reading once per step for every observer."""

import numpy as np
import pandas as pd
import pytest

from cosim.engine import (ComponentError, Connection, CsvWriter, Execution, Jacobi, ParquetWriter, PythonComponent,
                          Recorder, Statistics, System, Table, Variable)
from cosim.engine.observers import ENDED_EARLY_KEY, Sampler, csv_rows
from cosim.engine.variables import Causality

from .engine_models import FailsAt, Integrator, Source


def repr_lines(rows: np.ndarray) -> bytes:
    """The reference: every value through Python's repr (shortest round trip), as cosim wrote rows before."""
    return "".join(",".join(map(repr, row)) + "\n" for row in rows.tolist()).encode()


def test_csv_rows_write_every_double_as_repr_does():
    rng = np.random.default_rng(12)
    with np.errstate(over="ignore"):
        anywhere = rng.standard_normal(60_000) * 10.0 ** rng.integers(-330, 309, 60_000)  # incl. subnormals, inf
    small = rng.standard_normal(60_000) * 10.0 ** rng.integers(-12, -3, 60_000)  # where orjson's layout differs
    integers = rng.integers(-10**6, 10**6, 3_000).astype(float)
    special = [0.0, -0.0, np.nan, np.inf, -np.inf, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
               1e-4, 9.999999999999999e-05, 1e-5, 1e-9, 9.999999999999999e-10, 1e16, 9999999999999998.0, 0.1, 1 / 3]
    values = np.concatenate([anywhere, small, integers, special])
    values = np.resize(values, (len(values) + 6) // 7 * 7).reshape(-1, 7)
    assert csv_rows(values) == repr_lines(values)
    for block in (values[:1], values[:1, :1]):
        assert csv_rows(block) == repr_lines(block)


def run_with(sinks, fail_time=None, every=1, block_rows=100):
    source = Source("s", {"slope": 0.3}) if fail_time is None else FailsAt("s", fail_time, RuntimeError("diverged"))
    system = System([Integrator("i"), source], [Connection("s.y", "i.u")])
    Execution(system, Jacobi(), 1e-3, 0.0, 1.0,
              observers=[Recorder(["s.y", "i.y"], sinks=sinks, every=every, block_rows=block_rows)]).run()


def test_a_failing_run_keeps_every_row_of_its_unfinished_block(tmp_path):
    path = tmp_path / "out.csv"
    with pytest.raises(ComponentError):
        run_with([CsvWriter(path)], fail_time=0.25, block_rows=100)  # 251 rows: 2 full blocks + 51
    frame = pd.read_csv(path, comment="#")
    np.testing.assert_allclose(frame["time"], np.arange(251) * 1e-3, rtol=0, atol=1e-15)
    assert path.read_text().splitlines()[-1].startswith("# run ended early at t=0.25 s: ")


def test_table_rows_do_not_depend_on_the_block_size():
    tables = [Table() for _ in range(3)]
    for table, rows in zip(tables, (1, 7, 5000)):
        run_with([table], every=3, block_rows=rows)
    assert np.array_equal(tables[0].rows, tables[1].rows) and np.array_equal(tables[0].rows, tables[2].rows)
    assert tables[0].times[-1] == 1.0 and len(tables[0].times) == 1 + 1000 // 3 + 1


def test_parquet_holds_the_recorded_doubles_and_the_early_end(tmp_path):
    import pyarrow.parquet as pq
    table = Table()
    run_with([table, ParquetWriter(tmp_path / "out.parquet", group_rows=64)])
    written = pq.read_table(tmp_path / "out.parquet")
    assert written.column_names == list(table.columns)
    assert np.array_equal(np.column_stack([c.to_numpy() for c in written.columns]), table.rows)
    with pytest.raises(ComponentError):
        run_with([ParquetWriter(tmp_path / "failed.parquet")], fail_time=0.1)
    failed = pq.ParquetFile(tmp_path / "failed.parquet")
    assert failed.metadata.num_rows == 101
    assert failed.metadata.metadata[ENDED_EARLY_KEY].startswith(b"t=0.1 s: ComponentError")


class Awkward(PythonComponent):
    """Outputs that make extremes and sums delicate, from the step count k: ``tie`` repeats its
    values (ties of the extremes), ``gappy`` is NaN every 7th step and a signed zero or a value
    near 1e-17 otherwise (its minimum: the first -0.0), ``wide`` spans 40 orders of magnitude (order-dependent sums), ``flag``
    is set two steps in five."""

    VARIABLES = tuple(Variable(name, Causality.OUTPUT) for name in ("tie", "gappy", "wide", "flag"))

    def setup(self, start_time, stop_time):
        super().setup(start_time, stop_time)
        self._k = 0
        self._write()

    def step(self, time, step_size):
        self._k += 1
        self._write()

    def _write(self):
        k = self._k
        gappy = np.nan if k % 7 == 3 else 1e-17 * abs(np.sin(k)) if k % 5 == 1 else -0.0 if k % 3 == 0 else 0.0
        self.values[:] = (round(np.sin(0.37 * k), 1), gappy, np.cos(k) * 10.0 ** (k % 40 - 20), float(k % 5 < 2))


class Peek:
    """Observer asking ``statistics`` for its figures every 29 steps (a fold in mid-block)."""

    def __init__(self, statistics):
        self.statistics = statistics

    def simulation_started(self, run):
        pass

    def step_completed(self, step, time):
        if step % 29 == 5:
            self.statistics.result()

    def simulation_finished(self, time):
        pass

    def simulation_aborted(self, time, reason):
        pass


def sample_by_sample(times, rows):
    """The statistics by their definitions, one sample after the other in plain floats:
    per column (minimum, its time, maximum, its time, peak |x|, sum of x^2 dt), the duration."""
    out = []
    for column in rows.T.tolist():
        low, t_low, high, t_high, peak, square = np.inf, 0.0, -np.inf, 0.0, 0.0, 0.0
        for k, (t, x) in enumerate(zip(times, column)):
            if x < low:
                low, t_low = x, t
            if x > high:
                high, t_high = x, t
            if abs(x) > peak:
                peak = abs(x)
            if k + 1 < len(times):
                square += x * (times[k + 1] - t) * x
        out.append((low, t_low, high, t_high, peak, square))
    duration = 0.0
    for a, b in zip(times, times[1:]):
        duration += b - a
    return out, duration


def test_statistics_fold_blocks_to_the_bits_of_a_sample_by_sample_update():
    names = [f"w.{v}" for v in ("tie", "gappy", "wide", "flag")]
    table = Table()
    folded = {rows: Statistics(names, flags={"set": ["w.flag"], "any": ["w.flag", "w.tie"]}, block_rows=rows)
              for rows in (2, 3, 100, 5000)}
    Execution(System([Awkward("w")], []), Jacobi(), 1e-3, 0.0, 1.0,
              observers=[Recorder(names, sinks=[table]), *folded.values(), Peek(folded[3])]).run()
    times, rows = table.times.tolist(), table.values
    expected, duration = sample_by_sample(times, rows)
    held = rows[:-1]
    dt = np.diff(times)
    for statistics in folded.values():
        assert statistics.duration == duration
        for (name, got), (low, t_low, high, t_high, peak, square) in zip(statistics.result().items(), expected):
            assert (got.minimum, got.time_of_minimum, got.maximum, got.time_of_maximum, got.peak) == (
                low, t_low, high, t_high, peak), name
            assert np.copysign(1.0, got.minimum) == np.copysign(1.0, low), name  # the first of 0.0 and -0.0
            assert np.array_equal(got.rms, np.sqrt(square / duration), equal_nan=True), name
        flag_time = {"set": 0.0, "any": 0.0}
        for k in range(len(dt)):
            if held[k, 3] > 0.5:
                flag_time["set"] += dt[k]
            if held[k, 3] > 0.5 or held[k, 0] > 0.5:
                flag_time["any"] += dt[k]
        assert statistics.flag_times() == flag_time
    assert np.isnan(rows[:, 1]).any() and (rows[:, 0] == rows[:, 0].max()).sum() > 1  # NaNs, ties
    assert np.signbit(folded[3].result()["w.gappy"].minimum)


def test_the_sampler_reads_once_per_step_for_every_observer():
    """Two observers' columns of one sampler: each gets its variables' values; a second read
    of the same step gives the values read at the first (the step's samples), a new step
    reads again."""
    source, integrator = Source("s", {"slope": 2.0}), Integrator("i", {"y": 5.0})
    sampler = Sampler(System([source, integrator], [Connection("s.y", "i.u")]))
    first, second = sampler.columns(["i.y", "s.y"]), sampler.columns(["s.y"])
    source.values[source.index("y")] = 3.0
    both, one = np.zeros(2), np.zeros(1)
    sampler.read(0, first, both)
    source.values[source.index("y")] = 4.0  # within step 0: not read again
    sampler.read(0, second, one)
    assert both.tolist() == [5.0, 3.0] and one.tolist() == [3.0]
    sampler.read(1, second, one)
    assert one.tolist() == [4.0]
