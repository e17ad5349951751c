"""Co-simulation against the monolithic reference (the same equations as one stiff ODE):
first-order convergence of non-iterative coupling with held inputs, the far smaller error of
interpolated (first-order-hold) inputs, and error-controlled steps reaching the accuracy of a
fine fixed step with fewer communication steps."""

import pandas as pd
import pytest
from tests.figure_checks import check_formats, check_readable

from cosim import figure_style as style
from cosim.cli import main
from cosim.scenario import monolithic
from cosim.scenario.convergence import LegReference, with_simulation, cosimulate, errors, figure, study
from cosim.scenario.loader import load_built
from cosim.scenario.schema import AdaptiveSettings
from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def scenario(name, stop_time):
    loaded, _, _ = load_built(ROOT / "scenarios" / f"{name}.yaml")
    return with_simulation(loaded, stop_time=stop_time)


def test_monolithic_reference_is_converged_in_its_tolerance():
    """Two tolerances of the monolithic solve agree far below the co-simulation errors (~1e-6 m)."""
    s = scenario("stance", 0.05)
    times = monolithic.grid(s, 0.005)
    loose, tight = monolithic.simulate(s, times, rtol=1e-7, atol=1e-9), monolithic.simulate(s, times, rtol=1e-10, atol=1e-12)
    assert errors(loose, tight)["hip_error_m"] < 1e-9


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss_seidel"])
def test_coupling_error_falls_with_the_step_at_first_order(algorithm):
    table, _ = study(scenario("stance", 0.1), [0.004, 0.002, 0.001], [(algorithm, 0)])
    errors_m = table["hip_error_m"].to_list()
    assert errors_m[0] > errors_m[1] > errors_m[2] > 0
    assert all(0.8 < order < 1.5 for order in table["observed_order"].dropna()), table


def test_first_order_hold_inputs_are_far_more_accurate_than_held_ones():
    """Extrapolation 1 (the default): the FMI 2 FMUs follow each input's line through its last
    two values within the step, instead of a held value that jumps at every step. Measured on
    smooth drives (the amplifier's current limit set out of the way): the current limiter
    switches the drive between position and current control, which makes both first order in
    the step (with it: 3.5e-3 and 1.3e-3 m against 2.1e-2 and 8.5e-3 m at 2 and 1 ms, 6x)."""
    s = scenario("stance_push", 0.4)
    s = s.model_copy(update={"motor": {**s.motor, "I_peak": 1000.0, "I_cont": 1000.0}})
    table, _ = study(s, [0.002, 0.001], [("jacobi", 0), ("jacobi", 1)])
    held = table[table.extrapolation == 0]["hip_error_m"].to_numpy()
    interpolated = table[table.extrapolation == 1]["hip_error_m"].to_numpy()
    assert (interpolated * 10 < held).all(), table  # measured 50x at 1 ms


def test_adaptive_steps_reach_fine_step_accuracy_with_fewer_steps():
    """Around the 100 N push the error control shortens the steps, elsewhere it lengthens them:
    the fine fixed step's accuracy with fewer communication steps."""
    s = scenario("stance_push", 0.4)
    signals = ["leg.hip_x", "leg.hip_z", "leg.q_hip", "leg.q_knee", "leg.q_ankle"]
    fixed, _, fixed_steps = cosimulate(with_simulation(s, step=0.0005), signals)
    adaptive, _, adaptive_steps = cosimulate(  # time base 0.25 ms, extrapolation 1 (the default)
        with_simulation(s, step=0.00025, adaptive=AdaptiveSettings(relative_tolerance=1e-3, max_step=0.004)), signals)
    fixed_error = errors(fixed, monolithic.simulate(s, fixed["time"].to_numpy()))["hip_error_m"]
    adaptive_error = errors(adaptive, monolithic.simulate(s, adaptive["time"].to_numpy()))["hip_error_m"]
    assert adaptive_error <= fixed_error  # measured 7.4e-6 m against 2.3e-5 m
    assert adaptive_steps < 0.8 * fixed_steps, (adaptive_steps, fixed_steps)  # measured 472 against 800


def test_convergence_command_writes_table_and_figure(tmp_path, capsys):
    out = tmp_path / "conv"
    assert main(["convergence", str(ROOT / "scenarios" / "stance.yaml"), "--stop-time", "0.02",
                 "--steps", "0.004,0.002", "--algorithms", "jacobi:0,gauss_seidel",
                 "--format", "png,pdf,svg", "--dpi", "60", "-o", str(out)]) == 0
    assert "observed_order" in capsys.readouterr().out
    check_formats(out, ["convergence"])
    captions = (out / "captions.md").read_text()
    for value in ("scenario 'stance' (0 to 0.02 s)", "monolithic, scipy Radau rtol 1e-10", "h = 0.004, 0.002 s",
                  "jacobi with extrapolation 0, gauss_seidel with extrapolation 1"):
        assert value in captions, value
    # the written table with an adaptive series added (its runs take a minute): caption and layout
    table = pd.read_csv(out / "convergence.csv")
    adaptive = table[table["algorithm"] == "jacobi"].assign(algorithm="jacobi adaptive", tolerance=[1e-3, 1e-4],
                                                            step_s=float("nan"))
    s = scenario("stance", 0.02)
    with style.applied():
        d = figure(pd.concat([table, adaptive], ignore_index=True), LegReference(s, 0.004, 1e-10), s)
        assert "error-controlled steps at relative tolerances 0.001, 0.0001 (time base 0.002 s)" in d.caption
        check_readable(d)
    assert main(["convergence", str(ROOT / "scenarios" / "stance.yaml"), "--algorithms", "jakobi"]) == 2  # argument mistake
    assert "jakobi is not one of jacobi, gauss_seidel" in capsys.readouterr().err
