"""The capacity (fig. 3) and stiffness figures: every format, captions carrying the
analysis's values (given by the test's scenario and options), no lost tick labels, no text
overlapping another."""

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from tests.figure_checks import check_formats, check_readable

from cosim import figure_style as style
from cosim.analysis.capacity import capacity
from cosim.analysis.figures import capacity_figure, co_contraction_figure, time_series_figure
from cosim.analysis.report import capacity_context, co_contraction_context, co_contraction_laws
from cosim.analysis.series import capacity_table
from cosim.cli import main
from cosim.scenario.analysis import load_input

REPO = Path(__file__).resolve().parents[2]
SCENARIO = """name: capacity_values
leg: stance
muscle: {K: 4000}
co_contraction: [0, 20, 0, 30]
simulation: {step: 0.001, stop_time: 1.0}
"""
"""Values a caption must carry: K 4000 N/m (the paper's is 3000), pretension of pairs 2 and 4."""


@pytest.fixture
def scenario(tmp_path) -> Path:
    path = tmp_path / "capacity_values.yaml"
    path.write_text(SCENARIO)
    return path


def test_capacity_figures_in_every_format_with_the_analysis_values(scenario, tmp_path):
    out = tmp_path / "cap"
    assert main(["capacity", str(scenario), "--every", "250", "--budget", "joints", "--force-max", "1500",
                 "--format", "png,pdf,svg", "--dpi", "60", "-o", str(out), "-q"]) == 0
    check_formats(out, ["capacity", "capacity_time"])
    captions = (out / "captions.md").read_text()
    assert captions.startswith(f"# Figures of cosim capacity {scenario}\n")
    first = json.loads((out / "capacity.json").read_text())["postures"][0]
    q = first["joint_angles_rad"]
    limits = first["actuations"]["conventional"]["torque_limits_Nm"]
    for value in (f"stance leg at hip {q['hip']:.3f}, knee {q['knee']:.3f}, ankle {q['ankle']:.3f} rad (t = 0 s)",
                  f"|tau| <= {limits[0]:.4g}, {limits[1]:.4g} N m", "force_max = 1500 N",
                  "pretension of pairs 1-4 0, 20, 0, 30 N", "K = 4000 N/m", "equal joint strength", "budget 'joints'",
                  "5 postures from t = 0 to 1 s", "No gravity or velocity torques"):
        assert value in captions, value
    # equal joint strength: ankle e4 + e5 against f4 at its 30 N pretension, knee e2 + e5 against f2 at 20 N; r = 3 cm
    assert limits == [pytest.approx((2 * 1500 - 30) * 0.03), pytest.approx((2 * 1500 - 20) * 0.03)]


def test_stiffness_figure_in_every_format_with_the_sweep_values(scenario, tmp_path):
    out = tmp_path / "stiff"
    assert main(["stiffness", str(scenario), "--pretension", "0:200:5", "--K3", "2e7", "--format", "png,pdf,svg",
                 "--dpi", "60", "-o", str(out), "-q"]) == 0
    check_formats(out, ["co_contraction_stiffness"])
    captions = (out / "captions.md").read_text()
    for value in ("0 to 200 N, 5 values", "progressive K3=2e+07", "K = 4000 N/m", "force_max = 2000 N",
                  "pretensions 0, 50, 100, 150, 200 N", f"Source: {scenario}"):
        assert value in captions, value


@pytest.mark.parametrize("postures", [None, ["-0.5,0.8,1.2707963267948966"]], ids=["planned stance", "given posture"])
def test_capacity_and_stiffness_figures_are_readable(scenario, postures):
    data = load_input(scenario, postures, every=100)
    context = capacity_context(str(scenario), data.muscles, data.muscle_law, "motors", False, False)
    results = [capacity(data.leg, p, data.muscles) for p in data.postures]
    tables, ellipses = co_contraction_laws(data.leg, data.postures[0], data.muscles, data.muscle_law, 3e7,
                                           np.linspace(0, 200, 11))
    with style.applied():
        drawn = [capacity_figure(results[0], ("ankle", "knee"), context),
                 co_contraction_figure(tables, ellipses, co_contraction_context(data.postures[0], data.muscles,
                                                                                 data.muscle_law, str(scenario)))]
        if postures is None:
            drawn.append(time_series_figure(capacity_table(results), context))
        for d in drawn:
            check_readable(d)
            plt.close(d.fig)
