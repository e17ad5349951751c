"""Monolithic reference: the whole coupled system of a leg scenario integrated as ONE stiff ODE.

Same equations as the co-simulation: the leg's own dynamics (the stance leg's
`leg.Simulator.derivative`, the biped plant's `leg.BipedSimulator.derivative`, contact and end
stops included), its controller (evaluated continuously instead of once per communication
step; the biped controller's touchdowns, lift-offs and foothold holds located in time), and
the MotorDrive and Muscle equations compiled from the same Modelica sources by the same front
end (`cosim.toolchain.symbolic`, their `derivatives` functions), with the parameter values the
scenario gives the FMUs. scipy's Radau integrates it with tight tolerances, piecewise between
the jumps of the external force and the controller's switches. As the communication step h
goes to zero a co-simulation converges to this solution, which makes it the yardstick of
`cosim convergence`.

Modules: `core` (the drives and muscles, the coupled right-hand side, the piecewise
integration), `stance` (the paper's stance leg), `biped` (the biped walking).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..schema import Scenario
from .biped import BipedSystem
from .core import CoupledSystem, MonolithicError, integrate
from .stance import StanceSystem

__all__ = ["BipedSystem", "MonolithicError", "StanceSystem", "grid", "simulate", "system"]


def system(scenario: Scenario) -> CoupledSystem:
    """The scenario's coupled system: the stance leg or the biped."""
    if scenario.actuation == "conventional" or scenario.stiffness_control is not None:
        raise MonolithicError("the monolithic reference covers the muscle actuations without stiffness control")
    return StanceSystem(scenario) if scenario.legs == 1 else BipedSystem(scenario)


def grid(scenario: Scenario, step: float) -> np.ndarray:
    """The times start + k * step up to the stop time, s."""
    sim = scenario.simulation
    return sim.start_time + step * np.arange(round((sim.stop_time - sim.start_time) / step) + 1)


def simulate(scenario: Scenario, times: np.ndarray, rtol: float | None = None, atol: float | None = None) -> pd.DataFrame:
    """The monolithic solution at ``times`` (s, increasing, within the run), as a results
    table, at relative tolerance `rtol` (default: the system's `RTOL`) and absolute tolerance
    `atol` (default rtol / 100); its progress (`cosim.progress.bar`) follows the integrator's time."""
    coupled = system(scenario)
    rtol = coupled.RTOL if rtol is None else rtol
    rows, loosest = integrate(coupled, times, rtol, rtol * 1e-2 if atol is None else atol)
    table = pd.DataFrame(rows)
    table.attrs["rtol"] = loosest  # the loosest relative tolerance a segment needed
    return table
