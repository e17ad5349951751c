"""Recording: the block CSV formatter against Python's repr, partial results of a failing run
in blocks, and Parquet output against the in-memory table of the same run."""

import numpy as np
import pandas as pd
import pytest

from cosim.engine import ComponentError, Connection, CsvWriter, Execution, Jacobi, ParquetWriter, Recorder, System, Table
from cosim.engine.observers import ENDED_EARLY_KEY, csv_rows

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
