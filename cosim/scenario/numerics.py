"""Warnings for scenarios that run but whose results cannot be trusted: a communication step
too coarse for the motor drives, or a parameter that leaves the system unable to act (no
supply voltage, no position feedback, a force limit below what the plan asks at the start).

The drive criterion. Linearised (no saturation), the MotorDrive's cable take-up x = k phi,
k = r_drum / ratio (m/rad), under V = Kp (x_ref - x) + Kd (v_ref - v) obeys the armature and
rotor equations (paper eqs. 16-17) L di/dt + R i = V - Ke w, J dw/dt + b w = Kt i - tau_load,
so its closed position loop has the characteristic polynomial

    J L s^3 + (J R + b L) s^2 + (b R + Kt Ke + Kt Kd k) s + Kt Kp k.

Its slowest root sets the time constant tau = 1 / min |Re s| with which the cable answers
a load change (the muscle force f_load, exchanged once per communication step) and settles
on its reference: 21 ms for the paper's muscle-2 gains (50 V/mm, 1 V.s/mm), 34 ms for
muscle 4's, 17.6 ms for muscle 5's, on the Maxon RE 40 drive. Like a sampled controller, the
co-simulation needs several exchanges per closed-loop time constant: a step above
tau / STEP_FRACTION draws a warning (4.4 ms with the paper's gains; the default 1 ms is 4.4x
below it, a 50 ms step 11x above it).
"""

from __future__ import annotations

import numpy as np

from .schema import GAIN_SI, Scenario

STEP_FRACTION = 4
"""Communication steps per drive time constant below which a warning is given."""


def drive_time_constant(p: dict[str, float]) -> float:
    """Slowest time constant (s) of the linearised MotorDrive position loop with parameters
    `p` (FMU names: motor.J, motor.b, motor.Ke, motor.Kt, motor.L, motor.R, ratio, r_drum,
    Kp, Kd in SI); infinite when the loop does not settle (Kp = 0: no position feedback)."""
    J, b, Ke, Kt, L, R = (p[f"motor.{n}"] for n in ("J", "b", "Ke", "Kt", "L", "R"))
    k = p["r_drum"] / p["ratio"]
    slowest = min(abs(root.real) for root in np.roots([J * L, J * R + b * L, b * R + Kt * Ke + Kt * p["Kd"] * k,
                                                       Kt * p["Kp"] * k]))
    return 1.0 / slowest if slowest > 0 else float("inf")


TORQUE_SHORTFALL = 0.01
"""Part of the asked joint torque the muscles may miss at the start before a warning."""


def numerical_warnings(s: Scenario, drive: dict[str, float],
                       first_command: list[tuple[float, float, float]]) -> list[tuple[tuple, str]]:
    """(YAML key path, message) for each reason to distrust the run's results; `drive` is the
    MotorDrive FMU's parameter values (name -> value, SI) before the scenario's overrides;
    `first_command` is, per leg, the controller's first torque error (N.m), the norm of the
    joint torques it asks (N.m) and its largest muscle force reference (N)."""
    warnings: list[tuple[tuple, str]] = []
    params = {**drive, **s.motor}
    if params["V_max"] == 0:
        warnings.append((("motor", "V_max"), "0 V: the drives can apply no voltage, so no muscle can pull"))
    limit = s.control.force_limit
    for error, asked, force in first_command:
        if error > TORQUE_SHORTFALL * asked and force >= limit * (1 - 1e-9):
            warnings.append((("control", "force_limit"), f"{limit:g} N: the muscles cannot deliver the joint torques "
                             f"the plan asks at the start ({error:.3g} of {asked:.3g} N.m missing at the limit)"))
            break
    slowest: tuple[float, str] | None = None
    for muscle in s.used_muscles:
        gains = s.gains_of(muscle)
        if gains.Kp == 0:
            warnings.append((("gains", muscle, "Kp"), f"0: the drive of {muscle} has no position feedback, "
                             "its cable does not follow the reference"))
            continue
        tau = drive_time_constant({**params, "Kp": gains.Kp * GAIN_SI, "Kd": gains.Kd * GAIN_SI})
        if slowest is None or tau < slowest[0]:
            slowest = (tau, muscle)
    step = s.simulation.step
    if slowest is not None and step > slowest[0] / STEP_FRACTION:
        tau, muscle = slowest
        warnings.append((("simulation", "step"), f"{step:g} s is coarse for the motor drives: the drive of {muscle} "
                         f"settles with a time constant of {tau * 1e3:.3g} ms, and a step above 1/{STEP_FRACTION} of "
                         f"it ({tau / STEP_FRACTION * 1e3:.2g} ms) misrepresents the coupling"))
    return warnings
