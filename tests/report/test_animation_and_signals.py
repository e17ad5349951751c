"""`cosim animate` frame counts read back from the files; `cosim plot --signals` on any CSV."""

import imageio_ffmpeg
import numpy as np
import pandas as pd
import pytest
from PIL import Image

from cosim import figure_style as style
from cosim.cli import main
from cosim.report import signals
from cosim.report.gait import frame_count, frame_rows
from cosim.report.results import read


def test_frame_rows_follow_simulated_time():
    times = np.round(np.arange(0, 201) * 0.001, 12)  # 0 .. 0.2 s every ms
    assert frame_count(0.0, 0.2, 25) == 6  # 0, 0.04, .. 0.2 s
    assert list(frame_rows(times, 25)) == [0, 40, 80, 120, 160, 200]
    sparse = np.array([0.0, 0.03, 0.07, 0.1])  # frames show the last row at or before their time
    assert list(frame_rows(sparse, 20)) == [0, 1, 3]  # frames at 0, 0.05, 0.1 s


@pytest.mark.slow
@pytest.mark.parametrize("suffix,fps", [(".gif", 25), (".mp4", 50)])
def test_animation_has_one_frame_per_period_of_simulated_time(stance_run, tmp_path, suffix, fps, capsys):
    out = tmp_path / f"gait{suffix}"
    assert main(["animate", str(stance_run), "-o", str(out), "--fps", str(fps)]) == 0
    expected = int(0.2 * fps) + 1  # frames at 0, 1/fps, .. 0.2 s
    assert f"({expected} frames at {fps} fps)" in capsys.readouterr().out
    if suffix == ".gif":
        with Image.open(out) as gif:
            assert gif.n_frames == expected
            assert gif.info["duration"] == pytest.approx(1000 / fps, abs=1)
    else:
        frames, seconds = imageio_ffmpeg.count_frames_and_secs(str(out))
        assert frames == expected and seconds == pytest.approx(expected / fps, abs=0.05)


def test_animate_refuses_other_formats_and_csvs_without_joints(tmp_path, capsys):
    csv = tmp_path / "other.csv"
    pd.DataFrame({"time": [0.0, 0.5, 1.0], "a": [1.0, 2.0, 3.0]}).to_csv(csv, index=False)
    assert main(["animate", str(csv), "-o", str(tmp_path / "g.gif")]) == 2
    assert "no joint positions to animate" in capsys.readouterr().err
    assert main(["animate", str(csv), "-o", str(tmp_path / "g.avi")]) == 2
    assert "as .gif or .mp4" in capsys.readouterr().err


def _other_csv(tmp_path):
    t = np.linspace(0.0, 1.0, 101)
    csv = tmp_path / "signals.csv"
    pd.DataFrame({"time": t, "sine": np.sin(2 * np.pi * t), "ramp": 3 * t, "step": (t > 0.5) * 1.0}).to_csv(csv, index=False)
    return csv


def test_generic_plot_of_chosen_signals(tmp_path, capsys):
    csv = _other_csv(tmp_path)
    out = tmp_path / "figs"
    assert main(["plot", str(csv), "--signals", "sine,ramp", "-o", str(out), "--format", "png,svg"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["captions.md", "signals.png", "signals.svg"]
    table = pd.read_csv(csv)
    with style.applied():
        d = signals.draw(read(csv), ["sine", "ramp"])
    lines = {line.get_label(): line for ax in d.fig.axes for line in ax.get_lines()}
    for name in ("sine", "ramp"):  # the drawn data are the CSV's columns
        assert np.array_equal(lines[name].get_xdata(), table["time"]) and np.array_equal(lines[name].get_ydata(), table[name])
    assert len(d.fig.axes) == 2  # no sidecar, no units: one panel per signal


def test_plot_of_a_csv_that_is_not_a_leg_run_says_what_is_missing(tmp_path, capsys):
    csv = _other_csv(tmp_path)
    assert main(["plot", str(csv)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a leg run" in err[0] and "--signals sine,ramp,step" in err[0]
    assert not (tmp_path / "signals_plots").exists()
    assert main(["plot", str(csv), "--signals", "sine,rampp"]) == 2
    err = capsys.readouterr().err
    assert "'rampp' (did you mean ramp?)" in err
    assert main(["plot", str(csv), "--format", "jpg"]) == 2
    assert "--format: jpg is not one of png, pdf, svg" in capsys.readouterr().err


@pytest.mark.slow
def test_generic_plot_groups_signals_by_unit(stance_run, tmp_path):
    r = read(stance_run)
    groups = signals.panels_of(r, ["leg.q_knee", "drive_e2.V", "leg.q_ankle", "drive_e2.V_demand", "muscle_e2.f"])
    assert groups == [("rad", ["leg.q_knee", "leg.q_ankle"]), ("V", ["drive_e2.V", "drive_e2.V_demand"]),
                      ("N", ["muscle_e2.f"])]
    assert main(["plot", str(stance_run), "--signals", "leg.q_knee,drive_e2.V", "-o", str(tmp_path / "s")]) == 0
    assert (tmp_path / "s" / "signals.png").exists()
