"""Shared fixtures: the project's FMUs, built once per test session by the real toolchain."""

from pathlib import Path

import pytest

from cosim.toolchain.builder import build_all

ROOT = Path(__file__).resolve().parents[1]
MODELICA = ROOT / "modelica"


@pytest.fixture(scope="session", params=[2, 3], ids=["fmi2", "fmi3"])
def fmi_version(request) -> int:
    return request.param


@pytest.fixture(scope="session")
def fmu_dirs(tmp_path_factory) -> dict[int, Path]:
    """FMI version -> folder holding DCMotor.fmu, MotorDrive.fmu and Muscle.fmu."""
    dirs = {}
    for version in (2, 3):
        out = tmp_path_factory.mktemp(f"fmi{version}")
        build_all(MODELICA, out, fmi_version=version)
        dirs[version] = out
    return dirs


@pytest.fixture(scope="session")
def fmu_dir(fmu_dirs, fmi_version) -> Path:
    return fmu_dirs[fmi_version]
