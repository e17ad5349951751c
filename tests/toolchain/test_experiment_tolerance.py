"""A model's experiment(Tolerance) annotation sets its FMU's default solver tolerance (the
solver.rtol/atol start values and DefaultExperiment tolerance), and the runtime uses it."""

import math

import pytest
from fmpy import read_model_description

from cosim.toolchain.builder import build_fmu
from cosim.toolchain.frontend import ModelicaError
from tests.toolchain.stepping import simulate

DECAY = """model Decay
  Real x(start = 1, fixed = true);
equation
  der(x) = -50 * x;
  annotation(experiment(StopTime = 0.1, Tolerance = {tolerance}));
end Decay;
"""


def solver_starts(fmu):
    md = read_model_description(str(fmu))
    return md.defaultExperiment.tolerance, {v.name: float(v.start) for v in md.modelVariables if v.name.startswith("solver.")}


def test_project_models_declare_their_tolerances(fmu_dirs, fmi_version):
    fmus = fmu_dirs[fmi_version]
    for model, tolerance in (("MotorDrive", 1e-6), ("Muscle", 1e-6), ("DCMotor", 1e-6)):
        declared, starts = solver_starts(fmus / f"{model}.fmu")
        assert float(declared) == tolerance and starts["solver.rtol"] == starts["solver.atol"] == tolerance, model


def test_the_annotated_tolerance_drives_the_solver(tmp_path):
    # x = exp(-50 t): one 20 ms communication step; the error follows the tolerance in force
    (tmp_path / "Decay.mo").write_text(DECAY.format(tolerance="1e-3"))
    fmu = build_fmu(tmp_path / "Decay.mo", tmp_path, 2)
    assert solver_starts(fmu)[1]["solver.rtol"] == 1e-3
    loose = abs(simulate(fmu, ["x"], 0.02, 1)[-1, 1] - math.exp(-1.0))
    tight = abs(simulate(fmu, ["x"], 0.02, 1, start={"solver.rtol": 1e-10, "solver.atol": 1e-10})[-1, 1] - math.exp(-1.0))
    assert tight < 1e-9 and 100 * tight < loose < 1e-3


@pytest.mark.parametrize("tolerance, message", [("2", r"must lie in \(0, 1\)"), ("tiny", "must be a number")])
def test_a_bad_tolerance_is_a_located_error(tmp_path, tolerance, message):
    (tmp_path / "Decay.mo").write_text(DECAY.format(tolerance=tolerance))
    with pytest.raises(ModelicaError, match=message) as error:
        build_fmu(tmp_path / "Decay.mo", tmp_path, 2)
    assert "Decay.mo:5" in str(error.value)
