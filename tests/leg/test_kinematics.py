"""Forward/inverse kinematics of both phases against finite differences and the paper."""

import numpy as np
import pytest

from cosim.leg import (
    LegParameters,
    Phase,
    UnreachableError,
    chain,
    full_angles,
    inverse_kinematics,
    jacobian,
    joint_reference,
    tip_position,
)
from cosim.leg.kinematics import jacobian_dot_qdot

P = LegParameters()
RNG = np.random.default_rng(1)


def random_angles(n):
    # knee flexed 0.05..2.5 rad, other angle anywhere
    return np.column_stack([RNG.uniform(-np.pi, np.pi, n), RNG.uniform(0.05, 2.5, n)])


def test_stance_tip_and_jacobian_are_the_papers_eq5_eq6():
    ch = chain(P, Phase.STANCE)
    l1, l2 = P.l1, P.l2
    for th3, th2 in random_angles(20):
        x = l1 * np.cos(th2 + th3) + l2 * np.cos(th3)
        z = l1 * np.sin(th2 + th3) + l2 * np.sin(th3)
        J = np.array(
            [
                [-l1 * np.sin(th2 + th3) - l2 * np.sin(th3), -l1 * np.sin(th2 + th3)],
                [l1 * np.cos(th2 + th3) + l2 * np.cos(th3), l1 * np.cos(th2 + th3)],
            ]
        )
        np.testing.assert_allclose(tip_position(ch, np.array([th3, th2])), [x, z], atol=1e-15)
        np.testing.assert_allclose(jacobian(ch, np.array([th3, th2])), J, atol=1e-15)


def test_swing_tip_follows_the_angle_conventions():
    # hip extension theta1 > 0 swings the knee backwards; the ankle angle is the shank's
    # absolute angle, with theta1 + theta2 + theta3 = pi/2.
    ch = chain(P, Phase.SWING)
    for th1, th2 in random_angles(20):
        th3 = np.pi / 2 - th1 - th2
        knee = P.l1 * np.array([np.sin(-th1), -np.cos(th1)])
        ankle = knee - P.l2 * np.array([np.cos(th3), np.sin(th3)])
        np.testing.assert_allclose(tip_position(ch, np.array([th1, th2])), ankle, atol=1e-15)
    assert tip_position(ch, np.array([0.3, 0.0]))[0] < 0  # extension: foot behind


@pytest.mark.parametrize("phase", list(Phase))
def test_jacobian_equals_finite_differences(phase):
    ch = chain(P, phase)
    eps = 1e-6
    for q in random_angles(50):
        fd = np.column_stack(
            [(tip_position(ch, q + eps * e) - tip_position(ch, q - eps * e)) / (2 * eps) for e in np.eye(2)]
        )
        np.testing.assert_allclose(jacobian(ch, q), fd, atol=1e-9)


@pytest.mark.parametrize("phase", list(Phase))
def test_jacobian_dot_qdot_equals_finite_differences(phase):
    ch = chain(P, phase)
    eps = 1e-6
    for q in random_angles(20):
        qd = RNG.normal(size=2)
        fd = (jacobian(ch, q + eps * qd) - jacobian(ch, q - eps * qd)) / (2 * eps) @ qd
        np.testing.assert_allclose(jacobian_dot_qdot(ch, q, qd), fd, atol=1e-8)


@pytest.mark.parametrize("phase", list(Phase))
def test_inverse_kinematics_inverts_forward_kinematics_over_the_workspace(phase):
    ch = chain(P, phase)
    for q in random_angles(300):
        p = tip_position(ch, q)
        q_ik = inverse_kinematics(ch, p)
        np.testing.assert_allclose(tip_position(ch, q_ik), p, atol=1e-12)
        # same branch (knee flexed): the angles themselves come back, modulo 2 pi
        np.testing.assert_allclose(np.angle(np.exp(1j * (q_ik - q))), 0, atol=1e-7)
    # and a polar grid of targets covering the reachable annulus
    for rho in np.linspace(0.01, 0.4, 15):
        for phi in np.linspace(-np.pi, np.pi, 25):
            p = rho * np.array([np.cos(phi), np.sin(phi)])
            q = inverse_kinematics(ch, p)
            assert q[1] >= 0
            np.testing.assert_allclose(tip_position(ch, q), p, atol=1e-7)


@pytest.mark.parametrize("phase", list(Phase))
def test_unreachable_target_raises_a_value_error_naming_target_and_reach(phase):
    ch = chain(LegParameters(l1=0.25, l2=0.2), phase)
    for target in ([0.5, 0.1], [0.02, -0.01]):
        with pytest.raises(UnreachableError) as err:
            inverse_kinematics(ch, np.array(target))
        assert isinstance(err.value, ValueError)
        msg = str(err.value)
        assert f"{target[0]:.4f}" in msg and "[0.0500, 0.4500]" in msg and phase.value in msg


@pytest.mark.parametrize("phase", list(Phase))
def test_joint_reference_rates_match_the_path(phase):
    ch = chain(P, phase)
    # a circle inside the workspace: p(t), v(t), a(t) analytically
    c, rad, w = (np.array([0.05, 0.3]) if phase is Phase.STANCE else np.array([0.05, -0.3])), 0.04, 3.0

    def path(t):
        e = np.array([np.cos(w * t), np.sin(w * t)])
        n = np.array([-np.sin(w * t), np.cos(w * t)])
        return c + rad * e, rad * w * n, -rad * w**2 * e

    dt = 1e-5
    for t in np.linspace(0, 2, 9):
        q, qd, qdd = joint_reference(ch, *path(t))
        qm, qdm, _ = joint_reference(ch, *path(t - dt))
        qp, qdp, _ = joint_reference(ch, *path(t + dt))
        np.testing.assert_allclose(qd, (qp - qm) / (2 * dt), atol=1e-6)
        np.testing.assert_allclose(qdd, (qdp - qdm) / (2 * dt), atol=1e-4)


@pytest.mark.parametrize("phase", list(Phase))
def test_full_angles_satisfy_the_upright_trunk_flat_foot_constraint(phase):
    ch = chain(P, phase)
    q2, qd2 = np.array([0.4, 0.3]), np.array([-1.0, 2.0])
    q, qd = full_angles(ch, q2, qd2)
    assert q.sum() == pytest.approx(np.pi / 2) and qd.sum() == pytest.approx(0.0)
    np.testing.assert_array_equal(q[list(ch.joints)], q2)
