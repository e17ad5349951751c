"""Chain dynamics of both phases against an independent sympy Lagrangian, structural
properties, energy conservation and inverse/forward dynamics consistency."""

import numpy as np
import pytest
import sympy as sp

from cosim.leg import (
    LegParameters,
    LegState,
    Phase,
    base_reaction,
    full_angles,
    chain,
    coriolis_matrix,
    forward_dynamics,
    gravity_torque,
    inverse_dynamics,
    jacobian,
    mass_matrix,
    mechanical_energy,
    tip_position,
)
from cosim.leg.simulator import Simulator
from cosim.leg.trajectory import GaitParameters

# an asymmetric leg, so that swapped lengths, masses or centres of mass would show
P = LegParameters(m1=2.5, m2=1.5, l1=0.22, l2=0.18, com1=0.4, com2=0.35, inertia2=0.006, body_mass=3.0)
RNG = np.random.default_rng(7)


def lagrangian_model(phase):
    """D, C, g (and the Lagrangian's own tip point) from world-frame positions written
    directly from the documented angle conventions, with base acceleration (ax, az)."""
    a, b = sp.symbols("a b")  # stance: (theta3, theta2); swing: (theta1, theta2)
    ad, bd = sp.symbols("ad bd")
    ax, az, g = sp.symbols("ax az g")
    t = sp.Symbol("t")
    A, B = sp.Function("A")(t), sp.Function("B")(t)
    u = lambda phi: sp.Matrix([sp.cos(phi), sp.sin(phi)])  # noqa: E731
    if phase is Phase.STANCE:
        th3, th2 = A, B
        knee = P.l2 * u(th3)
        hip = knee + P.l1 * u(th2 + th3)
        com_shank = knee + (P.lc2 / P.l2) * (sp.zeros(2, 1) - knee)  # lc2 from the knee
        com_thigh = hip + (P.lc1 / P.l1) * (knee - hip)  # lc1 from the hip
        bodies = [(P.m2, com_shank, th3, P.I2), (P.m1, com_thigh, th2 + th3, P.I1), (P.body_mass, hip, None, 0)]
        tip = hip
    else:
        th1, th2 = A, B
        th3 = sp.pi / 2 - th1 - th2
        knee = P.l1 * sp.Matrix([-sp.sin(th1), -sp.cos(th1)])
        ankle = knee - P.l2 * u(th3)
        com_thigh = (P.lc1 / P.l1) * knee
        com_shank = knee + (P.lc2 / P.l2) * (ankle - knee)
        bodies = [(P.m1, com_thigh, th1, P.I1), (P.m2, com_shank, th3, P.I2)]
        tip = ankle
    # kinetic energy in a frame translating with the base; base acceleration becomes
    # the inertial force -m a, i.e. potential m (g z + a . p)
    T, V = 0, 0
    for m, p, angle, inertia in bodies:
        v = p.diff(t)
        T += sp.Rational(1, 2) * m * (v.T * v)[0]
        if angle is not None:
            T += sp.Rational(1, 2) * inertia * angle.diff(t) ** 2
        V += m * (g * p[1] + ax * p[0] + az * p[1])
    L = T - V
    q, qd = [A, B], [A.diff(t), B.diff(t)]
    subs = {A.diff(t): ad, B.diff(t): bd}
    subs2 = {A.diff(t, 2): sp.Symbol("add"), B.diff(t, 2): sp.Symbol("bdd")}
    eom = [sp.diff(L.diff(qdi), t) - L.diff(qi) for qi, qdi in zip(q, qd)]
    eom = [e.subs(subs2).subs(subs).subs({A: a, B: b}) for e in eom]
    qdd = [sp.Symbol("add"), sp.Symbol("bdd")]
    D = sp.Matrix([[e.diff(x) for x in qdd] for e in eom])  # eom is linear in qdd
    rest = [e.subs({qdd[0]: 0, qdd[1]: 0}) for e in eom]
    G = [r.subs({ad: 0, bd: 0}) for r in rest]
    h = [r - gi for r, gi in zip(rest, G)]  # C(q, qd) qd
    args = (a, b, ad, bd, ax, az, g)
    return (
        sp.lambdify(args, D, "numpy"),
        sp.lambdify(args, sp.Matrix(h), "numpy"),
        sp.lambdify(args, sp.Matrix(G), "numpy"),
        sp.lambdify((a, b), tip.subs({A: a, B: b}), "numpy"),
    )


@pytest.mark.parametrize("phase", list(Phase))
def test_D_C_g_equal_an_independent_lagrangian(phase):
    D_s, h_s, G_s, tip_s = lagrangian_model(phase)
    ch = chain(P, phase)
    for _ in range(25):
        q = np.array([RNG.uniform(-np.pi, np.pi), RNG.uniform(0.05, 2.5)])
        qd = RNG.normal(scale=3.0, size=2)
        acc = RNG.normal(scale=5.0, size=2)
        args = (*q, *qd, *acc, P.gravity)
        np.testing.assert_allclose(mass_matrix(ch, q), D_s(*args), atol=1e-12)
        np.testing.assert_allclose(coriolis_matrix(ch, q, qd) @ qd, np.ravel(h_s(*args)), atol=1e-11)
        np.testing.assert_allclose(gravity_torque(ch, q, acc), np.ravel(G_s(*args)), atol=1e-11)
        np.testing.assert_allclose(tip_position(ch, q), np.ravel(tip_s(*q)), atol=1e-14)


def test_stance_terms_are_the_papers_eq8_to_eq10_for_uniform_rods():
    p = LegParameters()  # com at mid-link: lc from either end is l/2, as the paper uses
    ch = chain(p, Phase.STANCE)
    m1, m2, l2, lc1, lc2, I1, I2, g = p.m1, p.m2, p.l2, p.lc1, p.lc2, p.I1, p.I2, p.gravity
    for _ in range(10):
        th3, th2 = RNG.uniform(0, np.pi), RNG.uniform(0, 1.5)
        d3, d2 = RNG.normal(size=2)
        c2 = np.cos(th2)
        D = np.array(
            [
                [m2 * lc2**2 + m1 * (l2**2 + lc1**2 + 2 * l2 * lc1 * c2) + I1 + I2, m1 * (lc1**2 + l2 * lc1 * c2) + I1],
                [m1 * (lc1**2 + l2 * lc1 * c2) + I1, m1 * lc1**2 + I1],
            ]
        )
        k = m1 * l2 * lc1 * np.sin(th2)
        C = np.array([[-k * d2, -k * (d2 + d3)], [k * d3, 0.0]])
        G = np.array(
            [
                (m2 * lc2 + m1 * l2) * g * np.cos(th3) + m1 * lc1 * g * np.cos(th2 + th3),
                m1 * lc1 * g * np.cos(th2 + th3),
            ]
        )
        q, qd = np.array([th3, th2]), np.array([d3, d2])
        np.testing.assert_allclose(mass_matrix(ch, q), D, atol=1e-14)
        np.testing.assert_allclose(coriolis_matrix(ch, q, qd), C, atol=1e-14)
        np.testing.assert_allclose(gravity_torque(ch, q), G, atol=1e-13)


@pytest.mark.parametrize("phase", list(Phase))
def test_D_is_spd_and_Ddot_minus_2C_is_skew(phase):
    ch = chain(P, phase)
    eps = 1e-6
    for _ in range(50):
        q = np.array([RNG.uniform(-np.pi, np.pi), RNG.uniform(-np.pi, np.pi)])
        qd = RNG.normal(scale=3.0, size=2)
        D = mass_matrix(ch, q)
        np.testing.assert_array_equal(D, D.T)
        assert np.linalg.eigvalsh(D).min() > 0
        Ddot = (mass_matrix(ch, q + eps * qd) - mass_matrix(ch, q - eps * qd)) / (2 * eps)
        N = Ddot - 2 * coriolis_matrix(ch, q, qd)
        np.testing.assert_allclose(N + N.T, 0, atol=1e-8)


@pytest.mark.parametrize("phase", list(Phase))
def test_external_force_enters_as_the_virtual_work_of_the_tip(phase):
    # -J^T F (eq. 12-13): the torque that balances F is minus the gradient of F . p(q)
    ch = chain(P, phase)
    q, qd, qdd = np.array([1.3, 0.4]), np.array([0.2, -0.5]), np.array([1.0, 2.0])
    F = np.array([100.0, -30.0])
    eps = 1e-6
    grad = np.array([(F @ tip_position(ch, q + eps * e) - F @ tip_position(ch, q - eps * e)) / (2 * eps) for e in np.eye(2)])
    diff = inverse_dynamics(ch, q, qd, qdd, F) - inverse_dynamics(ch, q, qd, qdd)
    np.testing.assert_allclose(diff, -grad, atol=1e-7)


@pytest.mark.parametrize("phase", list(Phase))
def test_inverse_then_forward_dynamics_returns_the_planned_accelerations(phase):
    ch = chain(P, phase)
    for _ in range(30):
        q = np.array([RNG.uniform(-np.pi, np.pi), RNG.uniform(0.05, 2.5)])
        qd, qdd = RNG.normal(scale=3, size=2), RNG.normal(scale=20, size=2)
        F, acc = RNG.normal(scale=100, size=2), RNG.normal(scale=5, size=2)
        tau = inverse_dynamics(ch, q, qd, qdd, F, acc)
        np.testing.assert_allclose(forward_dynamics(ch, q, qd, tau, F, acc), qdd, rtol=1e-10, atol=1e-9)



def stance_base_reaction_model():
    """The ground's force on the stance chain as the generalised force of two base coordinates
    (xb, zb) added to the stance Lagrangian (positions written from the documented
    conventions), at xb = zb = 0 with the base at rest: R = d/dt dL/d(xb') - dL/dxb - F."""
    t = sp.Symbol("t")
    th3, th2, xb, zb = (sp.Function(n)(t) for n in ("th3", "th2", "xb", "zb"))
    u = lambda phi: sp.Matrix([sp.cos(phi), sp.sin(phi)])  # noqa: E731
    base = sp.Matrix([xb, zb])
    knee = base + P.l2 * u(th3)
    hip = knee + P.l1 * u(th2 + th3)
    bodies = [(P.m2, knee + (P.lc2 / P.l2) * (base - knee), th3, P.I2),
              (P.m1, hip + (P.lc1 / P.l1) * (knee - hip), th2 + th3, P.I1), (P.body_mass, hip, None, 0)]
    T = V = 0
    for m, p, angle, inertia in bodies:
        v = p.diff(t)
        T += sp.Rational(1, 2) * m * (v.T * v)[0] + (sp.Rational(1, 2) * inertia * angle.diff(t) ** 2 if angle is not None else 0)
        V += m * P.gravity * p[1]
    L = T - V
    a, b, ad, bd, add, bdd = sp.symbols("a b ad bd add bdd")
    subs = {th3.diff(t, 2): add, th2.diff(t, 2): bdd, th3.diff(t): ad, th2.diff(t): bd}
    rest = {xb.diff(t, 2): 0, zb.diff(t, 2): 0, xb.diff(t): 0, zb.diff(t): 0}
    eom = [(sp.diff(L.diff(c.diff(t)), t) - L.diff(c)).subs(rest).subs(subs).subs({th3: a, th2: b, xb: 0, zb: 0})
           for c in (xb, zb)]
    return sp.lambdify((a, b, ad, bd, add, bdd), sp.Matrix(eom), "numpy")


def test_stance_base_reaction_equals_the_lagrangian_constraint_force():
    """base_reaction (Newton on the links' centres of mass) against the generalised force of
    base coordinates in the Lagrangian, over random states, accelerations and tip forces."""
    reaction = stance_base_reaction_model()
    ch = chain(P, Phase.STANCE)
    for _ in range(25):
        q = np.array([RNG.uniform(0.3, 2.8), RNG.uniform(-1.0, 1.5)])
        qd, qdd, F = RNG.normal(scale=3.0, size=2), RNG.normal(scale=20.0, size=2), RNG.normal(scale=100.0, size=2)
        expected = np.ravel(reaction(*q, *qd, *qdd)) - F
        np.testing.assert_allclose(base_reaction(ch, q, qd, qdd, F), expected, rtol=1e-12, atol=1e-10)
    # at rest the ground carries the weight of the whole chain (body mass included)
    weight = (P.m1 + P.m2 + P.body_mass) * P.gravity
    np.testing.assert_allclose(base_reaction(ch, np.array([1.2, 0.5]), np.zeros(2), np.zeros(2)), [0.0, weight], atol=1e-12)


ENERGY_BOUND = 1e-6  # J, over 10 s of motion with energies of a few J


def rk4_step(f, y, h):
    """One classical Runge-Kutta step of dy/dt = f(y) over h (s)."""
    k1 = f(y)
    k2 = f(y + h / 2 * k1)
    k3 = f(y + h / 2 * k2)
    k4 = f(y + h * k3)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_passive_swing_leg_conserves_energy():
    ch = chain(P, Phase.SWING)
    y = np.array([0.8, 1.2, 0.0, 0.0])  # released from a raised, bent pose
    f = lambda y: np.r_[y[2:], forward_dynamics(ch, y[:2], y[2:], np.zeros(2))]  # noqa: E731
    E0 = mechanical_energy(ch, y[:2], y[2:])
    drift, travel = 0.0, 0.0
    for _ in range(10000):  # 10 s at 1 ms
        y = rk4_step(f, y, 1e-3)
        drift = max(drift, abs(mechanical_energy(ch, y[:2], y[2:]) - E0))
        travel = max(travel, abs(y[2]))
    assert drift < ENERGY_BOUND
    assert travel > 1.0  # it really swung


def test_passive_stance_leg_conserves_energy():
    # The stance simulator stepped with zero muscle forces. Upright, the leg falls and
    # whips through ~80 rad/s, which only measures RK4 at 1 ms; started below its ankle
    # it swings like a double pendulum about the fixed ankle, on the same equations.
    gait = GaitParameters(step_period=1.0, n_steps=1)
    ch = chain(P, Phase.STANCE)
    start = LegState(*full_angles(ch, np.array([-1.2, 0.9]), np.zeros(2)))
    sim = Simulator(P, gait, legs0=(start,))
    E0 = mechanical_energy(ch, sim.y[:2], sim.y[2:])
    drift, travel = 0.0, 0.0
    for _ in range(10000):  # 10 s at 1 ms
        sim.step(np.zeros((1, 9)), 1e-3)
        drift = max(drift, abs(mechanical_energy(ch, sim.y[:2], sim.y[2:]) - E0))
        travel = max(travel, abs(sim.y[2]))
    assert drift < ENERGY_BOUND
    assert travel > 1.0


def test_simulator_is_deterministic():
    gait = GaitParameters(step_period=1.0, n_steps=1)
    runs = []
    for _ in range(2):
        sim = Simulator(P, gait)
        f = np.linspace(0, 50, 9).reshape(1, 9)
        for _ in range(200):
            sim.step(f, 1e-3, (10.0, 0.0))
        runs.append(sim.y.copy())
    assert np.array_equal(runs[0], runs[1])


def test_hip_velocity_is_J_qdot():
    ch = chain(P, Phase.STANCE)
    q, qd = np.array([1.4, 0.3]), np.array([0.5, -0.2])
    eps = 1e-6
    v = (tip_position(ch, q + eps * qd) - tip_position(ch, q - eps * qd)) / (2 * eps)
    np.testing.assert_allclose(jacobian(ch, q) @ qd, v, atol=1e-9)
