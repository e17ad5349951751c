"""A leg scenario leaves cosim as a standard SSP package (the leg an FMU of its own): cosim
runs the package as it runs the scenario, libcosim runs it too, and the leg FMU is valid."""

import numpy as np
import pandas as pd
import pytest
from fmpy.validation import validate_fmu

from cosim.cli import main
from cosim.scenario import ssp

from .test_run import SCENARIOS

OUTPUTS = ["leg.hip_x", "leg.hip_z", "leg.q_hip", "leg.q_knee", "leg.q_ankle", "muscle_e2.f", "muscle_e5.f",
           "drive_e2.i", "drive_e5.x"]


def scenario(tmp_path, extra="", motor=""):
    """stance_push over 0.5 s (the push at 0.3 s), recording OUTPUTS; `motor`: more drive
    parameter lines."""
    text = (SCENARIOS / "stance_push.yaml").read_text().replace("stop_time: 1.0", f"stop_time: 0.5{extra}")
    path = tmp_path / "stance_push.yaml"
    path.write_text(text.replace("motor:\n", f"motor:\n{motor}") + f"outputs: [{', '.join(OUTPUTS)}]\n")
    return path


def export(path, tmp_path):
    package = tmp_path / "stance_push.ssp"
    assert main(["export", str(path), "-o", str(package)]) == 0
    return package


@pytest.mark.slow
def test_cosim_runs_the_exported_package_bit_for_bit_as_the_scenario(tmp_path):
    path = scenario(tmp_path)
    package = export(path, tmp_path)
    (tmp_path / "package.yaml").write_text(
        "name: package\nsystem: {ssp: stance_push.ssp}\nsimulation: {step: 0.001, stop_time: 0.5}\n"
        f"outputs: [{', '.join(OUTPUTS)}]\n")
    assert main(["run", str(path), "-o", str(tmp_path / "scenario.csv"), "-q"]) == 0
    assert main(["run", str(tmp_path / "package.yaml"), "-o", str(tmp_path / "package.csv"), "-q"]) == 0
    assert pd.read_csv(tmp_path / "scenario.csv")["muscle_e2.f"].max() > 100  # the push was felt
    assert (tmp_path / "package.csv").read_bytes() == (tmp_path / "scenario.csv").read_bytes()
    # a master may end the run before the scenario's pushes: the leg FMU leaves them out
    (tmp_path / "short.yaml").write_text((tmp_path / "package.yaml").read_text().replace("stop_time: 0.5", "stop_time: 0.2"))
    assert main(["run", str(tmp_path / "short.yaml"), "-o", str(tmp_path / "short.csv"), "-q"]) == 0
    full = (tmp_path / "scenario.csv").read_text().splitlines()
    assert (tmp_path / "short.csv").read_text().splitlines() == full[:202]  # header, t = 0 .. 0.2 s
    leg_fmu = ssp.unpacked(package) / "resources" / "CosimLeg.fmu"
    assert validate_fmu(str(leg_fmu)) == []


TIGHT = "  solver.rtol: 1e-8\n  solver.atol: 1e-8\n"
"""The drives' solver tolerances (default 1e-6), set through the scenario: the package carries them."""


@pytest.mark.slow
@pytest.mark.parametrize("motor, tolerance", [("", 1e-6), (TIGHT, 1e-8)], ids=["default-tolerance", "tolerance-1e-8"])
def test_libcosim_runs_the_exported_package_as_cosim_with_held_inputs(tmp_path, motor, tolerance):
    """Every recorded signal within a tenth of the drives' solver tolerance of its range
    (measured at rtol = atol = 1e-8: the hip 5.8e-12, joint angles up to 1.4e-11, muscle forces
    1.3e-11, the drive current 1.5e-10; at the default 1e-6: the hip 3.2e-10,
    joint angles up to 7.2e-10, muscle forces 6.1e-10, the drive current 2.8e-9). The masters'
    first difference is in the last bit of the muscle forces at initialisation (the Muscle
    FMU solves its initial equations iteratively from its last solution, and the masters
    make it solve them a different number of times); from the 8th step on libcosim's steps
    t_(k+1) - t_k of its nanosecond grid k * 1e6 / 1e9 s are an ulp off 1 ms. The drives'
    error control turns last-bit differences into differences below their tolerance
    (README, "A leg scenario as an SSP package")."""
    bound = tolerance / 10
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    path = scenario(tmp_path, "\n  extrapolation: 0", motor)
    package = export(path, tmp_path)
    if motor:  # the package carries the drives' tolerances
        values = ssp.read(package).parameters
        assert values["drive_e2.solver.rtol"] == values["drive_e5.solver.atol"] == 1e-8
    assert main(["run", str(path), "-o", str(tmp_path / "cosim.csv"), "-q"]) == 0
    ours = pd.read_csv(tmp_path / "cosim.csv", comment="#")
    execution = CosimExecution.from_ssp_file(str(package), step_size=1_000_000)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in execution.slave_variables(i)} for n, i in index.items()}
    rows = []
    for _ in range(len(ours) - 1):
        assert execution.step()
        rows.append([observer.last_real_values(index[c], [refs[c][v]])[0]
                     for c, v in (name.split(".", 1) for name in OUTPUTS)])
    theirs = np.array(rows)
    assert theirs.shape == (500, len(OUTPUTS))
    for j, name in enumerate(OUTPUTS):
        reference = ours[name].to_numpy()[1:]
        error = np.max(np.abs(theirs[:, j] - reference)) / np.ptp(reference)
        assert error <= bound, (name, error)
