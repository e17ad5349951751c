"""The engine's own test FMUs (tests/engine/fmus), compiled once per test session."""

from pathlib import Path

import pytest

from tests.engine.fmus.build import MODELS, build


@pytest.fixture(scope="session")
def test_fmus(tmp_path_factory) -> dict[int, Path]:
    """FMI version -> folder with typed.fmu, timed.fmu, ball.fmu and stopper.fmu."""
    out = tmp_path_factory.mktemp("test-fmus")
    for version in (2, 3):
        for model in MODELS:
            build(model, version, out)
    return {version: out / f"fmi{version}" for version in (2, 3)}
