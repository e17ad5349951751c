"""Moment-arm matrix, power balance, sign convention and the force -> motor reference map."""

import numpy as np
import pytest

from cosim.leg import MUSCLES, MuscleParameters, moment_arms, motor_reference, spring_stretch, total_stretch
from cosim.leg.muscles import forces_from_torques, stretch_compliance

R = 0.03
RNG = np.random.default_rng(3)


def test_moment_arms_reproduce_eq1_eq3_eq4():
    M = moment_arms(R)
    assert M.shape == (3, 9) and set(np.unique(M)) <= {-R, 0.0, R}
    for _ in range(20):
        f = dict(zip(MUSCLES, RNG.uniform(0, 500, 9)))
        T1, T2, T3, T4 = ((f[f"e{i}"] - f[f"f{i}"]) * R for i in (1, 2, 3, 4))
        T5 = f["e5"] * R
        tau = M @ np.array([f[m] for m in MUSCLES])
        # hip and knee as in eq. (4), knee and ankle as in eq. (3), the knee sharing both
        np.testing.assert_allclose(tau, [T1 + T3, T2 + T3 + T5, T4 + T5], atol=1e-12)


def test_power_balance():
    M = moment_arms(R)
    for _ in range(50):
        f, qd = RNG.uniform(0, 1000, 9), RNG.normal(size=3)
        assert np.dot(f, M.T @ qd) == pytest.approx(np.dot(M @ f, qd), rel=1e-12)


def test_a_muscle_slackens_when_its_joint_turns_the_way_it_pulls():
    M = moment_arms(R)
    x_motor = np.full(9, 1.0)
    for k in range(9):
        f = np.zeros(9)
        f[k] = 1.0
        tau = M @ f
        dq = 1e-3 * tau / np.linalg.norm(tau)  # move the joints the way this muscle turns them
        stretch_before = x_motor - M.T @ np.zeros(3)
        stretch_after = x_motor - M.T @ dq
        assert stretch_after[k] < stretch_before[k]


def test_forces_from_torques_with_pretension():
    T = np.array([3.0, -1.5, 0.0, 6.0, 2.4])
    pre = np.array([10.0, 20.0, 30.0, 0.0])
    f = forces_from_torques(T, R, pre)
    np.testing.assert_allclose(moment_arms(R) @ f, [T[0] + T[2], T[1] + T[2] + T[4], T[3] + T[4]], atol=1e-12)
    np.testing.assert_allclose(f, [110, 10, 20, 70, 30, 30, 200, 0, 80], atol=1e-9)


@pytest.mark.parametrize("K3", [0.0, 1e5, 1e8])
def test_spring_stretch_solves_the_cubic(K3):
    mp = MuscleParameters(K3=K3)
    f = np.r_[0.0, np.geomspace(1e-3, 5e3, 40)]
    s = spring_stretch(f, mp)
    assert np.all(s >= 0)
    np.testing.assert_allclose(mp.K * s + K3 * s**3, f, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(total_stretch(f, mp), s + f / mp.K_tendon, rtol=1e-14)
    if K3 == 0:
        np.testing.assert_allclose(s, f / mp.K, rtol=1e-14)


def test_a_push_can_at_best_be_slack():
    mp = MuscleParameters()
    assert total_stretch(np.array([-50.0]), mp)[0] == 0.0
    assert stretch_compliance(np.array([-50.0]), mp)[0] == 0.0


@pytest.mark.parametrize("K3", [0.0, 1e6])
def test_motor_velocity_reference_is_the_rate_of_the_position_reference(K3):
    mp = MuscleParameters(K3=K3)

    def along(t):
        f = 200 + 150 * np.sin(np.arange(1, 10) * t)
        fd = 150 * np.arange(1, 10) * np.cos(np.arange(1, 10) * t)
        xj = 0.01 * np.cos(3 * t) * np.ones(9)
        xjd = -0.03 * np.sin(3 * t) * np.ones(9)
        return motor_reference(f, fd, xj, xjd, mp)

    dt = 1e-6
    for t in (0.1, 0.7, 1.3):
        x_m, _ = along(t - dt)
        x_p, _ = along(t + dt)
        np.testing.assert_allclose(along(t)[1], (x_p - x_m) / (2 * dt), rtol=1e-6, atol=1e-9)


def test_invalid_muscle_parameters_are_rejected():
    with pytest.raises(ValueError):
        MuscleParameters(K=-1.0)
