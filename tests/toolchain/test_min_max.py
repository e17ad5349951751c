"""min and max (translated to selections, cosim.toolchain.symbolic) give Python's min and max
for every order of their operands, ties and signs included, and their derivative drives Newton:
a lag whose rate a max holds up, der(x) = max(1 - x, 0.2), against its closed form."""

import math

import numpy as np

from cosim.toolchain.builder import build_fmu
from tests.toolchain.stepping import get_values, initialise, open_fmu, simulate

SELECT = """model Select
  input Real a;
  input Real b;
  output Real low = min(a, b);
  output Real high = max(a, b);
  output Real clipped = min(max(a, -1), 1);
end Select;
"""

CLIPPED_LAG = """model ClippedLag
  Real x(start = 0, fixed = true);
equation
  der(x) = max(1 - x, 0.2);
end ClippedLag;
"""


def test_min_and_max_are_pythons(tmp_path):
    (tmp_path / "Select.mo").write_text(SELECT)
    slave, vrs = open_fmu(build_fmu(tmp_path / "Select.mo", tmp_path / "out"))
    try:
        initialise(slave, vrs, {})
        for a, b in ((1.0, 2.0), (2.0, 1.0), (-3.0, -3.0), (0.0, -0.0), (-5.0, 0.5), (0.25, 1e300)):
            slave.setReal([vrs["a"], vrs["b"]], [a, b])
            assert get_values(slave, vrs, ["low", "high", "clipped"]) == [min(a, b), max(a, b), min(max(a, -1.0), 1.0)]
    finally:
        slave.freeInstance()


def test_a_max_clipped_lag_follows_its_closed_form(tmp_path):
    """x = 1 - exp(-t) until the rate 1 - x falls to 0.2 at t = ln 5, then x = 0.8 + 0.2 (t - ln 5)."""
    (tmp_path / "ClippedLag.mo").write_text(CLIPPED_LAG)
    fmu = build_fmu(tmp_path / "ClippedLag.mo", tmp_path / "out")
    rows = simulate(fmu, ["x"], 1e-2, 300, start={"solver.rtol": 1e-10, "solver.atol": 1e-10})
    t, x = rows[:, 0], rows[:, 1]
    switch = math.log(5.0)
    expected = np.where(t < switch, 1 - np.exp(-t), 0.8 + 0.2 * (t - switch))
    # the kink is not located (as an if-expression's): the substep across it errs at its order
    # (measured 4e-10)
    assert np.max(np.abs(x - expected)) <= 1e-9
