"""Every built FMU is a valid FMI Co-Simulation FMU that carries its own sources."""

import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

MODELS = ("DCMotor", "MotorDrive", "Muscle")


@pytest.mark.parametrize("model", MODELS)
def test_fmu_passes_fmpy_validation(fmu_dir, model):
    assert validate_fmu(str(fmu_dir / f"{model}.fmu")) == []


@pytest.mark.parametrize("model", MODELS)
def test_every_variable_has_a_unit_and_description_and_parameters_are_tunable(fmu_dir, model):
    description = read_model_description(str(fmu_dir / f"{model}.fmu"))
    for variable in description.modelVariables:
        if variable.name == "time" or variable.name.startswith("solver."):
            continue
        assert variable.description, variable.name
        if variable.causality == "parameter":
            assert variable.variability == "tunable", variable.name
            assert variable.unit, variable.name
    assert description.coSimulation.canGetAndSetFMUstate


@pytest.mark.parametrize("model", MODELS)
def test_fmu_carries_its_sources(fmu_dir, fmi_version, model):
    names = zipfile.ZipFile(fmu_dir / f"{model}.fmu").namelist()
    for source in ("sources/model.c", "sources/model_equations.c", "sources/instance.c", "sources/radau_linear.c",
                   f"sources/fmi{fmi_version}Functions.c"):
        assert source in names
    if fmi_version == 3:
        assert "sources/buildDescription.xml" in names


def test_outputs_declare_their_direct_feedthrough(fmu_dirs):
    """MotorDrive's voltage depends directly on the position reference; its cable take-up only
    through the state (no direct feedthrough)."""
    description = read_model_description(str(fmu_dirs[2] / "MotorDrive.fmu"))
    dependencies = {u.variable.name: {d.name for d in u.dependencies} for u in description.outputs}
    assert dependencies["x"] == set()
    assert dependencies["V"] == {"x_ref", "v_ref"}
