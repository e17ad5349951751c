"""The comparison figures (`cosim actuations`, `cosim side-by-side`) in every format, with
captions carrying the scenarios' values, readable; drawn from the shipped results (no run),
and `cosim actuations` end to end on a small sweep."""

import matplotlib.pyplot as plt
import pandas as pd
import pytest
from tests.conftest import ROOT
from tests.figure_checks import check_formats, check_readable

from cosim import figure_style as style
from cosim.cli import main
from cosim.scenario.loader import load
from cosim.sweep import load as load_sweep
from cosim.sweep.comparison import comparison_figure, side_by_side_figure


def test_actuation_comparison_figure_of_the_shipped_sweep(tmp_path):
    plan = load_sweep(ROOT / "scenarios" / "sweeps" / "actuation_push.yaml", tmp_path / "runs")
    table = pd.read_csv(ROOT / "results" / "actuation" / "comparison.csv")
    out = tmp_path / "figures"
    style.write(lambda: [comparison_figure(table, plan)], out, ("png", "pdf", "svg"), 60, "comparison")
    check_formats(out, ["comparison"])
    with style.applied():
        d = comparison_figure(table, plan)
        for value in ("sweep 'actuation_push' (muscles, monoarticular, conventional)", "pushes of 25, 50, 75, 100, 125 N",
                      "push (100, 0) N on the hip from 0.3 s, compensated", "muscle K = 30000 N/m", "V_max = 48 V",
                      "jacobi coupling, step 1 ms, 0 to 1 s"):
            assert value in d.caption, value
        check_readable(d)
        plt.close(d.fig)


def test_side_by_side_figure_of_the_shipped_stiffness_control_runs():
    folder = ROOT / "scenarios" / "stiffness_control"
    scenarios = {s.name: s for s in (load(folder / f"stance_push_{k}.yaml")[0] for k in ("off", "on"))}
    runs = {name: pd.read_csv(ROOT / "results" / "stiffness_control" / f"{name}.csv", comment="#") for name in scenarios}
    with style.applied():
        d = side_by_side_figure(runs, scenarios)
        for value in ("stance_push_stiffness_on: push (100, 0) N on the hip from 0.3 s to 0.6 s, unknown to the "
                      "controller; muscle K = 30000 N/m; muscle K3 = 1e+09 N/m^3; V_max = 48 V; stiffness control "
                      "gain 1 (up to 600 N, planned references)", "stance_push_stiffness_off: push"):
            assert value in d.caption, value
        check_readable(d)
        plt.close(d.fig)


@pytest.mark.slow
def test_actuations_command_writes_its_figure_in_every_format(write_sweep, tmp_path, capsys):
    sweep = write_sweep("name: two_actuations\nbase: ../base.yaml\naxes:\n  actuation: [muscles, conventional]\n"
                        "  external_forces.0.force: [[50.0, 0.0], [100.0, 0.0]]\nmode: grid\n")
    out = tmp_path / "actuations"
    assert main(["actuations", str(sweep), "--runs", str(tmp_path / "runs"), "-o", str(out), "-q",
                 "--format", "png,pdf,svg", "--dpi", "60"]) == 0
    check_formats(out, ["comparison"])
    table = pd.read_csv(out / "comparison.csv")
    assert sorted(zip(table["actuation"], table["push_N"])) == [("conventional", 50.0), ("conventional", 100.0),
                                                               ("muscles", 50.0), ("muscles", 100.0)]
    assert "pushes of 50, 100 N" in (out / "captions.md").read_text()
