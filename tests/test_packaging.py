"""A non-editable install: the wheel built from the repository, installed into a fresh venv,
runs a short scenario from a folder outside the repository, building its FMUs from the
Modelica sources shipped in the package into the user cache.

The wheel is installed with --no-deps and the venv sees the running interpreter's
site-packages for the dependencies: a full install downloads ~400 MB and took 5 min 12 s
on the project machine (2026-12-15), too slow for CI."""

import os
import shutil
import site
import subprocess
import sys

import pandas as pd
import pytest

from cosim import __version__
from tests.conftest import ROOT


@pytest.mark.slow
def test_wheel_in_a_fresh_venv_runs_a_scenario_outside_the_repository(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "COSIM_FMU_DIR")}  # not the checkout
    source = tmp_path / "source"  # what a checkout holds, without build artefacts
    source.mkdir()
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(ROOT / name, source / name)
    for folder in ("cosim", "modelica"):
        shutil.copytree(ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__", "*.so"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp_path / "dist"), str(source)],
                   check=True, capture_output=True, env=env)
    wheel, = (tmp_path / "dist").glob(f"cosim-{__version__}-*.whl")

    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, env=env)
    python = venv / "bin" / "python"
    packages = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                              check=True, capture_output=True, text=True, env=env).stdout.strip()
    subprocess.run([python, "-m", "pip", "install", "--no-deps", "-q", str(wheel)], check=True, capture_output=True, env=env)
    with open(f"{packages}/dependencies.pth", "w") as pth:  # then the dependencies, after the venv's own packages
        pth.write("\n".join(site.getsitepackages()) + "\n")

    outside = tmp_path / "elsewhere"
    outside.mkdir()
    shutil.copy(ROOT / "scenarios" / "stance.yaml", outside / "stance.yaml")
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    env["NUMBA_DISABLE_JIT"] = "1"  # the leg's kernels as Python: 50 steps, no 15-30 s compile of a fresh install
    located = subprocess.run([python, "-c", "import cosim; print(cosim.__file__)"], cwd=outside, env=env,
                             check=True, capture_output=True, text=True).stdout
    assert located.startswith(packages)
    result = subprocess.run([venv / "bin" / "cosim", "run", "stance.yaml", "--stop-time", "0.05", "-o", "r.csv"],
                            cwd=outside, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    fmus = tmp_path / "cache" / "cosim" / "fmus" / __version__
    assert {p.name for p in fmus.glob("*.fmu")} == {"MotorDrive.fmu", "Muscle.fmu"}
    assert f"building FMU Muscle from {packages}/cosim/modelica/Muscle.mo into {fmus}" in result.stderr
    frame = pd.read_csv(outside / "r.csv", comment="#")
    assert len(frame) == 51 and frame["time"].iloc[-1] == pytest.approx(0.05)
