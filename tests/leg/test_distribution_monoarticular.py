"""A leg without biarticular muscles: the split of the joint torques is unique."""

import numpy as np
import pytest

from cosim.leg import METHODS, DistributionParameters, LegParameters, Phase, distribute

PARAMS = LegParameters()
# generator order per phase: stance (T4, T2, T5) on (ankle, knee), swing (T1, T2, T3) on (hip, knee)
MONO = {Phase.STANCE: (3, 1), Phase.SWING: (0, 1)}
BI = {Phase.STANCE: 4, Phase.SWING: 2}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("phase", [Phase.STANCE, Phase.SWING])
def test_each_joint_torque_goes_to_its_own_pair_and_no_biarticular_torque(phase, method):
    rng = np.random.default_rng(2)
    dp = DistributionParameters(method=method, pretension=(5.0, 10.0, 0.0, 20.0), biarticular=False)
    for tau in rng.uniform(-40, 40, size=(20, 2)):
        d = distribute(tau, phase, PARAMS, dp)
        assert d.muscle_torques[BI[phase]] == 0.0
        assert d.muscle_torques[list(MONO[phase])] == pytest.approx(tau, abs=1e-12)
        assert d.tau == pytest.approx(tau, abs=1e-12) and d.torque_error == pytest.approx(0, abs=1e-12)
        assert d.forces[[4, 5, 8]].tolist() == [0.0, 0.0, 0.0]  # e3, f3 (no pretension), e5


def test_qp_clips_each_pair_at_its_force_limit():
    dp = DistributionParameters(method="qp", pretension=(0.0, 10.0, 0.0, 0.0), force_limit=500.0, biarticular=False)
    d = distribute(np.array([100.0, -100.0]), Phase.STANCE, PARAMS, dp)   # (ankle, knee) N m
    r = PARAMS.r
    assert d.muscle_torques[3] == pytest.approx(500.0 * r)             # e4 at its limit
    assert d.muscle_torques[1] == pytest.approx(-(500.0 - 10.0) * r)   # f2 at its limit above e2's pretension
    assert d.forces[6] == pytest.approx(500.0) and d.forces[3] == pytest.approx(500.0)
    assert d.torque_error == pytest.approx(np.hypot(100 - 500 * r, -100 + 490 * r))
