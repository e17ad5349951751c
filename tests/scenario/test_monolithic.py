"""The monolithic biped (`cosim.scenario.monolithic.biped`) against the co-simulated parts at
the same state: the plant's acceleration against its equations of motion written out with
the biped's public kinematics and contact laws, the drive and muscle derivatives against
MotorDrive.mo / DCMotor.mo / Muscle.mo written out by hand with the FMUs' own parameter
values, the cable references and joint-side motion against the co-simulation's
`BipedComponent` (measured foot forces, where the monolithic passes forces that cannot switch)."""

import numpy as np
import pytest

from cosim.cli import main
from cosim.engine import FmuComponent
from cosim.leg import MUSCLES, moment_arms
from cosim.leg.biped import CONTACT_POINTS, POINTS, bias_forces, mass_matrix, point_jacobian, points
from cosim.leg.contact import contact_force, limit_torque
from cosim.scenario.biped import SIDES, BipedComponent
from cosim.scenario.convergence import study
from cosim.scenario.loader import Override, load_built
from cosim.scenario.monolithic import BipedSystem
from cosim.scenario.system import drive_start_values, fmu_paths, push_force
from tests.conftest import ROOT

T = 0.02  # s: in the first double support


@pytest.fixture(scope="module")
def walk():
    scenario = load_built(ROOT / "scenarios" / "walking.yaml")[0]
    system = BipedSystem(scenario)
    rng = np.random.default_rng(7)
    y = system.y0.copy()
    y[3:9] += rng.normal(0, 0.02, 6)  # joints off the plan
    y[9:18] += rng.normal(0, 0.05, 9)  # moving
    drives = system.actuators.n * system.actuators.n_xd
    y[18:18 + drives] += rng.normal(0, 1.0, drives) * np.tile([1.0, 50.0, 5.0, 0.5, 0.1, 0.0], system.actuators.n)
    dy, forces, cables = system.evaluate(T, y, check=False)
    return scenario, system, y, dy, forces[:, 0], cables[:, 0]


def fmu_parameters(scenario, kind: str, overrides: dict) -> dict:
    probe = FmuComponent(getattr(fmu_paths(scenario), kind), "probe")
    return {name: v.start for name, v in probe.variables.items()} | overrides


def drive_rates(p: dict, state, x_ref: float, v_ref: float, f_load: float) -> np.ndarray:
    """MotorDrive.mo with DCMotor.mo: d/dt (phi, w, i, T_winding, T_housing, overload)."""
    phi, w, i, t_winding, t_housing, overload = state
    x, v = p["r_drum"] * phi / p["ratio"], p["r_drum"] * w / p["ratio"]
    v_supply = np.clip(p["Kp"] * (x_ref - x) + p["Kd"] * (v_ref - v), -p["V_max"], p["V_max"])
    i_peak, i_cont, r, ke = p["I_peak"], p["I_cont"], p["motor.R"], p["motor.Ke"]
    budget = max((i_peak ** 2 - i_cont ** 2) * p["t_peak"], 1e-12)
    limit = i_cont + (i_peak - i_cont) * np.clip((1 - overload / budget) / 0.01, 0, 1)
    high = r * limit + ke * w + p["K_current"] * (limit - i)
    low = -r * limit + ke * w - p["K_current"] * (limit + i)
    voltage = np.clip(np.clip(v_supply, low, high), -p["V_max"], p["V_max"])
    return np.array([
        w,
        (p["motor.Kt"] * i - p["motor.b"] * w - f_load * p["r_drum"] / p["ratio"]) / p["motor.J"],
        (voltage - r * i - ke * w) / p["motor.L"],
        (p["motor.R_th_winding"] * r * i ** 2 - (t_winding - t_housing)) / p["motor.tau_winding"],
        (p["motor.R_th_housing"] / p["motor.R_th_winding"] * (t_winding - t_housing)
         - (t_housing - p["motor.T_ambient"])) / p["motor.tau_motor"],
        i ** 2 - i_cont ** 2 if overload > 0 or i ** 2 > i_cont ** 2 else 0.0,
    ]), x, v


def muscle_rates(p: dict, state, x_motor, v_motor, x_joint, v_joint):
    """Muscle.mo: (d/dt (s_tendon, vy), f, f_motor)."""
    s_tendon, vy = state
    stretch = x_motor - (x_joint + s_tendon)
    f_motor = max(p["K"] * stretch + p["K3"] * stretch ** 3 + p["B"] * (v_motor - vy), 0.0) if stretch > 0 else 0.0
    f = max(p["K_tendon"] * s_tendon + p["B_tendon"] * (vy - v_joint), 0.0) if s_tendon > 0 else 0.0
    return np.array([vy - v_joint, (f_motor - f) / p["m"]]), f, f_motor


def test_plant_acceleration_obeys_the_equations_of_motion(walk):
    """M qdd + h = S^T (tau + end stops) + J_hip^T F_ext + sum J_c^T F_c, tau = M_arms f per leg."""
    scenario, system, y, dy, forces, _ = walk
    params = system.plant.params
    q, qd, qdd = y[:9], y[9:18], dy[9:18]
    assert np.array_equal(dy[:9], qd)
    per_muscle = np.zeros((2, 9))
    per_muscle[:, [MUSCLES.index(m) for m in scenario.used_muscles]] = forces.reshape(2, -1)
    tau = (per_muscle @ moment_arms(params.leg.r).T).ravel()
    applied = np.zeros(9)
    applied[3:] = tau + [limit_torque(params, j, q[3 + j], qd[3 + j]) for j in range(6)]
    applied += point_jacobian(params, q, "hip").T @ np.array(push_force(scenario, T))
    for k in CONTACT_POINTS:
        J = point_jacobian(params, q, POINTS[k])
        vx, vz = J @ qd
        applied += J.T @ contact_force(params, points(params, q)[POINTS[k]][1], vx, vz)
    lhs = mass_matrix(params, q) @ qdd + bias_forces(params, q, qd)
    assert np.abs(applied).max() > 50  # feet loaded, muscles pulling
    assert np.allclose(lhs, applied, rtol=0, atol=1e-9 * np.abs(applied).max())


def test_drives_muscles_and_commands_match_the_cosimulated_parts(walk):
    scenario, system, y, dy, forces, cables = walk
    component = BipedComponent(scenario, system.actuators.muscle_defaults,
                               lambda t: push_force(scenario, t, compensated_only=True))
    component.simulator.y[:] = y[:18]
    component.controller.state[:] = system.memory
    component.step(T, 0.0)  # a step of no length: the component's commands at (T, y)
    n, n_xd = system.actuators.n, system.actuators.n_xd
    drives = y[18:18 + n * n_xd].reshape(n, n_xd)
    muscles = y[18 + n * n_xd:].reshape(n, -1)
    d_drives = dy[18:18 + n * n_xd].reshape(n, n_xd)
    d_muscles = dy[18 + n * n_xd:].reshape(n, -1)
    muscle_p = fmu_parameters(scenario, "muscle", dict(scenario.muscle))
    k = 0
    for side in SIDES:
        for m in scenario.used_muscles:
            value = lambda name: component.values[component.index(f"{side}_{name}_{m}")]  # noqa: E731
            drive_p = fmu_parameters(scenario, "drive", drive_start_values(scenario, m, 0.0))
            _, x_motor, v_motor = drive_rates(drive_p, drives[k], 0.0, 0.0, 0.0)
            rates, f, f_motor = muscle_rates(muscle_p, muscles[k], x_motor, v_motor, value("x_joint"),
                                             value("v_joint"))
            expected, _, _ = drive_rates(drive_p, drives[k], value("x_ref"), value("v_ref"), f_motor)
            scale = np.abs(expected) + np.array([1.0, 10.0, 10.0, 1e-6, 1e-6, 1.0])
            assert np.all(np.abs(d_drives[k] - expected) <= 1e-9 * scale), (side, m, d_drives[k], expected)
            assert np.allclose(d_muscles[k], rates, rtol=1e-9, atol=1e-9), (side, m)
            assert forces[k] == pytest.approx(f, rel=1e-12, abs=1e-9) and cables[k] == pytest.approx(x_motor, rel=1e-12)
            k += 1
    assert np.abs(d_drives[:, 2]).max() > 1e3 and forces.max() > 10  # currents and forces do change


@pytest.mark.slow
def test_jacobi_converges_at_first_order_to_the_monolithic_walk_across_a_touchdown():
    """Quick steps (0.25 s, 0.04 m: the first touchdown at 0.234 s) over 0.26 s: the walk's
    first lift-off and touchdown, both switched from the feet's measured forces. Jacobi with
    held inputs is first order in the step against the monolithic walk: measured 4.0e-4,
    1.9e-4, 9.0e-5 m at 1, 0.5, 0.25 ms, orders 1.05 and 1.08 (at 2 ms, 1.1e-3 m: the
    order 1.44 from there is not yet asymptotic). The reference at rtol 1e-4 differs from one
    at 3e-5 by 2e-8 m over the shipped walk's 0.55 s (README), far below these errors."""
    overrides = tuple(Override.parse(text) for text in (
        "gait.step_period=0.25", "gait.step_length=0.04", "simulation.stop_time=0.26"))
    scenario = load_built(ROOT / "scenarios" / "walking.yaml", overrides)[0]
    table, reference = study(scenario, [0.001, 0.0005, 0.00025], [("jacobi", 0)], rtol=1e-4)
    assert reference.table["leg.step"].iloc[-1] == 1  # the touchdown is in the window
    errors_m = table["hip_error_m"].to_numpy()
    assert errors_m[0] > errors_m[1] > errors_m[2] > 0, table
    assert all(0.8 < order < 1.3 for order in table["observed_order"].dropna()), table


def test_scenarios_without_a_monolithic_form_and_bad_tolerances_are_one_line(tmp_path, capsys):
    on = ROOT / "scenarios" / "stiffness_control" / "stance_push_on.yaml"
    assert main(["run", str(on), "--monolithic", "-o", str(tmp_path / "x.csv")]) == 1
    assert "monolithic reference covers the muscle actuations without stiffness control" in capsys.readouterr().err
    walking = ROOT / "scenarios" / "walking.yaml"
    assert main(["convergence", str(walking), "--rtol", "0", "-o", str(tmp_path / "c")]) == 2
    assert capsys.readouterr().err.strip().endswith("--rtol: 0 is not a positive tolerance")
