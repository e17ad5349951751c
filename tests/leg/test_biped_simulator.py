"""The biped on the ground (`cosim.leg.biped_simulator`, `cosim.leg.contact`): energy,
drop, standing, friction and end stops against the mechanics they must obey."""

from dataclasses import replace

import numpy as np
import pytest

from cosim.leg.biped import (
    CONTACT_POINTS, JOINTS, POINTS, BipedParameters, ContactParameters, JointLimits, bias_forces, centre_of_mass,
    point_jacobian, points, standing_pose,
)
from cosim.leg.biped_simulator import OBSERVATION, BipedSimulator
from cosim.leg.contact import contact_force, limit_torque

P = BipedParameters()
H = 1e-3
WEIGHT = P.total_mass * P.leg.gravity
Q_STAND = standing_pose(P, knee=0.2)
# joint hold recomputed every step and held over it, as a controller does; the ankle's
# damping is limited by the foot's small inertia: max eig(h M^-1 KD) = 1.15 < 2 in the air
KP = np.array([300.0, 300.0, 300.0] * 2)
KD = np.array([10.0, 3.0, 1.0] * 2)
ENERGY, FZ, CONTACT = OBSERVATION.offset("energy"), OBSERVATION.slice("fz"), OBSERVATION.slice("contact")
MASSES = {"trunk_com": P.trunk_mass} | {f"{b}_{s}": m for s in "LR" for b, m in
                                       (("thigh_com", P.leg.m1), ("shank_com", P.leg.m2), ("foot_com", P.foot_mass))}


def static_generalised_force(p: BipedParameters, q) -> np.ndarray:
    """h(q, 0) - sum J_c^T F_c(q) with the static contact forces: what the joints must
    supply to hold q still (its first three rows, unactuated, must vanish)."""
    out = bias_forces(p, q, np.zeros(9))
    for k in CONTACT_POINTS:
        name = POINTS[k]
        out -= point_jacobian(p, q, name).T @ contact_force(p, points(p, q)[name][1], 0.0, 0.0)
    return out


TAU_STAND = static_generalised_force(P, Q_STAND)[3:]


def hold(sim: BipedSimulator, q_ref=Q_STAND) -> np.ndarray:
    """Static torques of the standing pose plus a PD hold."""
    return TAU_STAND + KP * (q_ref[3:] - sim.q[3:]) - KD * sim.qd[3:]


def run(sim: BipedSimulator, seconds: float, torque=hold, force=(0.0, 0.0)) -> np.ndarray:
    """Observations (steps x OBSERVATION.size) of `seconds` of 1 ms steps."""
    return np.array([sim.step(H, torque(sim), force).copy() for _ in range(round(seconds / H))])


def test_centre_of_mass_weighs_the_bodies():
    q = np.array([0.1, 0.45, 0.2, -0.3, 0.5, 1.2, 0.4, 0.2, 1.3])
    pts = points(P, q)
    expected = sum(m * pts[name] for name, m in MASSES.items()) / P.total_mass
    assert np.allclose(centre_of_mass(P, q), expected, rtol=0, atol=1e-15)


def test_passive_biped_in_the_air_conserves_energy():
    """No contact, no end stop, no damping: RK4 keeps kinetic + potential energy."""
    free = replace(P, limits=JointLimits(hip=(-9, 9), knee=(-9, 9), ankle=(-9, 9)))
    q0 = Q_STAND + np.r_[0.0, 6.0, np.zeros(7)]
    qd0 = np.array([0.3, 0.5, -0.4, 1.0, -1.5, 2.0, -0.5, 1.0, -2.0])
    sim = BipedSimulator(free, q0, qd0, substeps=10, method="rk4")
    e0 = sim.observation[ENERGY]
    energies = run(sim, 1.0, torque=lambda s: np.zeros(6))[:, ENERGY]
    assert sim.q[1] > 1.0  # still in the air
    assert np.abs(energies - e0).max() < 1e-9 * e0


@pytest.mark.parametrize("method, substeps", [("rk4", 20), ("implicit", 4)])
def test_contact_and_end_stops_only_take_energy(method, substeps):
    """A passive biped dropped from 5 cm collapses onto its stops and the ground. With
    RK4 x 20 (integration error ~1e-13 J) the energy never rises; the default linearly
    implicit Euler never exceeds the initial energy (its own per-step error, measured
    0.02 J in this run, is not the contact's)."""
    q0 = Q_STAND + np.r_[0.0, 0.05, np.zeros(7)]
    sim = BipedSimulator(P, q0, substeps=substeps, method=method)
    e0 = sim.observation[ENERGY]
    energies = np.r_[e0, run(sim, 0.8, torque=lambda s: np.zeros(6))[:, ENERGY]]
    if method == "rk4":
        assert np.diff(energies).max() < 1e-9
    assert energies.max() <= e0 + 1e-9
    assert energies[-1] < e0 - 10.0  # it did fall and lose energy


def test_standing_pose_is_a_static_equilibrium():
    """Unactuated rows of the static balance vanish: weight carried, centre of pressure
    under the centre of mass (solved by `standing_pose`, checked here through M's bias
    and the contact Jacobians)."""
    for knee in (0.0, 0.2, 0.6):
        residual = static_generalised_force(P, standing_pose(P, knee=knee))[:3]
        assert np.abs(residual).max() < 1e-9 * WEIGHT


def test_standing_still_carries_the_weight_with_the_pressure_under_the_mass():
    sim = BipedSimulator(P, Q_STAND)
    run(sim, 2.0)
    obs = sim.observed()
    assert obs["fz"].sum() == pytest.approx(WEIGHT, rel=1e-3)
    assert obs["fz"][0] == pytest.approx(obs["fz"][1], rel=1e-9)  # both feet alike
    cop = (obs["cop"] * obs["fz"]).sum() / obs["fz"].sum()
    assert cop == pytest.approx(centre_of_mass(P, sim.q)[0], abs=1e-4)
    assert np.abs(sim.q - Q_STAND).max() < 1e-4  # stood still
    assert obs["contact"].min() == 1.0


def test_drop_from_5_cm_comes_to_rest_without_jitter():
    """Dropped from 5 cm with the joints held, the biped lands, bounces and settles: after
    2 s every contact stays closed, the ground carries the weight within 1 %, no point is
    deeper than 2 mm (the standing load puts the heels 1.3 mm deep), and the forces change
    smoothly (no step-to-step alternation, which a stiff contact integrated unstably
    shows)."""
    q0 = Q_STAND + np.r_[0.0, 0.05, np.zeros(7)]
    obs = run(BipedSimulator(P, q0), 3.0)
    fz = obs[:, FZ].sum(axis=1)
    assert fz.max() > 5 * WEIGHT  # it did land hard
    settled = obs[2000:]
    assert settled[:, CONTACT].min() == 1.0
    assert np.abs(settled[:, FZ].sum(axis=1) - WEIGHT).max() < 0.01 * WEIGHT
    assert settled[:, OBSERVATION.slice("penetration")].max() < 2e-3
    point_fz = settled[:, OBSERVATION.slice("point_fz")]
    change = np.diff(point_fz, axis=0)
    assert np.abs(change).max() < 0.5  # N per 1 ms step
    sign_flips = (np.diff(np.sign(change), axis=0) != 0).sum(axis=0)
    assert sign_flips.max() <= 10


@pytest.mark.parametrize("load", [0.5, 1.5])
def test_a_push_beyond_friction_slides_the_feet_and_below_it_they_stick(load):
    """Low friction (mu = 0.05, so that the push does not tip the biped over) and a forward
    hip push of `load` mu m g. Beyond mu the feet slide with the friction at mu F_z and the
    body accelerates at (F - mu m g) / m; below it they creep at the regularisation's
    speed v_s r / sqrt(1 - r^2), r = F / (mu m g). Both measured over the second half
    second, after the legs' elastic lean and the friction's build-up with slip speed."""
    slippery = replace(P, contact=replace(P.contact, friction=0.05))
    q0 = standing_pose(slippery, knee=0.2)
    tau = static_generalised_force(slippery, q0)[3:]
    sim = BipedSimulator(slippery, q0)
    force = load * slippery.contact.friction * WEIGHT

    def torque(s):
        return tau + KP * (q0[3:] - s.q[3:]) - KD * s.qd[3:]

    ankle, speed, obs = [], [], []
    for _ in range(2):
        obs.append(run(sim, 0.5, torque=torque, force=(force, 0.0)))
        ankle.append(points(slippery, sim.q)["ankle_L"][0])
        speed.append(sim.qd[0])
    obs = np.concatenate(obs)
    if load > 1:
        acceleration = (force - slippery.contact.friction * WEIGHT) / P.total_mass
        assert (speed[1] - speed[0]) / 0.5 == pytest.approx(acceleration, rel=0.05)
        demand = obs[-1, OBSERVATION.slice("friction_demand")]
        assert demand == pytest.approx([0.05, 0.05], rel=0.02)
    else:
        creep = slippery.contact.slip_speed * load / np.sqrt(1 - load**2)
        assert (ankle[1] - ankle[0]) / 0.5 == pytest.approx(creep, rel=0.1)
    assert obs[:, CONTACT].min() == 1.0  # no foot lifted: it slid, it did not tip


def test_an_end_stop_is_hit_reported_and_holds_the_knee():
    """In the air, 10 N m extending both knees for 0.3 s: the knees run into their stop at
    0 deg and stay within the stop's static give (10 N m / k_s = 0.57 deg) plus overshoot."""
    q0 = Q_STAND + np.r_[0.0, 2.0, np.zeros(7)]
    sim = BipedSimulator(P, q0)
    tau = np.array([0.0, -10.0, 0.0, 0.0, -10.0, 0.0])
    obs = run(sim, 0.3, torque=lambda s: tau)
    knee = OBSERVATION.offset("limit_torque") + JOINTS.index("knee_L")
    assert obs[0, knee] == 0.0 and obs[-1, knee] > 0.0  # not at first, then pushing back
    assert sim.limits_hit() == ("knee_L", "knee_R")
    assert limit_torque(P, JOINTS.index("knee_L"), sim.q[4], sim.qd[4]) == pytest.approx(obs[-1, knee])
    assert sim.q[4] > -np.radians(1.0)
    assert sim.q[4] == pytest.approx(-10.0 / P.limits.stiffness, rel=0.05)  # settled on the stop


def test_stance_push_cannot_hyperextend_the_knee():
    """Standing, the knees are pushed into extension by 20 N m each for 0.5 s: the stop
    holds them above -2 deg (its static give is 20 N m / k_s = 1.15 deg; the paper's
    stance_push reached -15 deg with no stop)."""
    sim = BipedSimulator(P, Q_STAND)
    tau = TAU_STAND + np.array([0.0, -20.0, 0.0, 0.0, -20.0, 0.0])
    obs = run(sim, 0.5, torque=lambda s: tau)
    knee = OBSERVATION.offset("limit_torque") + JOINTS.index("knee_L")
    assert (obs[:, knee] > 0).any()
    assert min(sim.q[4], sim.q[7]) > -np.radians(2.0)


def test_the_implicit_step_converges_at_first_order_on_a_landing():
    """Hip path of a 2 cm drop (0.3 s, joints held) against RK4 at 100 substeps: doubling the
    substeps of the linearly implicit Euler halves the error (README, the measurement)."""
    q0 = Q_STAND + np.r_[0.0, 0.02, np.zeros(7)]

    def hip_path(method, substeps):
        sim = BipedSimulator(P, q0, substeps=substeps, method=method)
        return np.array([(sim.step(H, hold(sim)), sim.q[:2].copy())[1] for _ in range(300)])

    reference = hip_path("rk4", 100)
    errors = [np.abs(hip_path("implicit", n) - reference).max() for n in (4, 8, 16)]
    assert errors[0] < 5e-3
    for coarse, fine in zip(errors, errors[1:]):
        assert 1.6 < coarse / fine < 2.5
