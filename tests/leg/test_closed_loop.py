"""End to end with ideal muscles (force = reference): the controller drives the forward
simulator of the paper's single stance leg under a 100 N push."""

import numpy as np
import pytest

from cosim.leg import (
    MUSCLES,
    ControlParameters,
    Controller,
    DistributionParameters,
    GaitParameters,
    LegParameters,
    Push,
    Simulator,
    hip,
    moment_arms,
    total_stretch,
)
H = 1e-3  # communication step (s)
STANCE = GaitParameters(step_period=1.0, n_steps=1)
WALK = GaitParameters()
PUSH = Push(force=(100.0, 0.0), start=0.3)


def run(params, gait, known, method="qp"):
    control = ControlParameters(distribution=DistributionParameters(method=method))
    ctl = Controller(params, gait, control, known_force=PUSH if known else None)
    sim = Simulator(params, gait)
    log = {"dev": [], "cmds": []}
    for i in range(int(round(gait.duration / H))):
        t = i * H
        cmds = ctl(t, sim.legs)
        sim.step(np.array([c.forces for c in cmds]), H, PUSH(t))
        log["dev"].append(np.linalg.norm(sim.hip[0] - hip(gait, (i + 1) * H).p))
        log["cmds"].append(cmds)
    return sim, log


def test_stance_leg_holds_its_path_under_a_known_push_and_T5_tightens_when_needed():
    sim, log = run(LegParameters(), STANCE, known=True)
    assert max(log["dev"]) < 1e-4  # measured 1.7e-5 m
    t = np.arange(len(log["cmds"])) * H
    T5 = np.array([c[0].muscle_torques[4] for c in log["cmds"]])
    assert np.all(T5[t < PUSH.start] < 1e-12) and np.all(T5[t >= PUSH.start] > 10.0)
    # stance drives knee and ankle only: hip pair and biarticular hip-knee pair stay idle
    assert all(c[0].muscle_torques[0] == 0 == c[0].muscle_torques[2] for c in log["cmds"])
    # the paper's K = 3000 N/m cannot hold the push's ankle torque within 0.1 m of stretch
    flagged = [set(c[0].report.over_stretch) for c, s in zip(log["cmds"], t) if s >= PUSH.start]
    assert all({"e4", "e5"} <= f for f in flagged)
    assert all(c[0].report.ok for c, s in zip(log["cmds"], t) if s < PUSH.start)


def test_stance_leg_rejects_an_unknown_push_by_feedback_alone():
    # the controller does not know the push; a 10 kg body makes the disturbance finite
    sim, log = run(LegParameters(body_mass=10.0), STANCE, known=False)
    dev = np.array(log["dev"])
    t = np.arange(len(dev)) * H
    assert dev[t < PUSH.start].max() < 1e-4
    assert 1e-3 < dev.max() < 0.035  # measured 0.024 m: PD stiffness, no integral action


@pytest.mark.parametrize("method", ["minimum_norm", "infinity_norm"])
def test_other_distributions_also_hold_the_stance_leg_with_ideal_muscles(method):
    sim, log = run(LegParameters(), STANCE, known=True, method=method)
    assert max(log["dev"]) < 1e-4
    if method == "minimum_norm":  # unbounded: the biarticular extensor would have to push
        assert any("e5" in c.report.push for cmds in log["cmds"] for c in cmds)


def test_motor_references_give_the_force_at_the_measured_joint_displacement():
    params = LegParameters()
    ctl = Controller(params, STANCE, known_force=PUSH)
    sim = Simulator(params, STANCE)
    M = moment_arms(params.r)
    mp = ControlParameters().muscle
    prev, err = None, []
    for i in range(int(round(STANCE.duration / H))):
        cmds = ctl(i * H, sim.legs)
        for c, s in zip(cmds, sim.legs):
            np.testing.assert_allclose(c.motor_position - M.T @ s.q, total_stretch(c.forces, mp), atol=1e-15)
            assert c.forces.shape == (len(MUSCLES),) and c.q_des.shape == (3,)
        if prev is not None:
            err.append(np.max(np.abs(cmds[0].motor_velocity - (cmds[0].motor_position - prev) / H)))
        prev = cmds[0].motor_position
        sim.step(np.array([c.forces for c in cmds]), H, PUSH(i * H))
    # the velocity reference is the rate of the position reference (backward difference,
    # O(H)), except where a pair hands its torque over from one side to the other (the
    # force reference has a kink there; worst seen 8e-3 m/s at one step); the rate uses
    # the feedforward force only
    speed = np.max(np.abs(cmds[0].motor_velocity))
    assert np.percentile(err, 95) < 0.02 * speed  # measured 0.8 %: feedback moves the force off the plan


def test_a_single_stance_leg_needs_a_one_step_gait():
    with pytest.raises(ValueError, match="n_steps"):
        Controller(LegParameters(), WALK)
