"""The biped controller (`cosim.leg.biped_control`) against the plant's own equations
(`cosim.leg.biped`, `cosim.leg.biped_simulator`): the computed torque makes the plant's model
with the feet held accelerate as asked, and the ground wrench it predicts is the one the
compliant contact of the plant carries when the robot stands still on one foot."""

import numpy as np
import pytest

from cosim.leg import OBSERVATION, BipedControlParameters, BipedController, BipedParameters, BipedSimulator, GaitParameters
from cosim.leg.biped import bias_forces, foot_angle_jacobian, mass_matrix, point_bias_acceleration, point_jacobian
from cosim.leg.biped_control import LEG, ROBOT, STATE, _computed_torque, _views

P = BipedParameters()
RNG = np.random.default_rng(3)
WEIGHT = P.total_mass * P.leg.gravity
S = np.eye(9)[3:]
FZ, COP = OBSERVATION.slice("fz"), OBSERVATION.slice("cop")
TAU = LEG.slice("tau_hip").start


def held_feet(q, qd, feet):
    """J_c (3 per held foot x 9) and Jdot_c qd of the ankle positions and foot angles."""
    rows, bias = [], []
    for leg in feet:
        name = f"ankle_{'LR'[leg]}"
        rows += [point_jacobian(P, q, name), foot_angle_jacobian(leg)[None, :]]
        bias += [point_bias_acceleration(P, q, qd, name), [0.0]]
    return np.vstack(rows), np.concatenate(bias)


@pytest.mark.parametrize("stance, w_trail", [(0, 0.0), (1, 0.0), (0, 0.3), (1, 0.8)])
def test_computed_torque_gives_the_asked_accelerations_with_the_feet_fixed(stance, w_trail):
    """Single support (w_trail = 0) and double support: with the returned torques and foot
    wrenches, M qdd + h = S^T tau + J_c^T lambda + J_hip^T F solved for qdd holds every held
    foot still (J_c qdd + Jdot_c qd = 0, to 1e-9), gives the base the asked acceleration and,
    in single support, the swing leg the asked joint accelerations."""
    ctl = BipedController(P, GaitParameters(step_length=0.08, hip_height=0.39))
    q0, _ = ctl.initial_state()
    feet = (stance,) if w_trail == 0 else (stance, 1 - stance)
    for _ in range(10):
        q = q0 + RNG.normal(scale=0.05, size=9)
        Jc, _ = held_feet(q, np.zeros(9), feet)
        qd = (np.eye(9) - np.linalg.pinv(Jc) @ Jc) @ RNG.normal(size=9)  # feet at rest
        qdd_base, qdd_swing, force = RNG.normal(size=3), RNG.normal(size=3), RNG.normal(scale=10, size=2)
        tau, lam = np.zeros(6), np.zeros(6)
        _computed_torque(P.packed, ctl._gains, q, qd, stance, w_trail, qdd_base, qdd_swing, force[0], force[1],
                         tau, lam, False, _views(ctl._work))
        Jc, bc = held_feet(q, qd, feet)
        generalised = S.T @ tau + Jc.T @ lam[:3 * len(feet)] + np.r_[force, np.zeros(7)] - bias_forces(P, q, qd)
        qdd = np.linalg.solve(mass_matrix(P, q), generalised)
        assert np.abs(Jc @ qdd + bc).max() < 1e-9
        np.testing.assert_allclose(qdd[:3], qdd_base, atol=1e-9)
        if w_trail == 0:
            swing = 3 + 3 * (1 - stance)
            np.testing.assert_allclose(qdd[swing:swing + 3], qdd_swing, atol=1e-9)


def test_predicted_ground_wrench_is_the_plants_when_standing_on_one_foot():
    """The biped stands on its left foot, the right one held in the air, for 1.5 s with the
    controller's torques (no muscles). At rest the plant's contact carries the weight (0.1 %).
    The controller's model cannot see what the compliant contact does: the foot rolls about
    1.5 mrad, its ankle turns it back (foot_stiffness x roll, not in the model's prediction),
    and the hip settles 0.7 mm low, where the position gain asks 0.27 m/s^2 more. Measured:
    predicted F_z 171.4 N against the plant's 166.8 N (2.8 %), centre of pressure at x =
    12.3 mm against 9.6 mm (the ankle at -30 mm); the bounds are 5 % and 4 mm."""
    control = BipedControlParameters(double_support=0.0, capture_gain=0.0, stance_offset=0.03)
    gait = GaitParameters(step_length=1e-6, step_period=10.0, clearance=0.05, hip_height=0.39, n_steps=1)
    ctl = BipedController(P, gait, control)
    state = dict(zip(STATE.names, ctl.state))
    right_x = -0.03
    state.update(double=0.0, swing_start=-5.0, lift_off_x=right_x, foothold=right_x)
    ctl.state[:] = [state[n] for n in STATE.names]
    c = P.contact
    q, _ = ctl.initial_state((WEIGHT / (2 * c.stiffness)) ** (1 / c.exponent))  # the plan's pose, the left ankle at -c
    sim = BipedSimulator(P, q, np.zeros(9))
    robot = np.zeros(ROBOT.size)
    legs = np.zeros((2, LEG.size))
    fz, cop = [], []
    for i in range(1500):
        ctl.commands_into(i * 1e-3, sim.q, sim.qd, sim.observation[FZ], (0.0, 0.0), robot, legs)
        obs = sim.step(1e-3, np.r_[legs[0, TAU:TAU + 3], legs[1, TAU:TAU + 3]])
        if i >= 1400:
            fz.append((robot[ROBOT.offset("grf_z_predicted")], obs[FZ][0]))
            cop.append((robot[ROBOT.offset("cop_predicted")], obs[COP][0]))
    fz, cop = np.mean(fz, axis=0), np.mean(cop, axis=0)
    print("predicted and plant: F_z", fz, "N, CoP", cop, "m")
    assert sim.observation[FZ][1] == 0.0  # the right foot is in the air
    assert fz[1] == pytest.approx(WEIGHT, rel=1e-3), fz
    assert fz[0] == pytest.approx(fz[1], rel=0.05), fz
    assert abs(cop[0] - cop[1]) < 4e-3, cop
