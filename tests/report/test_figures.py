"""Publication figures: every format, captions with the run's values, readable layouts."""

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image
from tests.figure_checks import check_formats, check_readable

from cosim import figure_style as style
from cosim.cli import main
from cosim.leg import moment_arms
from cosim.report import figures
from cosim.report.results import read

STANCE_FIGURES = ["fig05_joint_torques", "fig07_muscle_torques", "fig08_motor_pair2", "fig09_motor_pair4",
                  "fig10_motor_pair5", "joint_angles", "muscle_forces_mono", "muscle_forces_bi", "motor_electrical_mono",
                  "motor_electrical_bi", "hip_path", "gait_snapshots"]
"""Paper figs. 5, 7 (a push), 8-10 (muscles 2, 4, 5: the stance muscles e2, f2, e4, f4, e5) and
the run's own figures."""


@pytest.mark.slow
def test_every_figure_in_png_pdf_and_svg(stance_run, tmp_path):
    out = tmp_path / "figs"
    assert main(["plot", str(stance_run), "-o", str(out), "--format", "png,pdf,svg", "--dpi", "100"]) == 0
    check_formats(out, STANCE_FIGURES)
    # --dpi scales the pixels: the same figure at 200 dpi has twice the width (within the tight bbox rounding)
    sizes = []
    for dpi in (100, 200):
        folder = tmp_path / f"dpi{dpi}"
        assert main(["plot", str(stance_run), "--signals", "leg.q_knee", "-o", str(folder), "--dpi", str(dpi)]) == 0
        sizes.append(Image.open(folder / "signals.png").size[0])
    assert abs(sizes[1] / sizes[0] - 2.0) < 0.02


@pytest.mark.slow
def test_captions_carry_the_scenarios_values(stance_run):
    drawn = {d.name: d for d in figures.draw_all(read(stance_run))}
    plt.close("all")
    # e2's gains from the scenario (40/0.8), f2's the paper's (50/1); K and V_max from the scenario
    pair2 = drawn["fig08_motor_pair2"].caption
    assert "e2: Kp = 40 V/mm, Kd = 0.8 V.s/mm" in pair2 and "f2: Kp = 50 V/mm, Kd = 1 V.s/mm" in pair2
    assert "K = 30000 N/m, V_max = 48 V" in pair2
    assert "e4: Kp = 5 V/mm, Kd = 0.1 V.s/mm" in drawn["fig09_motor_pair4"].caption
    assert "e5: Kp = 60 V/mm, Kd = 1 V.s/mm" in drawn["fig10_motor_pair5"].caption
    assert "push (100, 0) N on the hip from 0.1 s" in drawn["fig05_joint_torques"].caption
    assert "moment arm r = 0.03 m" in drawn["fig07_muscle_torques"].caption


@pytest.mark.slow
@pytest.mark.parametrize("run", ["stance_run", "walking_run"])
def test_no_lost_tick_labels_and_no_overlapping_text(run, request):
    r = read(request.getfixturevalue(run))
    with style.applied():
        count = 0
        for count, d in enumerate(figures.draw_all(r), start=1):
            check_readable(d)
            plt.close(d.fig)
        assert count > 10


@pytest.mark.slow
def test_walking_figures_are_grouped_per_leg_and_muscle_group(walking_run):
    panels = {}
    for d in figures.draw_all(read(walking_run)):
        panels[d.name] = len([ax for ax in d.fig.axes if ax.get_visible()])
        plt.close(d.fig)
    for side in ("left", "right"):
        for group, count in (("mono", 6), ("bi", 3)):  # pairs 1, 2, 4 (e, f) and 3 (e, f), 5 (e)
            assert panels[f"muscle_forces_{group}_{side}"] == count
        assert f"fig05_joint_torques_{side}" in panels and f"motor_pair1_{side}" in panels
    assert max(panels.values()) <= 12  # twin current axes included


@pytest.mark.slow
def test_first_row_records_the_torque_the_muscles_deliver(stance_run):
    """No start-up spike: at t = 0 the delivered joint torques are M f of the recorded forces."""
    r = read(stance_run)
    row = r.table.iloc[0]
    M = moment_arms(0.03)
    muscles = ("e2", "f2", "e4", "f4", "e5")
    f = np.zeros(9)
    for m in muscles:
        f[["e1", "f1", "e2", "f2", "e3", "f3", "e4", "f4", "e5"].index(m)] = row[f"muscle_{m}.f"]
    tau = M @ f
    for k, joint in enumerate(("hip", "knee", "ankle")):
        assert row[f"leg.tau_{joint}_muscles"] == pytest.approx(tau[k], abs=1e-12)
    assert abs(row["leg.tau_knee_muscles"]) > 0.1  # the paper's stance leg needs a knee torque at rest
