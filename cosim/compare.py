"""`cosim compare`: a result CSV against a reference CSV, signal by signal, inside tolerance bands.

A signal passes when at every reference time |result - reference| <= atol + rtol * range,
where range is the span (max - min) of the reference signal's finite samples, so a band is
meaningful for signals near zero and for large ones alike (the idea of FMPy's validate_result
and the Modelica Association's csv-compare, in its simplest form). Non-finite samples (NaN,
+inf, -inf: a centre of pressure while the foot is unloaded, an unbounded friction demand)
are compared as values: the same one at the same time passes, anything else fails and is
reported with its time and both values. Results on another time grid are interpolated
linearly onto the reference times (`on_grid`).

Why not FMPy's ``validate_signal`` itself: it resamples the reference onto 1000 points, widens
the band in time over 20 of them (2 % of the run: a delayed push response would pass), skips
the first and last sample and returns only outlier flags; with a one-sample band on the
reference's grid it is this band (tests/test_compare.py checks that they flag the same samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from cosim.errors import UserError


class CompareError(UserError):
    """A CSV that cannot be compared (missing or unreadable file, no time column, disjoint time
    ranges): exit code 2, apart from a comparison out of band (1)."""


@dataclass(frozen=True)
class Tolerance:
    rtol: float = 1e-4  # relative to the reference signal's range
    atol: float = 1e-9  # in the signal's unit


@dataclass(frozen=True)
class SignalReport:
    name: str
    passed: bool
    max_deviation: float      # largest |result - reference|, signal unit
    time_of_max: float        # s
    first_violation: float | None  # s, first reference time outside the band
    band: float               # allowed deviation, signal unit
    missing: bool = False
    non_finite: tuple[float, float, float] | None = None
    """(time s, result, reference) of the first sample where either is NaN or infinite and
    they differ; None if every non-finite sample matches."""
    non_finite_count: int = 0


def read_results(path: Path) -> pd.DataFrame:
    """A results CSV: a 'time' column and one column per signal; '#' lines are comments."""
    path = Path(path)
    if not path.exists():
        raise CompareError(f"{path}: no such file")
    try:
        frame = pd.read_csv(path, comment="#")
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise CompareError(f"{path}: cannot read it as a results CSV: {' '.join(str(error).split())}") from None
    if "time" not in frame.columns:
        raise CompareError(f"{path}: no 'time' column (columns: {', '.join(frame.columns[:5])}...)")
    return frame


def on_grid(times: np.ndarray, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    """`values` sampled at `t` (s, increasing), at `times`: a sample where a time is one, else
    the line between the two samples around it when both are finite, their value when both
    are the same NaN or infinity, and NaN (undefined) between a finite and a non-finite one."""
    right = np.clip(np.searchsorted(t, times), 1, len(t) - 1) if len(t) > 1 else np.zeros(len(times), int)
    left = np.maximum(right - 1, 0)
    a, b = values[left], values[right]
    span = t[right] - t[left]
    weight = np.clip(np.divide(times - t[left], span, out=np.zeros(len(times)), where=span > 0), 0.0, 1.0)
    out = np.full(len(times), np.nan)
    finite = np.isfinite(a) & np.isfinite(b)
    out[finite] = a[finite] + (b[finite] - a[finite]) * weight[finite]
    alike = ~finite & ((a == b) | (np.isnan(a) & np.isnan(b)))
    out[alike] = a[alike]
    for side, at in ((a, t[left]), (b, t[right])):
        hit = times == at
        out[hit] = side[hit]
    return out


def compare(result: pd.DataFrame, reference: pd.DataFrame, default: Tolerance = Tolerance(),
            tolerances: dict[str, Tolerance] | None = None) -> list[SignalReport]:
    """One report per reference signal, in the reference's column order."""
    tolerances = tolerances or {}
    t_ref, t_res = reference["time"].to_numpy(float), result["time"].to_numpy(float)
    if t_res[0] > t_ref[0] + 1e-12 or t_res[-1] < t_ref[-1] - 1e-12:
        raise CompareError(f"the result covers t = {t_res[0]:g}..{t_res[-1]:g} s but the reference "
                           f"t = {t_ref[0]:g}..{t_ref[-1]:g} s (did the run end early?)")
    same_grid = len(t_ref) == len(t_res) and np.array_equal(t_ref, t_res)
    reports = []
    for name in reference.columns:
        if name == "time":
            continue
        expected = reference[name].to_numpy(float)
        tolerance = tolerances.get(name, default)
        finite = np.isfinite(expected)
        span = float(np.max(expected[finite]) - np.min(expected[finite])) if finite.any() else 0.0
        band = tolerance.atol + tolerance.rtol * span
        if name not in result.columns:
            reports.append(SignalReport(name, False, math.inf, math.nan, None, band, missing=True))
            continue
        actual = result[name].to_numpy(float)
        if not same_grid:
            actual = on_grid(t_ref, t_res, actual)
        both = finite & np.isfinite(actual)
        deviation = np.zeros(len(expected))
        deviation[both] = np.abs(actual[both] - expected[both])
        alike = (actual == expected) | (np.isnan(actual) & np.isnan(expected))
        mismatched = np.nonzero(~both & ~alike)[0]
        deviation[mismatched] = math.inf
        outside = np.nonzero(deviation > band)[0]
        worst = int(np.argmax(np.where(both, deviation, -1.0))) if both.any() else 0
        first = None if not len(mismatched) else (float(t_ref[mismatched[0]]), float(actual[mismatched[0]]),
                                                   float(expected[mismatched[0]]))
        reports.append(SignalReport(name, len(outside) == 0, float(deviation[worst]) if both.any() else 0.0,
                                    float(t_ref[worst]), float(t_ref[outside[0]]) if len(outside) else None, band,
                                    non_finite=first, non_finite_count=len(mismatched)))
    return reports


def format_report(reports: list[SignalReport]) -> str:
    failed = [r for r in reports if not r.passed]
    lines = []
    for r in failed:
        if r.missing:
            lines.append(f"FAIL {r.name}: missing from the result")
        elif r.non_finite is not None:
            time, actual, expected = r.non_finite
            lines.append(f"FAIL {r.name}: {actual:g} where the reference has {expected:g} at t = {time:.6g} s "
                         f"({r.non_finite_count} non-finite sample(s) differ); max deviation of the finite ones "
                         f"{r.max_deviation:.3g} at t = {r.time_of_max:.6g} s (band ±{r.band:.3g})")
        else:
            lines.append(f"FAIL {r.name}: leaves the band ±{r.band:.3g} at t = {r.first_violation:.6g} s; "
                         f"max deviation {r.max_deviation:.3g} at t = {r.time_of_max:.6g} s")
    lines.append(f"{len(reports) - len(failed)} of {len(reports)} signals within tolerance")
    return "\n".join(lines)
