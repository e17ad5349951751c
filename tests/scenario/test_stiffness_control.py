"""Stiffness control under an unknown push: the shipped pair of scenarios."""

import pandas as pd
import pytest

from cosim.cli import main
from tests.conftest import ROOT
from tests.figure_checks import check_formats
from tests.scenario.test_loader import GOOD, cli_error

FOLDER = ROOT / "scenarios" / "stiffness_control"
MARGIN = 0.85
"""With stiffness control the peak hip deviation is at most 85 % of the one without
(measured: 0.0895 m against 0.1095 m, 82 %)."""


def test_stiffness_control_needs_a_stance_leg_with_muscles(tmp_path, capsys):
    line = cli_error(tmp_path, capsys, GOOD + "actuation: conventional\nstiffness_control: {gain: 1}\n")
    assert "stiffness_control: needs leg: stance and muscle pairs" in line


@pytest.mark.slow
def test_stiffness_control_reduces_the_hip_deviation_at_an_energy_cost(tmp_path, capsys):
    out = tmp_path / "side"
    assert main(["side-by-side", str(FOLDER / "stance_push_off.yaml"), str(FOLDER / "stance_push_on.yaml"),
                 "-o", str(out), "--format", "png,pdf,svg", "--dpi", "60"]) == 0
    check_formats(out, ["side_by_side"])
    table = pd.read_csv(out / "side_by_side.csv").set_index("scenario")
    off, on = table.loc["stance_push_stiffness_off"], table.loc["stance_push_stiffness_on"]
    assert on["peak_hip_deviation_m"] <= MARGIN * off["peak_hip_deviation_m"]
    assert on["energy_J"] > off["energy_J"]
    for name in ("stance_push_stiffness_off", "stance_push_stiffness_on"):
        reference = ROOT / "results" / "stiffness_control" / f"{name}.csv"
        assert main(["compare", str(out / f"{name}.csv"), str(reference), "--rtol", "1e-6"]) == 0, capsys.readouterr().out
    reference = pd.read_csv(ROOT / "results" / "stiffness_control" / "side_by_side.csv").set_index("scenario")
    pd.testing.assert_frame_equal(table, reference, rtol=1e-6)
    # after the push the added co-contraction falls back (fall time 0.1 s: e^-4 of 600 N by 1.0 s)
    run = pd.read_csv(out / "stance_push_stiffness_on.csv", comment="#")
    assert run["leg.pretension_4"].max() == pytest.approx(600.0, rel=1e-3)
    assert run["leg.pretension_4"].iloc[-1] < 600.0 * 2.5 * 0.0183
