"""What the capacity and stiffness analyses (`cosim.analysis`) need from a scenario file or
a results CSV: the static leg, its muscles and bounds, the muscle law and the postures.

A scenario (YAML) gives its planned stance postures (no co-simulation run); a results CSV
gives the recorded postures (`leg.q_hip`, `leg.q_knee`, `leg.q_ankle`, rad), the recorded
muscle tensions (`muscle_<m>.f`, N) and, through its sidecar `<csv>.json`, the scenario it
was run from (without a sidecar: the paper's stance scenario).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
from pydantic import ValidationError

from cosim.analysis.leg import Muscles, Posture, StaticLeg
from cosim.analysis.series import planned_postures, recorded_postures
from cosim.errors import UserError
from cosim.leg import MuscleParameters, Phase
from cosim.toolchain.builder import modelica_dir

from .loader import ScenarioError, parse, read
from .schema import Scenario
from .system import leg_models


@dataclass(frozen=True)
class AnalysisInput:
    """The analysed leg: scenario, static leg, muscles (bounds [pretension, force_max]),
    muscle law, postures, and per posture the muscle tensions (N, muscles order) when they
    were recorded (else None)."""

    scenario: Scenario
    leg: StaticLeg
    muscles: Muscles
    muscle_law: MuscleParameters
    postures: list[Posture]
    tensions: list[np.ndarray] | None


@lru_cache(maxsize=1)
def muscle_defaults() -> dict[str, float]:
    """The Muscle model's parameter values (modelica/Muscle.mo), name -> value."""
    from cosim.toolchain.frontend import load

    return {v.name: v.start for v in load(modelica_dir() / "Muscle.mo").variables if v.kind == "parameter"}


def _scenario_of(csv: Path) -> Scenario:
    sidecar = csv.with_name(csv.name + ".json")
    if not sidecar.exists():
        return Scenario(name=csv.stem)
    try:
        return Scenario.model_validate(json.loads(sidecar.read_text())["scenario"])
    except (KeyError, ValueError, ValidationError) as error:
        raise UserError(f"{sidecar}: no valid 'scenario' in the sidecar ({str(error).splitlines()[0]})") from None


def _parse_posture(text: str) -> Posture:
    try:
        q = [float(v) for v in text.split(",")]
        return Posture(np.array(q), Phase.STANCE)
    except ValueError as error:
        raise UserError(f"--posture {text!r}: expected HIP,KNEE,ANKLE in rad with hip + knee + ankle = pi/2 "
                        f"({error})") from None


def load_input(path: Path, postures: list[str] | None = None, force_max: float | None = None,
               every: int = 1) -> AnalysisInput:
    """The analysis input of a scenario YAML or results CSV; `postures` (HIP,KNEE,ANKLE
    strings, rad, stance) replace the scenario's or run's; `force_max` (N) replaces the
    scenario's control.force_limit as the muscles' upper bound; `every` keeps every n-th
    recorded or planned posture."""
    path = Path(path)
    results = None
    if path.suffix.lower() == ".csv":
        if not path.exists():
            raise UserError(f"{path}: no such file")
        scenario = _scenario_of(path)
        results = pd.read_csv(path, comment="#")
    else:
        scenario, _ = parse(read(path), path)
    if not scenario.used_muscles:
        raise UserError(f"{path}: actuation {scenario.actuation} has no muscles to analyse (the capacity analysis "
                        f"compares it with the muscle leg: give a muscle scenario)")
    params, gait, control = leg_models(scenario, muscle_defaults())
    leg = StaticLeg(params)
    try:
        muscles = Muscles(scenario.used_muscles, force_max or scenario.control.force_limit, tuple(scenario.co_contraction))
    except ValueError as error:
        raise UserError(f"--force-max: {error}") from None
    tensions = None
    if postures:
        chosen = [_parse_posture(p) for p in postures]
    elif results is not None:
        results = results.iloc[::every]
        try:
            chosen = recorded_postures(results)
        except KeyError as error:
            raise UserError(f"{path}: no column {error} (a stance leg's results CSV has leg.q_hip, leg.q_knee, "
                            f"leg.q_ankle)") from None
        columns = [f"muscle_{m}.f" for m in muscles.names]
        if all(c in results for c in columns):
            tensions = list(results[columns].to_numpy(dtype=float))
    elif scenario.leg == "stance":
        sim = scenario.simulation
        step = sim.step * sim.record_every * every
        times = np.arange(0.0, sim.stop_time + step / 2, step)
        chosen = planned_postures(leg, gait, times[times <= scenario.step_period])
    else:
        raise ScenarioError(f"{path}: a walking scenario has no single planned leg posture: "
                            f"analyse its results CSV or give --posture")
    return AnalysisInput(scenario, leg, muscles, control.muscle, chosen, tensions)
