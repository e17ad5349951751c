"""An if-expression on time (README: if-expressions are supported, evaluated without event
location) builds and runs: a first-order lag driven by a pulse u = 1 for t < 0.05 s, against
its analytic solution x = 1 - exp(-t) before the switch, x(0.05) exp(-(t - 0.05)) after."""

import math

import numpy as np
import pytest

from cosim.toolchain.builder import build_fmu
from tests.toolchain.stepping import simulate

PULSE = """model Pulse
  Real x(start = 0, fixed = true);
  output Real u;
equation
  u = if time < 0.05 then 1 else 0;
  der(x) = u - x;
end Pulse;
"""


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_an_if_expression_on_time_builds_and_switches(tmp_path, fmi_version):
    (tmp_path / "Pulse.mo").write_text(PULSE)
    fmu = build_fmu(tmp_path / "Pulse.mo", tmp_path / "out", fmi_version)
    h, n = 1e-3, 100
    rows = simulate(fmu, ["x", "u"], h, n, start={"solver.rtol": 1e-10, "solver.atol": 1e-10})
    t, x, u = rows[:, 0], rows[:, 1], rows[:, 2]
    switch_value = 1 - math.exp(-0.05)
    expected = np.where(t < 0.05 - 1e-12, 1 - np.exp(-t), switch_value * np.exp(-(t - 0.05)))
    before = t < 0.05 - 1e-12
    assert np.max(np.abs(x[before] - expected[before])) < 1e-9
    # the switch is not located: the step that ends on it sees u = 0 at its last stage only
    # (measured 2e-8 at h = 1 ms), carried on and decaying after it
    assert np.max(np.abs(x - expected)) < 1e-6
    assert u[10] == 1.0 and u[60] == 0.0
