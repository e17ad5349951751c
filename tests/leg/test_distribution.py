"""Torque distribution: eq. (14) and its stance twin, the bounded QP, the infinity norm."""

import numpy as np
import pytest
from scipy.optimize import linprog

from cosim.leg import DistributionParameters, LegParameters, Phase, distribute
from cosim.leg.muscles import TORQUE_MAP

P = LegParameters()
RNG = np.random.default_rng(11)


def test_minimum_norm_swing_is_eq14():
    dp = DistributionParameters(method="minimum_norm")
    for tau1, tau2 in RNG.normal(scale=20, size=(30, 2)):
        T = distribute(np.array([tau1, tau2]), Phase.SWING, P, dp).muscle_torques
        np.testing.assert_allclose(
            T, [2 / 3 * tau1 - 1 / 3 * tau2, -1 / 3 * tau1 + 2 / 3 * tau2, (tau1 + tau2) / 3, 0, 0], atol=1e-12
        )


def test_minimum_norm_stance_is_the_eq14_twin():
    # tau3 = T4 + T5, tau2 = T2 + T5 (eq. 3): the same algebra with (T1, T3) -> (T4, T5)
    dp = DistributionParameters(method="minimum_norm")
    for tau3, tau2 in RNG.normal(scale=20, size=(30, 2)):
        T = distribute(np.array([tau3, tau2]), Phase.STANCE, P, dp).muscle_torques
        np.testing.assert_allclose(
            T, [0, -1 / 3 * tau3 + 2 / 3 * tau2, 0, 2 / 3 * tau3 - 1 / 3 * tau2, (tau3 + tau2) / 3], atol=1e-12
        )


def _phase_matrix(phase):
    rows, cols = ((2, 1), (3, 1, 4)) if phase is Phase.STANCE else ((0, 1), (0, 1, 2))
    return TORQUE_MAP[np.ix_(rows, cols)], list(cols)


@pytest.mark.parametrize("phase", list(Phase))
def test_qp_respects_every_bound_and_is_optimal(phase):
    dp = DistributionParameters(method="qp", pretension=(20.0, 5.0, 0.0, 40.0), force_limit=800.0)
    A, cols = _phase_matrix(phase)
    branches = set()
    for tau in RNG.normal(scale=15, size=(150, 2)):
        d = distribute(tau, phase, P, dp)
        assert np.all(d.forces >= -1e-9) and np.all(d.forces <= dp.force_limit + 1e-9)
        # brute force over the null-space line T(s) = T_mn + n s, on a fine grid
        n = np.array([-1.0, -1.0, 1.0])
        t_mn = np.linalg.pinv(A) @ tau
        s = np.linspace(-60, 60, 24001)
        T = t_mn[None, :] + s[:, None] * n
        room = (dp.force_limit - np.array(dp.pretension + (0.0,))) * P.r
        lb, ub = np.r_[-room[:4], 0.0][cols], room[cols]
        ok = np.all((T >= lb - 1e-12) & (T <= ub + 1e-12), axis=1)
        branches.add(bool(ok.any()))
        if ok.any():
            assert d.torque_error < 1e-9
            best = np.min(np.sum(T[ok] ** 2, axis=1))
            assert np.sum(d.muscle_torques**2) <= best + 1e-9
        else:  # torque out of reach: no split within the bounds comes closer
            assert d.torque_error > 0
            box = RNG.uniform(lb, ub, size=(20000, 3))
            assert d.torque_error <= np.min(np.linalg.norm(box @ A.T - tau, axis=1)) + 1e-9
    assert branches == {True, False}  # both the exact and the saturated case were met


def test_qp_keeps_T5_at_zero_until_the_biarticular_extensor_is_needed():
    qp, mn = DistributionParameters(method="qp"), DistributionParameters(method="minimum_norm")
    # a knee+ankle torque sum that goes from negative to positive (stance)
    sums = np.linspace(-30, 30, 61)
    T5 = []
    for s in sums:
        tau = np.array([0.7 * s + 2.0, 0.3 * s - 2.0])  # (ankle, knee)
        d = distribute(tau, Phase.STANCE, P, qp)
        T5.append(d.muscle_torques[4])
        # below the switch the pair muscles carry everything, above it T5 = min-norm T5
        np.testing.assert_allclose(d.muscle_torques[4], max(0.0, distribute(tau, Phase.STANCE, P, mn).muscle_torques[4]), atol=1e-12)
        assert d.torque_error < 1e-12
    T5 = np.array(T5)
    assert np.all(T5[sums < 0] == 0) and np.all(T5[sums > 0] > 0)
    assert np.all(np.diff(T5) >= 0)


@pytest.mark.parametrize("phase", list(Phase))
def test_infinity_norm_minimises_the_peak(phase):
    dp = DistributionParameters(method="infinity_norm")
    A, cols = _phase_matrix(phase)
    for tau in RNG.normal(scale=20, size=(50, 2)):
        d = distribute(tau, phase, P, dp)
        T = d.muscle_torques[cols]
        np.testing.assert_allclose(A @ T, tau, atol=1e-12)
        # linear program: minimise t with A T = tau, |T_i| <= t
        res = linprog(
            np.r_[0, 0, 0, 1.0],
            A_ub=np.block([[np.eye(3), -np.ones((3, 1))], [-np.eye(3), -np.ones((3, 1))]]),
            b_ub=np.zeros(6),
            A_eq=np.c_[A, np.zeros(2)],
            b_eq=tau,
            bounds=[(None, None)] * 4,
        )
        assert np.max(np.abs(T)) == pytest.approx(res.fun, abs=1e-9)
        # and it beats the minimum-norm split's peak
        mn = distribute(tau, phase, P, DistributionParameters(method="minimum_norm")).muscle_torques
        assert np.max(np.abs(T)) <= np.max(np.abs(mn)) + 1e-12


def test_co_contraction_keeps_the_torques():
    tau = np.array([12.0, -4.0])
    base = distribute(tau, Phase.SWING, P, DistributionParameters())
    pre = distribute(tau, Phase.SWING, P, DistributionParameters(pretension=(50.0, 50.0, 50.0, 50.0)))
    np.testing.assert_allclose(pre.muscle_torques, base.muscle_torques, atol=1e-12)
    np.testing.assert_allclose(pre.forces[:8] - base.forces[:8], 50.0, atol=1e-12)


def test_unknown_method_is_rejected():
    with pytest.raises(ValueError, match="minimum_norm"):
        DistributionParameters(method="fastest")


def test_three_joint_split_is_scipys_bounded_minimum_norm():
    """All three joints of a biped leg with all five muscle torques: against scipy's SLSQP
    (min |T|^2, A T = tau, bounds) where a split meets the bounds, and against scipy's
    bounded least squares (lsq_linear, BVLS) of the same regularised problem where none does."""
    from scipy.optimize import lsq_linear, minimize

    from cosim.leg.distribution import LB3, PRETENSION3, REGULARISATION, UB3, distribute3, distributor3

    dp = DistributionParameters(pretension=(20.0, 5.0, 0.0, 40.0), force_limit=800.0)
    d = distributor3(P, dp)
    lb, ub = d[LB3:UB3], d[UB3:PRETENSION3]
    A = TORQUE_MAP
    branches = set()
    for tau in RNG.normal(scale=15, size=(120, 3)):
        split = distribute3(tau, P, dp)
        T = split.muscle_torques
        assert np.all(T >= lb - 1e-12) and np.all(T <= ub + 1e-12)
        assert np.all(split.forces >= -1e-9) and np.all(split.forces <= dp.force_limit + 1e-9)
        exact = split.torque_error < 1e-9
        branches.add(exact)
        if exact:
            ref = minimize(lambda x: x @ x, np.zeros(5), jac=lambda x: 2 * x, bounds=list(zip(lb, ub)),
                           constraints=[{"type": "eq", "fun": lambda x: A @ x - tau, "jac": lambda x: A}],
                           method="SLSQP", options={"ftol": 1e-15, "maxiter": 1000}).x
        else:
            stacked = np.vstack([A, np.sqrt(REGULARISATION) * np.eye(5)])
            ref = lsq_linear(stacked, np.r_[tau, np.zeros(5)], bounds=(lb, ub), method="bvls", tol=1e-15).x
        np.testing.assert_allclose(T, ref, atol=1e-7)
    assert branches == {True, False}  # both the feasible and the out-of-reach case were seen
