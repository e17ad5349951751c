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
- ``peak_current_A``: max over drives of |i| from the first push's start on (the run's
  start if no push), A (the drives' start-up transient is not the push's).
- ``rms_current_A``: sqrt(integral of sum over drives of i^2 dt / run time), A: the current
  whose copper loss R i^2 equals all the drives' together.
- ``peak_joint_torque_Nm``: max over joints and time of the torque the actuators deliver
  (``leg.tau_*_muscles``), N m: the actuation's peak effort in one unit for every actuation.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

METRICS = ("peak_hip_deviation_m", "peak_muscle_force_N", "energy_J", "slack_time_s", "saturation_time_s",
           "recovery_time_s", "peak_current_A", "rms_current_A", "peak_joint_torque_Nm")
TOLERANCE = 1e-9
RECOVERY_BAND = 0.01
"""m: the hip deviation a run has recovered within (``recovery_time_s``)."""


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


def recovery_time(table: pd.DataFrame, push_start: float) -> float:
    found = _deviation_after(table, push_start)
    if found is None:
        return float("nan")
    t, deviation = found
    outside = np.flatnonzero(deviation > RECOVERY_BAND)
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


def compute(table: pd.DataFrame, push_start: float, v_max: float, names=METRICS) -> dict[str, float]:
    """The chosen metrics of one results table."""
    functions = {
        "peak_hip_deviation_m": lambda: peak_hip_deviation(table, push_start),
        "peak_muscle_force_N": lambda: peak_muscle_force(table),
        "energy_J": lambda: energy(table),
        "slack_time_s": lambda: slack_time(table),
        "saturation_time_s": lambda: saturation_time(table, v_max),
        "recovery_time_s": lambda: recovery_time(table, push_start),
        "peak_current_A": lambda: peak_current(table, push_start),
        "rms_current_A": lambda: rms_current(table),
        "peak_joint_torque_Nm": lambda: peak_joint_torque(table),
    }
    return {name: functions[name]() for name in names}
