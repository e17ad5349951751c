"""The MotorDrive's servo amplifier (current limit, peak and continuous, saturation flags), the
DCMotor's two-node winding temperature, and the drive's start position, against closed forms."""

import numpy as np
import pytest

from tests.toolchain.stepping import simulate
from tests.toolchain.test_plant_models import parameters

MARGIN = 1e-6  # A: how far the current may exceed the limit (solver error; measured ~1e-15)
BLOCKED = {"motor.J": 1.0}  # kg m^2, 70000x the rotor: a stall current turns it < 0.1 rad in 0.2 s


@pytest.mark.parametrize("V_max", [24.0, 48.0])
def test_current_stays_within_the_peak_limit_in_a_blocked_rotor_step(fmu_dir, V_max):
    """A 10 mm reference step on a (nearly) blocked rotor: without the amplifier's limit the
    current rises to the stall current V_max / R (80 A at 24 V); with it, it settles at I_peak
    within 1 ms (time constant L / (R + K_current)) and never exceeds it."""
    fmu = fmu_dir / "MotorDrive.fmu"
    p = parameters(fmu)
    outputs = ["i", "I_limit", "current_limited", "voltage_saturated"]
    start = {**BLOCKED, "V_max": V_max}
    limited = simulate(fmu, outputs, 1e-4, 2000, start=start, inputs={"x_ref": 0.01})
    free = simulate(fmu, outputs, 1e-4, 20, start={**start, "I_peak": 1000.0, "I_cont": 1000.0},
                    inputs={"x_ref": 0.01})
    stall = V_max / p["motor.R"]
    assert free[-1, 1] == pytest.approx(stall, rel=0.01)
    i, limit = limited[:, 1], limited[:, 2]
    assert np.all(limit == p["I_peak"])  # 0.2 s: far from the 4 s peak time
    assert np.max(np.abs(i)) <= p["I_peak"] + MARGIN
    tau = p["motor.L"] / (p["motor.R"] + p["K_current"])
    settled = limited[:, 0] >= 1e-3
    assert tau < 1e-4 and np.all(p["I_peak"] - i[settled] <= 1e-3)
    assert np.all(limited[settled, 3] == 1.0) and np.all(limited[settled, 4] == 0.0)


def test_continuous_limit_takes_over_after_the_peak_time(fmu_dir):
    """Stalled at the peak from rest, the i^2 t budget (I_peak^2 - I_cont^2) t_peak lasts until
    0.99 t_peak (the limit then falls over the budget's last 1 %, time constant
    0.01 (I_peak + I_cont) t_peak / (2 I_cont)); after it the current stays at I_cont."""
    fmu = fmu_dir / "MotorDrive.fmu"
    p = parameters(fmu)
    t_peak, h = 2.0, 1e-3
    result = simulate(fmu, ["i", "I_limit"], h, 3000, start={**BLOCKED, "t_peak": t_peak}, inputs={"x_ref": 1.0})
    t, i, limit = result[:, 0], result[:, 1], result[:, 2]
    Ip, Ic = p["I_peak"], p["I_cont"]
    assert np.all(limit[t <= 0.985 * t_peak] == Ip) and limit[t >= t_peak][0] < Ip
    ramp = 0.01 * (Ip + Ic) * t_peak / (2 * Ic)
    after = t >= t_peak + 10 * ramp
    assert np.all(np.abs(limit[after] - Ic) <= 1e-3 * Ic)
    # A falling limit is followed with the limiter's lag L / (R + K_current): the current may
    # exceed it by at most the limit's rate of fall times that lag (60 mA here).
    lag = p["motor.L"] / (p["motor.R"] + p["K_current"])
    fall = np.max(-np.diff(limit)) / h
    assert np.all(np.abs(i) <= Ip + MARGIN) and np.all(np.abs(i) <= limit + 1.1 * fall * lag + MARGIN)
    assert np.all(np.abs(i[after] - Ic) <= 1e-3 * Ic)


def two_node_temperatures(t, power, R1, R2, C_w, C_h):
    """Winding and housing temperature rise (K) for constant heating `power` (W) from ambient:
    C_w T_w' = P - (T_w - T_h)/R1, C_h T_h' = (T_w - T_h)/R1 - T_h/R2, solved by its two
    eigen-modes (two exponentials)."""
    A = np.array([[-1 / (R1 * C_w), 1 / (R1 * C_w)], [1 / (R1 * C_h), -(1 / R1 + 1 / R2) / C_h]])
    b = np.array([power / C_w, 0.0])
    steady = -np.linalg.solve(A, b)
    rates, modes = np.linalg.eig(A)
    weights = np.linalg.solve(modes, -steady)
    return steady[:, None] + modes @ (weights[:, None] * np.exp(np.outer(rates, t)))


def test_winding_temperature_follows_the_two_node_model_at_a_held_current(fmu_dir):
    """A DC current held in the winding (rotor held by an equal load torque, V = R I): the
    temperatures follow the two exponentials of the catalogue's two-node model (heat capacities
    C = time constant / thermal resistance) and settle at T_ambient + R I^2 (R_th1 + R_th2)."""
    fmu = fmu_dir / "DCMotor.fmu"
    p = parameters(fmu)
    current = 5.0
    R, R1, R2 = p["R"], p["R_th_winding"], p["R_th_housing"]
    held = {"V": R * current, "tau_load": p["Kt"] * current}
    result = simulate(fmu, ["i", "w", "T_winding", "T_housing"], 20.0, 2000,
                      start={"i": current, **held, "solver.rtol": 1e-10, "solver.atol": 1e-10}, inputs=held)
    t = result[:, 0]
    assert np.all(result[:, 1] == pytest.approx(current, rel=1e-12)) and np.max(np.abs(result[:, 2])) < 1e-9
    power = R * current ** 2
    rise = two_node_temperatures(t, power, R1, R2, p["tau_winding"] / R1, p["tau_motor"] / R2)
    ambient = p["T_ambient"]
    assert np.max(np.abs(result[:, 3] - ambient - rise[0])) <= 1e-6 * rise[0, -1]
    assert np.max(np.abs(result[:, 4] - ambient - rise[1])) <= 1e-6 * rise[0, -1]
    assert result[-1, 3] - ambient == pytest.approx(power * (R1 + R2), rel=1e-9)
    assert result[-1, 4] - ambient == pytest.approx(power * R2, rel=1e-9)


@pytest.mark.parametrize("ratio", [26.0, 100.0])
def test_start_position_parameter_sets_the_cable_take_up(fmu_dir, ratio):
    """x_start (m) puts the cable there at t = 0 through the initial equation; with the
    reference there and no load it stays."""
    fmu = fmu_dir / "MotorDrive.fmu"
    result = simulate(fmu, ["x", "motor.phi", "i"], 1e-3, 10, start={"x_start": 0.0123, "ratio": ratio, "x_ref": 0.0123},
                      inputs={"x_ref": 0.0123})
    r_drum = parameters(fmu)["r_drum"]
    assert result[0, 1] == pytest.approx(0.0123, rel=1e-14)
    assert result[0, 2] == pytest.approx(0.0123 * ratio / r_drum, rel=1e-14)
    assert np.all(result[:, 1] == pytest.approx(0.0123, rel=1e-12)) and np.max(np.abs(result[:, 3])) < 1e-9
