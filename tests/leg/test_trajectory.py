"""Gait plan: ankle range (2.1), swing speed ratio, smooth lift-off and touchdown."""

import numpy as np
import pytest

from cosim.leg import GaitParameters, LegParameters, Phase, chain, hip, inverse_kinematics, stance_target, swing_foot
from cosim.leg.trajectory import step_index

GAIT = GaitParameters()
P = LegParameters()


def test_stance_ankle_angle_stays_between_75_and_95_degrees():
    ch = chain(P, Phase.STANCE)
    for k in range(GAIT.n_steps):
        for t in np.linspace(k, k + 1, 201) * GAIT.step_period:
            th3, th2 = np.degrees(inverse_kinematics(ch, stance_target(GAIT, k, t).p))
            assert 75.0 <= th3 <= 95.0
            assert th2 > 5.0  # the knee never locks straight


def test_swing_foot_mean_speed_is_twice_the_hips_and_it_lands_softly():
    T = GAIT.step_period
    for k in range(GAIT.n_steps):
        t = np.linspace(k * T, (k + 1) * T, 2001)
        vx = np.array([swing_foot(GAIT, k, s).v[0] for s in t])
        hx = np.array([hip(GAIT, s).v[0] for s in t])
        mean = lambda v: np.sum((v[1:] + v[:-1]) / 2 * np.diff(t)) / T  # noqa: E731
        assert mean(vx) == pytest.approx(2 * mean(hx), rel=1e-6)
        for s in (k * T, (k + 1) * T):
            np.testing.assert_allclose(swing_foot(GAIT, k, s).v, 0, atol=1e-12)
        L = GAIT.step_length  # from foothold k - 1 to foothold k + 1, on the ground
        np.testing.assert_allclose(swing_foot(GAIT, k, k * T).p, [(k - 1) * L, 0.0], atol=1e-12)
        np.testing.assert_allclose(swing_foot(GAIT, k, (k + 1) * T).p, [(k + 1) * L, 0.0], atol=1e-12)
        z = np.array([swing_foot(GAIT, k, s).p[1] for s in t])
        assert z.min() >= 0 and z.max() == pytest.approx(GAIT.clearance)


def test_path_rates_are_derivatives_of_the_positions():
    dt = 1e-6
    for k, t in ((0, 0.13), (1, 0.71), (3, 1.77)):
        for path in (lambda s: swing_foot(GAIT, k, s), lambda s: hip(GAIT, s)):
            np.testing.assert_allclose(path(t).v, (path(t + dt).p - path(t - dt).p) / (2 * dt), atol=1e-7)
            np.testing.assert_allclose(path(t).a, (path(t + dt).v - path(t - dt).v) / (2 * dt), atol=1e-5)


def test_a_step_owns_its_start_instant():
    assert [step_index(GAIT, (k + 0.5) * GAIT.step_period) for k in range(4)] == [0, 1, 2, 3]
    assert step_index(GAIT, GAIT.step_period) == 1


def test_invalid_gait_is_rejected():
    with pytest.raises(ValueError):
        GaitParameters(step_period=0.0)
