"""`cosim compare` against hand-made CSVs whose deviations are known exactly."""

import warnings

import numpy as np
import pandas as pd
import pytest

from cosim.cli import main
from cosim.compare import CompareError, Tolerance, compare, on_grid, read_results


def write(path, time, **signals):
    pd.DataFrame({"time": time, **signals}).to_csv(path, index=False)
    return path


@pytest.fixture
def reference(tmp_path):
    t = np.linspace(0.0, 1.0, 101)
    return write(tmp_path / "ref.csv", t, **{"a.x": np.sin(2 * np.pi * t), "a.y": 100 + 0 * t})


def test_identical_results_pass(tmp_path, reference, capsys):
    assert main(["compare", str(reference), str(reference)]) == 0
    assert "2 of 2 signals within tolerance" in capsys.readouterr().out


def test_deviation_is_located_and_sized(tmp_path, reference, capsys):
    frame = read_results(reference)
    frame.loc[frame["time"] >= 0.5, "a.x"] += 0.01  # 0.5 % of the range 2
    frame.to_csv(tmp_path / "res.csv", index=False)
    assert main(["compare", str(tmp_path / "res.csv"), str(reference), "--rtol", "1e-3"]) == 1
    out = capsys.readouterr().out
    assert "FAIL a.x: leaves the band ±0.002 at t = 0.5 s; max deviation 0.01" in out
    assert "1 of 2 signals within tolerance" in out
    assert main(["compare", str(tmp_path / "res.csv"), str(reference), "--rtol", "1e-3", "--signal-rtol", "a.x=0.01"]) == 0


def test_band_is_relative_to_the_range_and_other_grids_are_interpolated(tmp_path, reference):
    t = np.linspace(0.0, 1.0, 1001)
    result = read_results(write(tmp_path / "fine.csv", t, **{"a.x": np.sin(2 * np.pi * t), "a.y": 100 + 0 * t}))
    reports = {r.name: r for r in compare(result, read_results(reference), Tolerance(rtol=1e-3, atol=0.0))}
    # linear interpolation error of sin on a 1e-3 grid is below (2 pi)^2 h^2 / 8 = 4.9e-5 < 2e-3
    assert reports["a.x"].passed and reports["a.x"].max_deviation < 5e-5
    assert reports["a.y"].passed and reports["a.y"].band == 0.0  # constant signal: zero range


def test_missing_signal_and_short_result_are_reported(tmp_path, reference, capsys):
    write(tmp_path / "partial.csv", [0.0, 1.0], **{"a.x": [0.0, 0.0]})
    assert main(["compare", str(tmp_path / "partial.csv"), str(reference)]) == 1
    assert "FAIL a.y: missing from the result" in capsys.readouterr().out
    write(tmp_path / "short.csv", [0.0, 0.5], **{"a.x": [0.0, 0.0], "a.y": [100.0, 100.0]})
    with pytest.raises(CompareError, match="did the run end early"):
        compare(read_results(tmp_path / "short.csv"), read_results(reference))
    assert main(["compare", str(tmp_path / "nope.csv"), str(reference)]) == 2  # cannot compare: not "out of band"
    assert "nope.csv: no such file" in capsys.readouterr().err


def test_the_band_is_fmpys_validate_signal_without_its_time_widening():
    """FMPy's validate_signal with a band one sample wide (dx=1) on the reference's own uniform
    grid (num = its length) and dy = rtol flags exactly the interior samples cosim's band does
    (atol 0); cosim keeps its own band for the per-sample check, see cosim/compare.py."""
    from fmpy.util import validate_signal

    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 2.0, 2001)
    expected = np.sin(3 * t) + 0.3 * t
    span, rtol = np.ptp(expected), 1e-2
    for trial in range(20):
        # deviations up to twice the band, none within 1 % of its edge (where resampling rounding decides)
        size = rng.uniform(0.0, 2.0, len(t))
        size[np.abs(size - 1.0) < 0.01] = 0.5
        actual = expected + rng.choice([-1.0, 1.0], len(t)) * size * rtol * span * (rng.uniform(size=len(t)) < 0.01 * trial)
        _, _, _, outside = validate_signal(t, actual, t.copy(), expected, num=len(t), dx=1, dy=rtol)
        report, = compare(pd.DataFrame({"time": t, "s": actual}), pd.DataFrame({"time": t, "s": expected}),
                          Tolerance(rtol=rtol, atol=0.0))
        interior = np.abs(actual - expected)[1:-1] > rtol * span
        assert np.array_equal(outside[1:-1], interior)
        assert report.passed == (not np.any(np.abs(actual - expected) > rtol * span))
        if interior.any():
            assert report.first_violation <= t[1:-1][interior][0]


INF = np.inf


def non_finite_reference(tmp_path):
    """A ramp 0..1 with a NaN, a +inf and a -inf sample (a quantity undefined or unbounded there)."""
    t = np.linspace(0.0, 1.0, 11)
    x = t.copy()
    x[[3, 5, 7]] = [np.nan, INF, -INF]
    return write(tmp_path / "ref.csv", t, **{"s.x": x})


def test_non_finite_samples_pass_where_they_match_and_the_band_comes_from_the_finite_ones(tmp_path, capsys):
    reference = non_finite_reference(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no numpy RuntimeWarning on the way
        assert main(["compare", str(reference), str(reference)]) == 0
        report = compare(read_results(reference), read_results(reference))[0]
    assert report.passed and report.band == pytest.approx(1e-9 + 1e-4 * 1.0)  # range of the finite samples: 1
    assert capsys.readouterr().out.strip() == "1 of 1 signals within tolerance"
    frame = read_results(reference)
    frame.loc[9, "s.x"] += 2e-4  # 2e-4 of the range: outside the band (before: the band was infinite)
    report = compare(frame, read_results(reference))[0]
    assert not report.passed and report.first_violation == pytest.approx(0.9)
    assert report.max_deviation == pytest.approx(2e-4) and report.non_finite is None


@pytest.mark.parametrize("row, value, shown", [(3, 0.3, "0.3 where the reference has nan at t = 0.3 s"),
                                               (5, -INF, "-inf where the reference has inf at t = 0.5 s"),
                                               (5, np.nan, "nan where the reference has inf at t = 0.5 s"),
                                               (2, INF, "inf where the reference has 0.2 at t = 0.2 s")])
def test_a_non_finite_sample_that_differs_fails_and_is_reported(tmp_path, capsys, row, value, shown):
    reference = non_finite_reference(tmp_path)
    frame = read_results(reference)
    frame.loc[row, "s.x"] = value
    frame.to_csv(tmp_path / "res.csv", index=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert main(["compare", str(tmp_path / "res.csv"), str(reference)]) == 1
    out = capsys.readouterr().out
    assert f"FAIL s.x: {shown} (1 non-finite sample(s) differ); max deviation of the finite ones 0" in out, out


def test_non_finite_samples_on_another_grid():
    """A reference time on a result sample takes it; between two finite samples the line;
    between the same infinities that infinity; between a finite and a non-finite one NaN."""
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    values = np.array([0.0, 2.0, INF, INF, np.nan])
    got = on_grid(np.array([0.5, 1.0, 1.5, 2.0, 2.5, 3.5, 4.0]), t, values)
    np.testing.assert_array_equal(got, [1.0, 2.0, np.nan, INF, INF, np.nan, np.nan])
