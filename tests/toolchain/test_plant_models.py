"""The plant FMUs against analytic solutions: DC motor transfer function (paper eq. 17) and
the muscle's mass-spring-damper (eq. 15), its pull-only cable and its progressive spring."""

import numpy as np
import pytest
import scipy.signal
from fmpy import read_model_description

from tests.toolchain.stepping import simulate

H = 1e-3


def parameters(fmu) -> dict[str, float]:
    return {v.name: float(v.start) for v in read_model_description(str(fmu)).modelVariables
            if v.causality == "parameter" and not v.name.startswith("solver.")}


def test_dc_motor_voltage_step_matches_transfer_function(fmu_dir):
    """theta(s)/V = Kt / (J L s^3 + (J R + b L) s^2 + (Ke Kt + b R) s) (17), and
    i(s)/V = (J s + b) / ((J s + b)(L s + R) + Ke Kt), to 1e-6 relative (with the FMU's
    solver tolerances tightened to 1e-10 through its solver.rtol and solver.atol parameters)."""
    fmu = fmu_dir / "DCMotor.fmu"
    p = parameters(fmu)
    J, b, Ke, Kt, L, R = (p[k] for k in ("J", "b", "Ke", "Kt", "L", "R"))
    result = simulate(fmu, ["phi", "i"], H, 200, start={"solver.rtol": 1e-10, "solver.atol": 1e-10}, inputs={"V": 1.0})
    t = result[:, 0]
    _, phi = scipy.signal.step(([Kt], [J * L, J * R + b * L, Ke * Kt + b * R, 0.0]), T=t)
    _, current = scipy.signal.step(([J, b], np.polyadd(np.polymul([J, b], [L, R]), [Ke * Kt])), T=t)
    assert np.max(np.abs(result[:, 1] - phi)) <= 1e-6 * np.max(np.abs(phi))
    assert np.max(np.abs(result[:, 2] - current)) <= 1e-6 * np.max(np.abs(current))


def mass_spring_damper_step(t, m, k, c, force):
    """Closed form of m y'' + c y' + k y = force (step at t = 0, y(0) = y'(0) = 0), underdamped:
    returns y and y'."""
    wn, zeta = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    assert zeta < 1
    wd, y_inf = wn * np.sqrt(1 - zeta ** 2), force / k
    decay = np.exp(-zeta * wn * t)
    y = y_inf * (1 - decay * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta ** 2) * np.sin(wd * t)))
    dy = y_inf * decay * wn / np.sqrt(1 - zeta ** 2) * np.sin(wd * t)
    return y, dy


def test_muscle_follows_mass_spring_damper_for_a_motor_step(fmu_dir):
    """Joint side fixed, motor cable stepped to X: the muscle mass obeys
    m y'' + (B + B_t) y' + (K + K_t) y = K X, and the joint sees f = K_t y + B_t y'."""
    fmu = fmu_dir / "Muscle.fmu"
    p = parameters(fmu)
    X = 0.01
    result = simulate(fmu, ["f", "f_motor", "slack"], 1e-4, 400, start={"x_motor": 0.0, "solver.rtol": 1e-10, "solver.atol": 1e-10},
                      inputs={"x_motor": X})
    t = result[:, 0]
    y, dy = mass_spring_damper_step(t, p["m"], p["K"] + p["K_tendon"], p["B"] + p["B_tendon"], p["K"] * X)
    f = p["K_tendon"] * y + p["B_tendon"] * dy
    assert np.max(np.abs(result[:, 1] - f)) <= 1e-6 * np.max(np.abs(f))
    assert np.all(result[1:, 3] == 0.0)  # both elements taut after the step


def test_muscle_only_pulls(fmu_dir):
    """From a pretensioned start the motor lets go: the force falls to exactly zero, never below,
    and the cable reports slack."""
    fmu = fmu_dir / "Muscle.fmu"
    result = simulate(fmu, ["f", "f_motor", "slack"], 1e-3, 100, start={"x_motor": 0.01}, inputs={"x_motor": -0.01})
    assert result[0, 1] > 20.0  # pretension at start
    assert np.all(result[:, 1] >= 0.0) and np.all(result[:, 2] >= 0.0)
    assert result[-1, 1] == 0.0 and result[-1, 2] == 0.0 and result[-1, 3] == 1.0


def static_force(X, K, K3, K_tendon):
    """Force of the muscle in series with the tendon at total stretch X: K s + K3 s^3 = K_t (X - s)."""
    s = np.roots([K3, 0.0, K + K_tendon, -K_tendon * X]) if K3 else np.array([K_tendon * X / (K + K_tendon)])
    s = float(np.real(s[np.abs(np.imag(s)) < 1e-12]).max())
    return K_tendon * (X - s)


@pytest.mark.parametrize("K3", [0.0, 3e7])
def test_progressive_spring_static_force_and_stiffness(fmu_dir, K3):
    """The static force at a given stretch follows K s + K3 s^3 in series with the tendon; with
    K3 > 0 the stiffness grows with tension (co-contraction can stiffen a joint), with K3 = 0 not."""
    fmu = fmu_dir / "Muscle.fmu"
    p = parameters(fmu)
    forces = {}
    for X in (0.01, 0.0101, 0.04, 0.0401):
        result = simulate(fmu, ["f"], 1e-3, 0, start={"x_motor": X, "K3": K3})
        forces[X] = result[0, 1]
        assert forces[X] == pytest.approx(static_force(X, p["K"], K3, p["K_tendon"]), rel=1e-9)
    stiffness_low = (forces[0.0101] - forces[0.01]) / 1e-4
    stiffness_high = (forces[0.0401] - forces[0.04]) / 1e-4
    if K3:
        assert stiffness_high > 2 * stiffness_low
    else:
        assert stiffness_high == pytest.approx(stiffness_low, rel=1e-6)


def test_motor_drive_tracks_a_position_step_under_load(fmu_dir):
    """Closed loop: the cable settles at the reference with the steady-state error of a P
    controller carrying the load, e = R i / Kp with i = f r / (ratio Kt) (b w = 0 at rest)."""
    fmu = fmu_dir / "MotorDrive.fmu"
    p = parameters(fmu)
    load = 100.0
    result = simulate(fmu, ["x", "i", "V"], 1e-3, 1500, inputs={"x_ref": 1e-3, "f_load": load})
    current = load * p["r_drum"] / (p["ratio"] * p["motor.Kt"])
    error = p["motor.R"] * current / p["Kp"]
    assert result[-1, 2] == pytest.approx(current, rel=1e-4)
    assert result[-1, 1] == pytest.approx(1e-3 - error, rel=1e-5)
    # The step saturates the supply at first; as the current nears the amplifier's peak limit
    # (within 0.3 ms) the current limiter takes over from the supply.
    flags = ["V", "V_demand", "voltage_saturated", "current_limited", "i"]
    start = simulate(fmu, flags, 1e-5, 30, inputs={"x_ref": 1e-3, "f_load": load})
    assert start[1, 2] > p["V_max"] and start[1, 1] == p["V_max"] and list(start[1, 3:5]) == [1.0, 0.0]
    assert start[-1, 1] < p["V_max"] and list(start[-1, 3:5]) == [0.0, 1.0]
    assert np.max(np.abs(start[:, 5])) <= p["I_peak"] + 1e-6


def test_direct_feedthrough_outputs_follow_their_inputs_without_a_step(fmu_dir, fmi_version):
    """An output declared to depend on an input is recomputed when the input is set, both in
    initialisation mode and between steps (masters iterate on these values)."""
    from tests.toolchain.stepping import get_values, open_fmu, set_values

    slave, vrs = open_fmu(fmu_dir / "MotorDrive.fmu")
    set_values(slave, vrs, {"x_ref": 1e-3})
    if fmi_version == 2:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
    else:
        slave.enterInitializationMode(startTime=0.0)
    p = parameters(fmu_dir / "MotorDrive.fmu")
    assert p["Kp"] * 1e-3 > p["V_max"]  # the demand saturates
    assert get_values(slave, vrs, ["V_demand", "V"]) == [p["Kp"] * 1e-3, p["V_max"]]
    slave.exitInitializationMode()
    set_values(slave, vrs, {"x_ref": 2e-4})
    assert get_values(slave, vrs, ["V_demand", "V"]) == pytest.approx([p["Kp"] * 2e-4, p["Kp"] * 2e-4], rel=1e-12)
    slave.terminate()
    slave.freeInstance()


def test_time_dependent_model_sees_the_simulation_time(tmp_path, fmi_version):
    """`time` in an equation is the FMU's time: y = sin(w t) exactly, der(x) = t integrates to t^2/2."""
    from cosim.toolchain.builder import build_fmu

    (tmp_path / "Clock.mo").write_text(
        "model Clock\n  parameter Real w(unit = \"rad/s\") = 6.0 \"angular frequency\";\n"
        "  output Real y \"sine of time\";\n  output Real x(start = 0, fixed = true) \"integral of time\";\n"
        "equation\n  y = sin(w * time);\n  der(x) = time;\nend Clock;\n")
    result = simulate(build_fmu(tmp_path / "Clock.mo", tmp_path, fmi_version), ["y", "x"], 0.01, 100)
    t = result[:, 0]
    assert np.allclose(result[:, 1], np.sin(6.0 * t), rtol=0, atol=1e-14)
    assert np.allclose(result[:, 2], t ** 2 / 2, rtol=1e-12, atol=1e-15)
