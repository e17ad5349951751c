"""Shared fixtures: the project's FMUs, built once per test session by the real toolchain."""

import os
from ctypes import byref
from pathlib import Path

import pytest
from fmpy import fmi2
from fmpy.logging import addLoggerProxy

from cosim.toolchain.builder import build_all
from tests.engine.fmus.build import MODELS, build

ROOT = Path(__file__).resolve().parents[1]
MODELICA = ROOT / "modelica"

# `python -m cosim` in a subprocess runs the checkout under test, not whichever copy is installed.
os.environ["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))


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
def test_fmus(tmp_path_factory) -> dict[int, Path]:
    """FMI version -> folder with the engine's test FMUs (tests/engine/fmus): typed.fmu (every
    variable type), timed.fmu, ball.fmu, fatal.fmu and stopper.fmu."""
    out = tmp_path_factory.mktemp("test-fmus")
    for version in (2, 3):
        for model in MODELS:
            build(model, version, out)
    return {version: out / f"fmi{version}" for version in (2, 3)}


@pytest.fixture(scope="session", autouse=True)
def project_fmus() -> None:
    """The project's own fmus/ up to date before any test, as `cosim run` would build them on
    demand: a test that counts the lines a command prints then does not meet the one-time
    "building FMU ..." messages of whichever test happens to run first."""
    build_all(MODELICA, ROOT / "fmus")


@pytest.fixture(scope="session")
def fmu_dir(fmu_dirs, fmi_version) -> Path:
    return fmu_dirs[fmi_version]


_LIVE_LOGGER = fmi2.fmi2CallbackLoggerTYPE(fmi2.printLogMessage)
_LIVE_CALLBACKS = fmi2.fmi2CallbackFunctions()


@pytest.fixture(autouse=True)
def live_fmpy_logger():
    """FMPy's FMI 2 logger proxy keeps one process-wide Python logger, the last registered:
    after `fmpy.simulate_fmu(..., logger=...)` returns, that logger is freed while the proxy
    still points at it, and the next FMU that logs through FMPy's default callbacks would call
    freed memory. Register a logger that lives as long as the tests after each test."""
    yield
    _LIVE_CALLBACKS.logger = _LIVE_LOGGER  # the proxy replaces it by itself on registration
    addLoggerProxy(byref(_LIVE_CALLBACKS))
