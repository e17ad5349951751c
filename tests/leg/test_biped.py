"""The biped's dynamics (`cosim.leg.biped`) against MuJoCo on the same model, generated
here from the same parameters, and its kinematic interface against finite differences."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cosim.leg import LegParameters
from cosim.leg.biped import (
    FRAME_SIZE, N_DOF, POINTS, BipedParameters, _frames, bias_forces, energy, foot_angle, foot_angle_jacobian,
    mass_matrix, point_bias_acceleration, point_jacobian, points, selection,
)

# asymmetric links and an off-axis foot, so that swapped lengths or masses would show
P = BipedParameters(leg=LegParameters(m1=2.5, m2=1.5, l1=0.22, l2=0.18, com1=0.4, com2=0.35, inertia2=0.006),
                    trunk_mass=9.0, trunk_inertia=0.13, trunk_com=0.16, foot_mass=0.6, foot_com=(0.035, -0.02))
RNG = np.random.default_rng(11)


def mjcf(p: BipedParameters, timestep: float = 1e-4) -> str:
    """MuJoCo model of the biped: slide x, slide z, hinge pitch at the hip, hinges about +y
    (MuJoCo's positive rotation about +y turns +z towards +x: clockwise in the x-z plane,
    the sense of every coordinate of `biped`). At q = 0 the trunk is upright, the legs hang
    straight and the foot points up (its absolute angle pi/2), so the foot's centre of mass
    (forward, up) in the foot frame is (-up, forward) in the world."""
    leg = p.leg

    def inertial(x: float, z: float, mass: float, inertia: float) -> str:
        return f'<inertial pos="{x} 0 {z}" mass="{mass}" diaginertia="{inertia} {inertia} {inertia}"/>'

    fx, fz = p.foot_com
    legs = "".join(
        f'<body name="thigh_{s}">{inertial(0, -leg.lc1, leg.m1, leg.I1)}<joint name="hip_{s}" axis="0 1 0"/>'
        f'<body name="shank_{s}" pos="0 0 {-leg.l1}">{inertial(0, -leg.lc2, leg.m2, leg.I2)}'
        f'<joint name="knee_{s}" axis="0 1 0"/>'
        f'<body name="foot_{s}" pos="0 0 {-leg.l2}">{inertial(-fz, fx, p.foot_mass, p.foot_inertia)}'
        f'<joint name="ankle_{s}" axis="0 1 0"/></body></body></body>'
        for s in ("L", "R"))
    return (f'<mujoco><option gravity="0 0 {-leg.gravity}" timestep="{timestep}" integrator="RK4">'
            '<flag contact="disable"/></option><worldbody>'
            f'<body name="trunk">{inertial(0, p.trunk_com, p.trunk_mass, p.trunk_inertia)}'
            '<joint name="x" type="slide" axis="1 0 0"/><joint name="z" type="slide" axis="0 0 1"/>'
            f'<joint name="pitch" axis="0 1 0"/>{legs}</body></worldbody></mujoco>')


@pytest.fixture(scope="module")
def engine():
    model = mujoco.MjModel.from_xml_string(mjcf(P))
    return model, mujoco.MjData(model)


def random_state():
    q = np.r_[RNG.uniform(-1, 1, 2), RNG.uniform(-np.pi, np.pi, 7)]
    return q, RNG.uniform(-4, 4, N_DOF)


def test_mass_matrix_and_bias_equal_mujoco(engine):
    model, data = engine
    for _ in range(50):
        q, qd = random_state()
        data.qpos[:], data.qvel[:] = q, qd
        mujoco.mj_forward(model, data)
        M = np.zeros((N_DOF, N_DOF))
        mujoco.mj_fullM(model, data, M)
        ours = mass_matrix(P, q)
        assert np.abs(ours - M).max() <= 1e-9 * np.abs(M).max()
        h = bias_forces(P, q, qd)
        assert np.abs(h - data.qfrc_bias).max() <= 1e-9 * np.abs(data.qfrc_bias).max()


def test_contact_free_motion_agrees_with_mujoco_for_one_second(engine):
    """Passive with constant joint torques, no ground: our M and h integrated by DOP853 at
    1e-12 against MuJoCo's RK4 at 0.1 ms (its error ~1e-10 here)."""
    model, data = engine
    q0 = np.array([0.0, 1.0, 0.1, -0.3, 0.5, 1.2, 0.2, 0.1, 1.5])
    qd0 = np.array([0.3, 0.5, -0.4, 1.0, -1.5, 2.0, -0.5, 1.0, -2.0])
    tau = np.array([1.5, -0.8, 0.2, -1.0, 0.6, -0.1])
    generalised = selection().T @ tau
    assert np.array_equal(generalised, np.r_[np.zeros(3), tau])

    def rates(_t, y):
        q, qd = y[:N_DOF], y[N_DOF:]
        return np.r_[qd, np.linalg.solve(mass_matrix(P, q), generalised - bias_forces(P, q, qd))]

    ours = solve_ivp(rates, (0.0, 1.0), np.r_[q0, qd0], method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    mujoco.mj_resetData(model, data)
    data.qpos[:], data.qvel[:], data.qfrc_applied[:] = q0, qd0, generalised
    for _ in range(round(1.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
    assert np.abs(ours[:N_DOF] - data.qpos).max() < 1e-6
    assert np.abs(ours[N_DOF:] - data.qvel).max() < 1e-6


def numeric_jacobian(f, q, eps=1e-6):
    return np.stack([(f(q + eps * e) - f(q - eps * e)) / (2 * eps) for e in np.eye(N_DOF)], axis=-1)


def test_point_jacobians_and_bias_accelerations_are_the_derivatives_of_the_points():
    for _ in range(5):
        q, qd = random_state()
        for name in POINTS:
            J = point_jacobian(P, q, name)
            assert np.allclose(J, numeric_jacobian(lambda x: points(P, x)[name], q), atol=1e-8)
            # Jdot qd = d/dt (J(q) qd) at fixed qd = (dJ/dq . qd) qd
            Jdot = numeric_jacobian(lambda x: point_jacobian(P, x, name) @ qd, q)
            assert np.allclose(point_bias_acceleration(P, q, qd, name), Jdot @ qd, atol=1e-6)


def test_points_follow_the_documented_angles():
    """Knee, ankle, toe and trunk top from the joint conventions, written out here."""
    q = np.array([0.1, 0.45, 0.2, -0.3, 0.5, 1.2, 0.4, 0.2, 1.3])
    pts = points(P, q)
    leg = P.leg
    u = lambda a: np.array([np.cos(a), np.sin(a)])  # noqa: E731
    hip = q[:2]
    assert np.allclose(pts["trunk_top"], hip + P.trunk_height * u(np.pi / 2 - q[2]))
    for s, (h, k, a) in (("L", q[3:6]), ("R", q[6:9])):
        thigh = np.pi / 2 - q[2] - h  # knee -> hip
        shank = thigh - k  # ankle -> knee
        knee = hip - leg.l1 * u(thigh)
        ankle = knee - leg.l2 * u(shank)
        foot = shank - a
        assert np.allclose(pts[f"knee_{s}"], knee) and np.allclose(pts[f"ankle_{s}"], ankle)
        assert np.allclose(pts[f"toe_{s}"], ankle + P.toe * u(foot) - P.ankle_height * u(foot + np.pi / 2))
        assert foot_angle(q, 0 if s == "L" else 1) == pytest.approx(foot)
    for leg_index in (0, 1):
        assert np.allclose(foot_angle_jacobian(leg_index),
                           numeric_jacobian(lambda x: np.array(foot_angle(x, leg_index)), q))


def test_energy_is_kinetic_plus_potential():
    q, qd = random_state()
    potential = sum(m * P.leg.gravity * points(P, q)[c][1] for m, c in (
        (P.trunk_mass, "trunk_com"), (P.leg.m1, "thigh_com_L"), (P.leg.m2, "shank_com_L"), (P.foot_mass, "foot_com_L"),
        (P.leg.m1, "thigh_com_R"), (P.leg.m2, "shank_com_R"), (P.foot_mass, "foot_com_R")))
    assert energy(P, q, qd) == pytest.approx(0.5 * qd @ mass_matrix(P, q) @ qd + potential, rel=1e-12)


def test_parameters_are_validated_and_packed_by_their_layout():
    from cosim.leg.biped import PARAMETERS
    values = PARAMETERS.unpack(P.packed)
    assert values["body_mass"][PARAMETERS.field("body_mass").labels.index("trunk")] == P.trunk_mass
    assert values["point_x"][POINTS.index("toe_R")] == P.toe
    assert values["limit_min"][1] == P.limits.knee[0] == 0.0
    with pytest.raises(ValueError, match="body_mass"):
        BipedParameters(leg=LegParameters(body_mass=1.0))
    with pytest.raises(ValueError, match="trunk_mass"):
        replace(P, trunk_mass=0.0)


def test_body_frames_refuse_an_array_without_the_cosine_and_sine_columns():
    """The kernels do not check bounds: a 9 x 3 frame array (the layout before FRAME_SIZE)
    would be written past its end, so `_frames` refuses it."""
    q = np.zeros(9)
    with pytest.raises(ValueError, match="FRAME_SIZE"):
        _frames(P.packed, q, np.empty((9, 3)), np.empty((9, 3)))
    frame = np.empty((9, FRAME_SIZE))
    _frames(P.packed, q, frame, np.empty((9, 3)))
    np.testing.assert_allclose(frame[:, 3:], np.c_[np.cos(frame[:, 2]), np.sin(frame[:, 2])], rtol=0, atol=1e-15)
