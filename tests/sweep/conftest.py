"""A short stance scenario (0.15 s, push from 0.05 s) and sweep files written next to it."""

from pathlib import Path

import pytest

BASE = """\
name: short_push
leg: stance
muscle:
  K: 30000
motor:
  V_max: 48
external_forces:
  - force: [100.0, 0.0]
    start: 0.05
    compensated: false
simulation:
  step: 0.001
  stop_time: 0.15
"""


@pytest.fixture
def write_sweep(tmp_path):
    """write_sweep(text) -> path of sweeps/sweep.yaml, next to ../base.yaml."""
    (tmp_path / "base.yaml").write_text(BASE, encoding="utf-8")
    (tmp_path / "sweeps").mkdir(exist_ok=True)

    def write(text: str, name: str = "sweep.yaml") -> Path:
        path = tmp_path / "sweeps" / name
        path.write_text(text, encoding="utf-8")
        return path

    return write
