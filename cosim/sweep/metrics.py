"""Summary metrics of one run, computed from its results table (the CSV of `cosim run`).

Time samples t_0 < t_1 < ... are the recorded rows; "time during which X" sums the
intervals [t_k, t_k+1) where X holds at t_k. Columns are found by name, so stance
(``drive_e2.V``) and walking (``drive_left_e2.V``) runs both work; a metric whose
columns were not recorded is NaN.

- ``peak_hip_deviation_m``: max over t >= the first push's start (the run's start if no
  push) of |hip - planned hip| = hypot(hip_x - hip_x_planned, hip_z - hip_z_planned), m.
- ``peak_muscle_force_N``: max over muscles and time of ``muscle_*.f``, N.
- ``energy_J``: sum over motors of the integral of max(V*i, 0) dt (trapezoidal rule), J:
  electrical energy drawn, none given back.
- ``slack_time_s``: time during which any ``muscle_*.slack`` is 1, s.
- ``saturation_time_s``: time during which any drive is saturated, |V| = V_max or
  V != V_demand (relative tolerance 1e-9: the supply or the current limiter cut the demand), s.
- ``recovery_time_s``: from the first push's start until the hip deviation is back within
  RECOVERY_BAND (10 mm) for the rest of the run, s; NaN if it never is.
- ``recovery_time_20mm_s``: the same within 20 mm (WALK_RECOVERY_BAND): the biped walk's hip
  strays up to 15 mm from its plan unpushed, so 10 mm is no recovery criterion for a walk.
- ``peak_current_A``: max over drives of |i| from the first push's start on (the run's
  start if no push), A (the drives' start-up transient is not the push's).
- ``rms_current_A``: sqrt(integral of sum over drives of i^2 dt / run time), A: the current
  whose copper loss R i^2 equals all the drives' together.
- ``peak_joint_torque_Nm``: max over joints and time of the torque the actuators deliver
  (``leg.tau_*_muscles``), N m: the actuation's peak effort in one unit for every actuation.

Any run (leg or system) also has the statistics of one recorded variable, named
``STATISTIC:component.variable`` (`parse`), over the recorded rows t_0 .. t_n, in the
variable's unit (``integral``: unit s): ``max``, ``min``, ``final`` (its value at t_n),
``integral`` (trapezoidal rule), ``mean`` (integral / (t_n - t_0)) and ``rms``
(sqrt(integral of x^2 dt / (t_n - t_0))).
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

METRICS = ("peak_hip_deviation_m", "peak_muscle_force_N", "energy_J", "slack_time_s", "saturation_time_s",
           "recovery_time_s", "recovery_time_20mm_s", "peak_current_A", "rms_current_A", "peak_joint_torque_Nm")
TOLERANCE = 1e-9
RECOVERY_BAND = 0.01
"""m: the hip deviation a run has recovered within (``recovery_time_s``)."""
WALK_RECOVERY_BAND = 0.02
"""m: the same for a walk (``recovery_time_20mm_s``), above the unpushed walk's own 15 mm."""


def _columns(table: pd.DataFrame, component: str, variable: str) -> list[str]:
    pattern = re.compile(rf"^{component}_.+\.{re.escape(variable)}$")
    return [c for c in table.columns if pattern.match(c)]


def _time_where(t: np.ndarray, flags: np.ndarray) -> float:
    return float(np.sum(np.diff(t)[flags[:-1]])) if len(t) > 1 else 0.0


def _deviation_after(table: pd.DataFrame, push_start: float) -> tuple[np.ndarray, np.ndarray] | None:
    """(times, hip deviation from the plan (m)) from the push start on, or None."""
    needed = ["leg.hip_x", "leg.hip_z", "leg.hip_x_planned", "leg.hip_z_planned"]
    if not set(needed) <= set(table.columns):
        return None
    after = table[table["time"] >= push_start - TOLERANCE]
    if after.empty:
        return None
    deviation = np.hypot(after["leg.hip_x"] - after["leg.hip_x_planned"], after["leg.hip_z"] - after["leg.hip_z_planned"])
    return after["time"].to_numpy(), deviation.to_numpy()


def peak_hip_deviation(table: pd.DataFrame, push_start: float) -> float:
    found = _deviation_after(table, push_start)
    return float("nan") if found is None else float(found[1].max())


def recovery_time(table: pd.DataFrame, push_start: float, band: float = RECOVERY_BAND) -> float:
    found = _deviation_after(table, push_start)
    if found is None:
        return float("nan")
    t, deviation = found
    outside = np.flatnonzero(deviation > band)
    if outside.size == 0:
        return 0.0
    if outside[-1] == len(t) - 1:
        return float("nan")
    return float(t[outside[-1] + 1] - push_start)


def _currents(table: pd.DataFrame) -> np.ndarray | None:
    columns = _columns(table, "drive", "i")
    return table[columns].to_numpy() if columns else None


def peak_current(table: pd.DataFrame, push_start: float) -> float:
    i = _currents(table)
    after = table["time"].to_numpy() >= push_start - TOLERANCE
    return float("nan") if i is None or not after.any() else float(np.abs(i[after]).max())


def rms_current(table: pd.DataFrame) -> float:
    i = _currents(table)
    t = table["time"].to_numpy()
    if i is None or len(t) < 2:
        return float("nan")
    square = (i**2).sum(axis=1)
    return float(np.sqrt(np.sum(0.5 * (square[1:] + square[:-1]) * np.diff(t)) / (t[-1] - t[0])))


def peak_joint_torque(table: pd.DataFrame) -> float:
    columns = [c for c in table.columns if re.match(r"^leg\.(.+_)?tau_(hip|knee|ankle)_muscles$", c)]
    return float(table[columns].abs().to_numpy().max()) if columns else float("nan")


def peak_muscle_force(table: pd.DataFrame) -> float:
    columns = _columns(table, "muscle", "f")
    return float(table[columns].to_numpy().max()) if columns else float("nan")


def energy(table: pd.DataFrame) -> float:
    drives = [c[: -len(".V")] for c in _columns(table, "drive", "V")]
    drives = [d for d in drives if f"{d}.i" in table.columns]
    if not drives:
        return float("nan")
    t = table["time"].to_numpy()
    total = 0.0
    for d in drives:
        power = np.maximum(table[f"{d}.V"].to_numpy() * table[f"{d}.i"].to_numpy(), 0.0)
        total += float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t)))
    return total


def slack_time(table: pd.DataFrame) -> float:
    columns = _columns(table, "muscle", "slack")
    if not columns:
        return float("nan")
    return _time_where(table["time"].to_numpy(), (table[columns].to_numpy() > 0.5).any(axis=1))


def saturation_time(table: pd.DataFrame, v_max: float) -> float:
    drives = [c[: -len(".V")] for c in _columns(table, "drive", "V")]
    drives = [d for d in drives if f"{d}.V_demand" in table.columns]
    if not drives:
        return float("nan")
    V = table[[f"{d}.V" for d in drives]].to_numpy()
    demand = table[[f"{d}.V_demand" for d in drives]].to_numpy()
    scale = TOLERANCE * max(v_max, 1.0)
    saturated = (np.abs(np.abs(V) - v_max) <= scale) | (np.abs(V - demand) > scale)
    return _time_where(table["time"].to_numpy(), saturated.any(axis=1))


def _integral(t: np.ndarray, x: np.ndarray) -> float:
    return float(np.sum(0.5 * (x[1:] + x[:-1]) * np.diff(t)))


STATISTICS = {
    "max": lambda t, x: float(np.max(x)),
    "min": lambda t, x: float(np.min(x)),
    "final": lambda t, x: float(x[-1]),
    "mean": lambda t, x: _integral(t, x) / (t[-1] - t[0]),
    "rms": lambda t, x: float(np.sqrt(_integral(t, x**2) / (t[-1] - t[0]))),
    "integral": _integral,
}
"""Statistic name -> f(times (s), values) of one recorded variable."""


def parse(name: str, leg: bool) -> tuple[str, str] | None:
    """(statistic, "component.variable") of a ``STATISTIC:component.variable`` metric, None
    for a leg metric (allowed when `leg`); ValueError (one line) for anything else."""
    statistic, colon, variable = name.partition(":")
    if not colon:
        if name in METRICS and leg:
            return None
        if name in METRICS:
            raise ValueError(f"'{name}' is a leg metric; a system sweep's metrics are STATISTIC:component.variable "
                             f"(STATISTIC: {', '.join(STATISTICS)})")
        listed = f"one of {', '.join(METRICS)}, or" if leg else "of the form"
        raise ValueError(f"'{name}' is not {listed} STATISTIC:component.variable (STATISTIC: {', '.join(STATISTICS)})")
    if statistic not in STATISTICS:
        raise ValueError(f"'{name}': unknown statistic '{statistic}' (one of {', '.join(STATISTICS)})")
    if not re.fullmatch(r"[^.\s]+\.\S+", variable):
        raise ValueError(f"'{name}': '{variable}' is not a component.variable name")
    return statistic, variable


def signal_statistic(table: pd.DataFrame, statistic: str, variable: str) -> float:
    """One STATISTICS entry of a recorded variable; NaN if it was not recorded or there is
    no time span to average over."""
    if variable not in table.columns or len(table) < (1 if statistic in ("max", "min", "final") else 2):
        return float("nan")
    return STATISTICS[statistic](table["time"].to_numpy(dtype=float), table[variable].to_numpy(dtype=float))


def compute(table: pd.DataFrame, push_start: float, v_max: float, names=METRICS) -> dict[str, float]:
    """The chosen metrics of one results table: leg metrics (`push_start`, `v_max` are the
    leg run's) and ``STATISTIC:component.variable`` ones."""
    functions = {
        "peak_hip_deviation_m": lambda: peak_hip_deviation(table, push_start),
        "peak_muscle_force_N": lambda: peak_muscle_force(table),
        "energy_J": lambda: energy(table),
        "slack_time_s": lambda: slack_time(table),
        "saturation_time_s": lambda: saturation_time(table, v_max),
        "recovery_time_s": lambda: recovery_time(table, push_start),
        "recovery_time_20mm_s": lambda: recovery_time(table, push_start, WALK_RECOVERY_BAND),
        "peak_current_A": lambda: peak_current(table, push_start),
        "rms_current_A": lambda: rms_current(table),
        "peak_joint_torque_Nm": lambda: peak_joint_torque(table),
    }
    return {name: functions[name]() if name in functions else signal_statistic(table, *name.split(":", 1))
            for name in names}
