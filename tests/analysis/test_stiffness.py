"""End-point stiffness against finite differences of the static leg, and co-contraction."""

import numpy as np
import pytest
from scipy.optimize import brentq

from cosim.analysis.leg import Muscles, Posture, StaticLeg
from cosim.analysis.stiffness import end_point_stiffness
from cosim.analysis.series import co_contraction_sweep
from cosim.leg import MUSCLES, LegParameters, MuscleParameters, Phase, full_angles, gravity_torque
from cosim.leg import inverse_kinematics, jacobian, moment_arms, total_stretch

LEG = StaticLeg(LegParameters(body_mass=3.0))
PAPER = Posture(np.array([-0.2454649278744674, 0.238472213327776, 1.577789041341588]))


def static_force(leg, phase, names, x_motor, end_point, mp):
    """Force (N) the leg exerts at `end_point` (m) with the motor cables held at x_motor (m):
    inverse kinematics, joint-side lengths M^T q, each muscle's force from its static law
    (spring and tendon in series) by root finding, chain torques, J^-T (tau - g)."""
    ch = leg.chain(phase)
    q2 = inverse_kinematics(ch, end_point)
    q, _ = full_angles(ch, q2, np.zeros(2))
    M = moment_arms(leg.params.r)[:, [MUSCLES.index(m) for m in names]]
    stretch = x_motor - M.T @ q
    f = np.array([brentq(lambda x: total_stretch(np.array([x]), mp)[0] - s, 0.0, 1e5, xtol=1e-14, rtol=1e-15)
                  if s > 0 else 0.0 for s in stretch])
    tau = M[list(ch.joints)] @ f
    return np.linalg.solve(jacobian(ch, q2).T, tau - gravity_torque(ch, q2))


@pytest.mark.parametrize("K3", [0.0, 3e7])
@pytest.mark.parametrize("phase", [Phase.STANCE, Phase.SWING])
def test_stiffness_equals_finite_differences_of_the_static_leg(phase, K3):
    rng = np.random.default_rng(7)
    mp = MuscleParameters(K=3000.0, K3=K3)
    names = MUSCLES  # all nine: hip muscles in stance (and ankle muscles in swing) cross the third joint
    for _ in range(5):
        knee, other = rng.uniform(0.3, 1.2), rng.uniform(-0.5, 0.5)
        q = np.array([np.pi / 2 - knee - (1.5 + other), knee, 1.5 + other]) if phase is Phase.STANCE else \
            np.array([other, knee, np.pi / 2 - knee - other])
        posture = Posture(q, phase)
        forces = rng.uniform(20, 300, len(names))
        ch = LEG.chain(phase)
        M = moment_arms(LEG.params.r)[:, [MUSCLES.index(m) for m in names]]
        x_motor = M.T @ q + total_stretch(forces, mp)
        p0 = LEG.end_point(posture)
        h = 1e-6
        fd = np.column_stack([
            -(static_force(LEG, phase, names, x_motor, p0 + h * e, mp)
              - static_force(LEG, phase, names, x_motor, p0 - h * e, mp)) / (2 * h) for e in np.eye(2)])
        K = end_point_stiffness(LEG, posture, names, forces, mp)
        assert K.force == pytest.approx(static_force(LEG, phase, names, x_motor, p0, mp), rel=1e-9, abs=1e-9)
        assert np.abs(K.matrix - fd).max() <= 1e-5 * np.abs(fd).max()
        assert ch.phase is phase


def test_co_contraction_keeps_linear_stiffness_and_raises_progressive():
    muscles = Muscles(("e2", "f2", "e4", "f4", "e5"), 2000.0)
    pretension = np.linspace(5, 200, 8)
    linear = co_contraction_sweep(LEG, PAPER, muscles, MuscleParameters(K=3000.0), pretension)
    progressive = co_contraction_sweep(LEG, PAPER, muscles, MuscleParameters(K=3000.0, K3=3e7), pretension)
    for column in ("k_major_N_per_m", "k_minor_N_per_m"):
        assert np.ptp(linear[column]) <= 1e-9 * linear[column].abs().max()
        assert np.all(np.diff(progressive[column]) > 0)
    # with K3 s^2 growing from 0, the progressive leg starts at the linear one's stiffness
    # and grows by more than the spring's own tangent ratio at the largest pretension's stretch
    assert progressive["k_major_N_per_m"].iloc[-1] > 2 * linear["k_major_N_per_m"].iloc[-1]
