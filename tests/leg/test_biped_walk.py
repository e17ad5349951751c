"""The walk's one-call step (`cosim.leg.biped_walk`) against the plant and the controller
called one by one (`BipedSimulator.step`, `BipedController.commands_into`) and a straightforward
numpy computation of the bookkeeping (tau = M f, x_joint = M^T q, v_joint = M^T qd, the knee
and ankle points, the hip's distance from the plan), to 1e-10, over a stretch of walking."""

import numpy as np

from cosim.leg import MUSCLES, BipedController, BipedParameters, BipedSimulator, GaitParameters, moment_arms, points
from cosim.leg.biped_control import LEG, ROBOT
from cosim.leg.biped_simulator import OBSERVATION
from cosim.leg.biped_walk import BODY, INPUTS, LEG_BODY, BipedWalk, block_offsets, blocks

P = BipedParameters()
GAIT = GaitParameters(step_length=0.08, hip_height=0.39, n_steps=4)
RNG = np.random.default_rng(11)
USED = ("e1", "f1", "e2", "f2", "e4", "f4")  # not all nine: the unused forces stay 0


def test_blocks_are_the_layouts_one_after_another():
    at = block_offsets(USED)
    sizes = {name: layout.size * (2 if per_side else 1) for name, layout, per_side in blocks(USED)}
    assert list(at) == ["inputs", "forces", "body", "observation", "robot", "leg_body", "legs"]
    assert at["forces"] == INPUTS.size and sizes["forces"] == 2 * len(USED)
    assert at["legs"] + sizes["legs"] == sum(sizes.values())


def test_one_call_step_is_the_plant_and_the_controller_called_one_by_one():
    """Both paths from the same start under the same (random) muscle forces and hip force:
    the plant's state, its observation and the controller's rows agree to 1e-10 (they are
    the same kernels), the bookkeeping equals numpy's to 1e-10."""
    at = block_offsets(USED)
    size = sum(layout.size * (2 if per_side else 1) for _, layout, per_side in blocks(USED))
    values = np.zeros(size)
    controller, reference = BipedController(P, GAIT), BipedController(P, GAIT)
    q0, qd0 = controller.initial_state(1e-3)
    walk = BipedWalk(BipedSimulator(P, q0, qd0), controller, USED, values)
    plant = BipedSimulator(P, q0, qd0)
    M = moment_arms(P.leg.r)
    robot, legs, forces = np.zeros(ROBOT.size), np.zeros((2, LEG.size)), np.zeros((2, 9))
    used = [MUSCLES.index(m) for m in USED]
    walk.publish(0.0, (0.0, 0.0))
    h = 1e-3
    for i in range(1, 301):
        t, known = i * h, (3.0 * np.sin(i * h), -1.0)
        f = RNG.uniform(0.0, 40.0, size=(2, len(USED)))
        push = RNG.normal(scale=5.0, size=2)
        values[at["inputs"]:at["inputs"] + 2] = push
        values[at["forces"]:at["forces"] + f.size] = f.ravel()
        walk.step(h, t, known)
        forces[:, used] = f
        tau = np.r_[M @ forces[0], M @ forces[1]]
        plant.step(h, tau, push)
        reference.commands_into(t, plant.q, plant.qd, plant.observation[OBSERVATION.slice("fz")], known, robot, legs)

        np.testing.assert_allclose(walk.simulator.y, plant.y, rtol=0, atol=1e-10)
        observation = values[at["observation"]:at["observation"] + OBSERVATION.size]
        np.testing.assert_allclose(observation, plant.observation, rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(values[at["robot"]:at["robot"] + ROBOT.size], robot, rtol=1e-10, atol=1e-10)
        rows = values[at["legs"]:at["legs"] + 2 * LEG.size].reshape(2, LEG.size)
        np.testing.assert_allclose(rows, legs, rtol=1e-10, atol=1e-10)

        q, qd, pts = plant.q, plant.qd, points(P, plant.q)
        body = BODY.unpack(values[at["body"]:at["body"] + BODY.size])
        assert (body["hip_x"], body["hip_z"], body["hip_vx"], body["hip_vz"], body["pitch_rate"]) == tuple(
            np.r_[q[:2], qd[:3]])
        assert (body["F_known_x"], body["F_known_z"]) == known
        planned = robot[ROBOT.offset("hip_x_planned")], robot[ROBOT.offset("hip_z_planned")]
        assert abs(body["hip_deviation"] - np.hypot(q[0] - planned[0], q[1] - planned[1])) < 1e-10
        leg_rows = values[at["leg_body"]:at["leg_body"] + 2 * LEG_BODY.size].reshape(2, LEG_BODY.size)
        for leg, side in enumerate("LR"):
            row, j = LEG_BODY.unpack(leg_rows[leg]), 3 + 3 * leg
            np.testing.assert_array_equal([row[f"q_{n}"] for n in ("hip", "knee", "ankle")], q[j:j + 3])
            np.testing.assert_array_equal([row[f"qd_{n}"] for n in ("hip", "knee", "ankle")], qd[j:j + 3])
            np.testing.assert_allclose(row["x_joint"], M.T @ q[j:j + 3], rtol=0, atol=1e-12)
            np.testing.assert_allclose(row["v_joint"], M.T @ qd[j:j + 3], rtol=0, atol=1e-12)
            torques = [row[f"tau_{n}_muscles"] for n in ("hip", "knee", "ankle")]
            np.testing.assert_allclose(torques, tau[3 * leg:3 * leg + 3], rtol=1e-12, atol=1e-10)
            np.testing.assert_allclose([row["knee_x"], row["knee_z"]], pts[f"knee_{side}"], rtol=0, atol=1e-12)
            np.testing.assert_allclose([row["ankle_x"], row["ankle_z"]], pts[f"ankle_{side}"], rtol=0, atol=1e-12)
    assert walk.simulator.time == plant.time
