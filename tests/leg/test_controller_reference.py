"""The float-kernel controller against a straightforward numpy computation of the same
law (pinv/svd/solve/lsq_linear on the full matrices, the plan evaluated three times),
to 1e-10 on random states, for every distribution method (the paper's stance leg)."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from cosim.leg import (
    MUSCLES,
    ControlParameters,
    Controller,
    DistributionParameters,
    GaitParameters,
    LegParameters,
    LegState,
    MuscleParameters,
    Phase,
    UnreachableError,
    chain,
)
from cosim.leg.muscles import TORQUE_MAP, moment_arms

RNG = np.random.default_rng(5)
P = LegParameters(m1=2.5, m2=1.5, l1=0.21, l2=0.2, com1=0.45, body_mass=4.0)
GENERATORS = {Phase.STANCE: [3, 1, 4], Phase.SWING: [0, 1, 2]}


def u(a):
    return np.array([np.cos(a), np.sin(a)])


def w(a):
    return np.array([-np.sin(a), np.cos(a)])


def terms(ch, q2, qd2):
    """J, Jdot qd, D, C, g of a chain from its matrices (eqs. 6, 8-10)."""
    s = np.array(ch.signs)
    qa, qb = s * q2 + np.array(ch.offsets)
    A, B = ch.proximal, ch.distal
    J = np.column_stack([A.length * w(qa) + B.length * w(qa + qb), B.length * w(qa + qb)]) * s
    wa, wb = s * qd2
    Jdqd = -(A.length * u(qa) * wa**2 + B.length * u(qa + qb) * (wa + wb) ** 2)
    k = B.mass * A.length * B.com * np.cos(qb)
    d22 = B.mass * B.com**2 + B.inertia
    D = np.outer(s, s) * np.array([[A.mass * A.com**2 + A.inertia + B.mass * A.length**2 + d22 + 2 * k, d22 + k],
                                   [d22 + k, d22]])
    h = -B.mass * A.length * B.com * np.sin(qb)
    C = np.outer(s, s) * np.array([[h * wb, h * (wa + wb)], [-h * wa, 0.0]])
    return J, Jdqd, D, C, (lambda g_eff: s * np.array([
        -(A.mass * A.com + B.mass * A.length) * g_eff @ w(qa) - B.mass * B.com * g_eff @ w(qa + qb),
        -B.mass * B.com * g_eff @ w(qa + qb)]))


def ik(ch, p):
    la, lb = ch.proximal.length, ch.distal.length
    c = np.clip((p @ p - la**2 - lb**2) / (2 * la * lb), -1, 1)
    qb = ch.signs[1] * np.arccos(c)
    qa = np.arctan2(p[1], p[0]) - np.arctan2(lb * np.sin(qb), la + lb * np.cos(qb))
    return np.array(ch.signs) * (np.array([qa, qb]) - np.array(ch.offsets))


def target(gait, t):
    """The stance leg's tip path (p, v, a): the hip relative to the ankle, and the base's
    acceleration (0), written out."""
    L, T, v = gait.step_length, gait.step_period, gait.step_length / gait.step_period
    hip = np.array([-L / 2 + v * t, gait.hip_height])
    return hip, np.array([v, 0.0]), np.zeros(2), np.zeros(2)


def torque(ch, q, qd, qdd, F, a_base):
    J, _, D, C, g = terms(ch, q, qd)
    return D @ qdd + C @ qd + g(np.array([0.0, -ch.gravity]) - a_base) - J.T @ F


def distribute(tau, phase, dp):
    g = GENERATORS[phase]
    A = TORQUE_MAP[np.ix_(sorted({Phase.STANCE: [2, 1], Phase.SWING: [0, 1]}[phase], reverse=phase is Phase.STANCE), g)]
    t_mn = np.linalg.pinv(A) @ tau
    n = np.linalg.svd(A)[2][-1]
    room = (dp.force_limit - np.array(dp.pretension + (0.0,))) * P.r
    lb, ub = np.r_[-room[:4], 0.0][g], room[g]
    if dp.method == "minimum_norm":
        t = t_mn
    elif dp.method == "infinity_norm":  # min max |T|: the best vertex of the piecewise-linear peak
        cand = [(-(t_mn[i] - sg * t_mn[j]) / (n[i] - sg * n[j])) for i in range(3) for j in range(i + 1, 3)
                for sg in (1, -1) if abs(n[i] - sg * n[j]) > 1e-12] + list(-t_mn / n)
        t = t_mn + n * min(cand, key=lambda s: np.max(np.abs(t_mn + n * s)))
    else:  # min |T| on the box: the feasible point of the null-space line closest to T_mn
        ends = np.array([(lb - t_mn) / n, (ub - t_mn) / n])  # n has no zero entry
        lo, hi = ends.min(axis=0).max(), ends.max(axis=0).min()
        if lo <= hi:
            t = np.clip(t_mn + n * np.clip(0.0, lo, hi), lb, ub)
        else:  # out of reach: bounded least squares
            t = lsq_linear(A, tau, bounds=(lb, ub), method="bvls").x
    T = np.zeros(5)
    T[g] = t
    pre = np.array(dp.pretension)
    f = np.r_[np.c_[pre + np.maximum(T[:4], 0) / P.r, pre + np.maximum(-T[:4], 0) / P.r].ravel(), T[4] / P.r]
    return T, f


def reference_command(ctl, t, state):
    c, gait = ctl.control, ctl.gait
    phase = Phase.STANCE
    ch = chain(P, phase)
    F = np.asarray(ctl.known_force(t), dtype=float)

    def plan(s):
        p, v, a, a_base = target(gait, s)
        q = ik(ch, p)
        J, _, _, _, _ = terms(ch, q, np.zeros(2))
        qd = np.linalg.solve(J, v)
        qdd = np.linalg.solve(J, a - terms(ch, q, qd)[1])
        return q, qd, qdd, a_base

    def feedforward(s):
        q, qd, qdd, a_base = plan(s)
        return distribute(torque(ch, q, qd, qdd, F, a_base), phase, c.distribution)[1]

    q_d, qd_d, qdd_d, a_base = plan(t)
    idx = list(ch.joints)
    q2, qd2 = state.q[idx], state.qd[idx]
    tau = torque(ch, q2, qd2, qdd_d + c.kp * (q_d - q2) + c.kd * (qd_d - qd2), F, a_base)
    T, f = distribute(tau, phase, c.distribution)
    rate = (feedforward(t + c.rate_step) - feedforward(t - c.rate_step)) / (2 * c.rate_step)
    mp = c.muscle
    fp = np.maximum(f, 0)
    s = fp / mp.K
    for _ in range(60):
        s = s - (mp.K * s + mp.K3 * s**3 - fp) / (mp.K + 3 * mp.K3 * s**2)
    M = moment_arms(P.r)
    x = M.T @ state.q + s + fp / mp.K_tendon
    xd = M.T @ state.qd + np.where(f >= 0, 1 / (mp.K + 3 * mp.K3 * s**2) + 1 / mp.K_tendon, 0) * rate
    return phase, T, f, x, xd, tau, idx


@pytest.mark.parametrize("method", ["qp", "minimum_norm", "infinity_norm"])
def test_controller_equals_the_straightforward_computation(method):
    gait = GaitParameters(step_period=1.0, n_steps=1)
    dp = DistributionParameters(method=method, pretension=(15.0, 5.0, 0.0, 30.0), force_limit=900.0)
    control = ControlParameters(distribution=dp, muscle=MuscleParameters(K3=2e6))
    ctl = Controller(P, gait, control, known_force=lambda t: (80.0 * np.sin(t), -20.0))
    ch = chain(P, Phase.STANCE)
    h = 1e-3
    saturated = 0
    for i in range(int(gait.duration / h) - 1):
        t = i * h  # consecutive steps, as in a co-simulation: the plan cache is exercised
        if i % 7:  # ... and every 7th step compared (the others only warm the cache)
            ctl(t, [LegState(np.array([0.1, 0.3, np.pi / 2 - 0.4]), np.zeros(3))])
            continue
        q2 = ik(ch, target(gait, t)[0]) + RNG.normal(scale=0.02, size=2)  # off the plan
        q = np.zeros(3)
        q[list(ch.joints)] = q2
        q[ch.free_joint] = np.pi / 2 - q2.sum()
        qd = RNG.normal(scale=0.5, size=3)
        qd[ch.free_joint] = -qd[list(ch.joints)].sum()
        state = LegState(q, qd)
        (cmd,) = ctl(t, [state])
        phase, T, f, x, xd, tau, idx = reference_command(ctl, t, state)
        assert cmd.phase is phase
        scale = 1 + np.max(np.abs(f))
        for got, want in ((cmd.muscle_torques, T), (cmd.forces, f), (cmd.tau[idx], tau)):
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-10 * scale)
        np.testing.assert_allclose(cmd.motor_position, x, rtol=0, atol=1e-10)
        np.testing.assert_allclose(cmd.motor_velocity, xd, rtol=0, atol=1e-10 * (1 + np.max(np.abs(xd))))
        assert cmd.report.push == tuple(m for m, fi in zip(MUSCLES, f) if fi < -1e-9)
        saturated += cmd.report.torque_error > 1e-9
    if method == "qp":  # both the exact split and the out-of-reach fallback were met
        assert 0 < saturated


def test_out_of_reach_names_the_planned_target():
    """A plan point out of reach is reported with the target the plan asked for (here the hip
    of the one-step stance plan extrapolated to 1.5 s: x = -L/2 + L t / T, z = H), not with
    the stand-in that keeps the kernel's arithmetic finite. First at t, then at t + rate_step."""
    gait = GaitParameters(step_length=0.1, step_period=1.0, n_steps=1, hip_height=0.394)
    ctl = Controller(LegParameters(), gait, ControlParameters())
    stand = LegState(np.array([0.1, 0.3, np.pi / 2 - 0.4]), np.zeros(3))
    edge = (np.sqrt(0.4**2 - 0.394**2) + 0.05) / 0.1  # s: the hip leaves the 0.4 m reach
    for t, x in ((1.5, -0.05 + 0.1 * 1.5), (edge - 5e-4, -0.05 + 0.1 * (edge + 5e-4))):
        with pytest.raises(UnreachableError, match=rf"stance leg: target \({x:.4f}, 0\.3940\) m is at"):
            ctl(t, [stand])
    assert ctl.first_unreachable(1.0) is None
    t, error = ctl.first_unreachable(1.5)
    assert edge <= t < edge + 1.5 / 200 and "stance leg: target" in str(error)  # sampled 200 times per 1 s step
