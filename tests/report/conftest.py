"""Real short runs of the shipped models for the report tests (FMUs built on demand)."""

import json
from pathlib import Path

import pytest

from cosim.cli import main

STANCE_PUSH = """name: short_push
leg: stance
muscle: {K: 30000}
motor: {V_max: 48}
gains: {e2: {Kp: 40, Kd: 0.8}}
external_forces:
  - {force: [100.0, 0.0], at: hip, start: 0.1}
simulation: {step: 0.001, stop_time: 0.2}
"""

WALKING = """name: short_walk
leg: walking
gait: {n_steps: 2, step_period: 0.25}
simulation: {step: 0.001, stop_time: 0.4, record_every: 2}
"""

FAILING = """name: failing
external_forces:
  - {force: [1.0e9, 0.0], start: 0.05, compensated: false}
simulation: {stop_time: 0.2}
"""

HEALTH = {
    "warnings": ["leg below the ground: lowest_point_m -0.021 m (leg.ankle_z at t = 0.05 s), limit >= 0 m",
                 {"reason": "drive saturated", "time_s": 0.04}],
    "summary": ["lowest point of any body: -0.021 m (ankle, t = 0.05 s)"],
    "initialization": {"settled": False, "passes": 50, "algebraic_loops": []},
    "checks": {"lowest_point_m": {"value": -0.021, "unit": "m", "limit": 0.0, "ok": False, "variable": "leg.ankle_z",
                                  "time": 0.05},
               "peak_current_A": {"value": 12.5, "unit": "A", "limit": 30.0, "ok": True, "variable": "drive_e2.i"}},
}
"""A run-health record in the sidecar, as the health checks write them (summary lines, warnings)."""


def _run(folder: Path, name: str, text: str, code: int = 0, options=()) -> Path:
    scenario = folder / f"{name}.yaml"
    scenario.write_text(text)
    csv = folder / f"{name}.csv"
    assert main(["run", str(scenario), "-o", str(csv), "-q", *options]) == code
    return csv


@pytest.fixture(scope="session")
def stance_run(tmp_path_factory) -> Path:
    """A 0.2 s stance run with a 100 N push at 0.1 s (K 30000 N/m, 48 V, e2 gains 40/0.8)."""
    return _run(tmp_path_factory.mktemp("stance"), "short_push", STANCE_PUSH)


@pytest.fixture(scope="session")
def walking_run(tmp_path_factory) -> Path:
    """Two legs walking two steps of 0.25 s, recorded every second step."""
    return _run(tmp_path_factory.mktemp("walking"), "short_walk", WALKING)


@pytest.fixture(scope="session")
def failed_run(tmp_path_factory) -> Path:
    """A run that ends early (a 1e9 N push makes a drive fail just after 0.05 s), its sidecar
    given a run-health record with warnings."""
    csv = _run(tmp_path_factory.mktemp("failed"), "failing", FAILING, code=1, options=["--report"])
    assert "ended early" in csv.with_suffix(".html").read_text()  # run --report: a failed run's report too
    sidecar = csv.with_name(csv.name + ".json")
    meta = json.loads(sidecar.read_text())
    meta["health"] = HEALTH
    sidecar.write_text(json.dumps(meta))
    return csv
