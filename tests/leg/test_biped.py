"""The biped's dynamics (`cosim.leg.biped`) against MuJoCo on the same model, generated
here from the same parameters, and its kinematic interface against finite differences."""

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from cosim.leg import LegParameters
from cosim.leg.biped import (
    N_DOF, POINTS, BipedParameters, bias_forces, energy, foot_angle, foot_angle_jacobian, mass_matrix,
    point_bias_acceleration, point_jacobian, points,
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
