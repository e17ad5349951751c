"""The push estimator (residual of the equations of motion) and the co-contraction law."""

import math

import numpy as np
import pytest

from cosim.leg import (DistributionParameters, GaitParameters, LegParameters, Phase, Simulator, distribute,
                       gravity_torque, jacobian, moment_arms)
from cosim.leg.stiffness_control import PushEstimator, StiffnessControl, StiffnessControlParameters

PARAMS = LegParameters()


def estimation_error(h: float, push: np.ndarray) -> np.ndarray:
    """Estimate minus push (N) after 20 ms of the simulator (RK4 of the chain under muscle
    forces and a known hip force, step h); the estimator sees only the angles, the rates
    and the muscle forces."""
    sim = Simulator(PARAMS, GaitParameters(n_steps=1, step_period=1.0))
    ch = sim.chain
    joints = list(ch.joints)
    M = moment_arms(PARAMS.r)
    estimator = PushEstimator(ch, filter_time=0.0)
    for _ in range(round(0.02 / h)):
        f = distribute(gravity_torque(ch, sim.y[0:2]), Phase.STANCE, PARAMS,
                       DistributionParameters(pretension=(0, 50, 0, 50))).forces  # change with the posture
        sim.step(f.reshape(1, 9), h, tuple(push))
        observed = sim.observe()[0][0]
        estimate = estimator.update(observed[0:3][joints], observed[3:6][joints], M[joints] @ f, h)
    return estimate - push


def test_estimator_recovers_a_push_on_the_simulated_leg_to_first_order_in_the_step():
    """The backward difference of the rates is the step's mean acceleration: the error is
    O(h) (3 N of 65 N at the co-simulation's 1 ms, 0.03 N at 10 us)."""
    push = np.array([60.0, -25.0])
    coarse, fine = estimation_error(1e-4, push), estimation_error(1e-5, push)
    assert np.linalg.norm(fine) < 0.05
    assert 8 < np.linalg.norm(coarse) / np.linalg.norm(fine) < 12


def test_pretension_follows_the_push_and_falls_after_it():
    ch = Simulator(PARAMS, GaitParameters(n_steps=1, step_period=1.0)).chain
    p = StiffnessControlParameters(gain=0.5, max_pretension=400.0, threshold=5.0, rise_time=0.01, fall_time=0.05,
                                   filter_time=0.0)
    control = StiffnessControl(ch, PARAMS.r, (0.0, 10.0, 0.0, 10.0), p)
    q2, qd2 = np.array([1.5, 0.4]), np.zeros(2)
    force = np.array([30.0, 0.0])
    tau = gravity_torque(ch, q2) - jacobian(ch, q2).T @ force   # the leg at rest under the push
    dt = 1e-3
    for _ in range(300):
        pretension = control.update(q2, qd2, tau, dt)
    assert control.estimator.estimate == pytest.approx(force, abs=1e-9)
    load = np.abs(jacobian(ch, q2).T @ force)  # (ankle, knee)
    expected = np.minimum(400.0, 0.5 * load / PARAMS.r)
    assert pretension == pytest.approx([0.0, 10 + expected[1], 0.0, 10 + expected[0]], rel=1e-9)
    # the push is gone: the added pretension decays as exp(-t / fall_time)
    tau = gravity_torque(ch, q2)
    control.update(q2, qd2, tau, dt)  # the estimate drops to zero at once (no filter)
    start = control.extra.copy()
    for _ in range(50):
        pretension = control.update(q2, qd2, tau, dt)
    assert control.extra == pytest.approx(start * math.exp(-50 * dt / 0.05), rel=1e-9)
