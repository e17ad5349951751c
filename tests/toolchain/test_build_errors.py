"""User mistakes in Modelica sources and a broken environment give one clear line; a failing
FMU reports the variable, the equation and the time; builds are cached by content hash."""

import shutil
import subprocess
import sys

import fmpy
import numpy as np
import pytest

from cosim.toolchain.builder import build_all, build_fmu
from tests.conftest import MODELICA


def cosim(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "cosim", *args], cwd=cwd, capture_output=True, text=True, env=env)


@pytest.fixture
def project(tmp_path):
    """A copy of the project's Modelica folder with its FMUs built once."""
    shutil.copytree(MODELICA, tmp_path / "modelica")
    assert cosim("build", cwd=tmp_path).returncode == 0
    return tmp_path


@pytest.mark.parametrize("source, location, message", [
    ("model Syn\n  Real x;\nequation\n  der(x) = -x\nend Syn;\n", "Syn.mo:5:1", "unexpected `end`"),
    ("model Sem\n  Real x(start = 1);\nequation\n  der(x) = -y;\nend Sem;\n", "Sem.mo:4", "unresolved component reference: 'y'"),
    ("model Bounce\n  Real h(start = 1, fixed = true);\n  Real v(start = 0, fixed = true);\nequation\n"
     "  der(h) = v;\n  der(v) = -9.81;\n  when h < 0 then\n    reinit(v, -0.8 * pre(v));\n  end when;\nend Bounce;\n",
     "Bounce.mo:8", "a when-clause (reinit or assignment) is not supported"),
    ("model Arr\n  Real x[2](each start = 1, each fixed = true);\nequation\n  der(x) = -x;\nend Arr;\n",
     "Arr.mo:4", "an array (or a for-equation) is not supported"),
    ("model Latin\n  Real x(start = 1) \"caf\xe9\";\nequation\n  der(x) = -x;\nend Latin;\n", "Latin.mo:2",
     "the file is not UTF-8 text (byte 0xe9)"),
], ids=["syntax", "semantics", "when-reinit", "array", "latin-1"])
def test_modelica_error_is_one_line_with_location_and_keeps_earlier_fmus(project, source, location, message):
    before = {p.name: p.read_bytes() for p in (project / "fmus").glob("*.fmu")}
    name = location.split(".")[0]
    (project / "modelica" / f"{name}.mo").write_bytes(source.encode("latin-1"))
    result = cosim("build", "--force", cwd=project)
    assert result.returncode != 0
    assert result.stderr.strip().count("\n") == 0, result.stderr
    assert location in result.stderr and message in result.stderr
    assert "Traceback" not in result.stderr
    assert {p.name: p.read_bytes() for p in (project / "fmus").glob("*.fmu")} == before


def test_missing_c_compiler_is_one_line(project):
    import os

    result = cosim("build", "--force", cwd=project, env={**os.environ, "CC": "no-such-cc"})
    assert result.returncode != 0
    assert result.stderr.strip() == "cosim build: error: no C compiler found: 'no-such-cc' is not on PATH (install gcc or set CC)"


def test_rebuilds_only_what_changed(project):
    results = {r.model: r.rebuilt for r in build_all(project / "modelica", project / "fmus")}
    assert results == {"DCMotor": False, "JointDrive": False, "MotorDrive": False, "Muscle": False}
    muscle = project / "modelica" / "Muscle.mo"
    muscle.write_text(muscle.read_text().replace("= 3000", "= 3500"))
    results = {r.model: r.rebuilt for r in build_all(project / "modelica", project / "fmus")}
    assert results == {"DCMotor": True, "JointDrive": True, "MotorDrive": True, "Muscle": True}  # a model may use any file of its folder
    assert not any(r.rebuilt for r in build_all(project / "modelica", project / "fmus"))
    assert all(r.rebuilt for r in build_all(project / "modelica", project / "fmus", force=True))


BLOW_UP = """model BlowUp
  input Real u(start = 1);
  output Real y "square root of the input";
  output Real x(start = 1, fixed = true);
equation
  y = sqrt(u);
  der(x) = sqrt(u - 2) * x;
end BlowUp;
"""


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_failing_fmu_reports_variable_equation_and_time(tmp_path, fmi_version):
    """A NaN in an explicit output is named with the time; a NaN inside the implicit solve is a
    failed Newton iteration naming the equation's file and line."""
    (tmp_path / "BlowUp.mo").write_text(BLOW_UP.replace("sqrt(u - 2)", "(u - 2)"))
    fmu = build_fmu(tmp_path / "BlowUp.mo", tmp_path, fmi_version)
    messages = []
    logger = lambda *args: messages.append(args[-1].decode() if isinstance(args[-1], bytes) else str(args[-1]))
    # fmpy interpolates inputs linearly; a repeated time makes a step, seen by the step ending at 0.011 s
    signal = np.array([(0.0, 1.0), (0.0105, 1.0), (0.0105, -1.0)], dtype=[("time", float), ("u", float)])
    with pytest.raises(Exception, match="DoStep"):
        fmpy.simulate_fmu(str(fmu), stop_time=0.05, output_interval=1e-3, input=signal, logger=logger)
    assert any("y is not finite at t = 0.011 s" in m for m in messages), messages

    (tmp_path / "BlowUp.mo").write_text(BLOW_UP)
    fmu = build_fmu(tmp_path / "BlowUp.mo", tmp_path, fmi_version)
    messages.clear()
    with pytest.raises(Exception):
        fmpy.simulate_fmu(str(fmu), stop_time=0.05, output_interval=1e-3, start_values={"u": 3.0},
                          input=np.array([(0.0, 3.0), (0.0205, 3.0), (0.0205, 1.0)], dtype=signal.dtype), logger=logger)
    assert any("Newton iteration failed at t = 0.02" in m and "BlowUp.mo:7" in m for m in messages), messages


SINGULAR = """model Zsingular
  Real x(start = 1, fixed = true);
  Real y;
  Real z;
equation
  der(x) = -x + y;
  y = 1;
  2 * y = 2;
end Zsingular;
"""


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.mark.slow
def test_an_error_after_the_front_end_replaces_no_fmu(project):
    """A structurally singular model passes the front end and fails in the numerics, after
    the models before it (alphabetically) were compiled: none of their FMUs is replaced."""
    fmus = project / "fmus"
    before = _snapshot(fmus)
    (project / "modelica" / "Zsingular.mo").write_text(SINGULAR)
    result = cosim("build", "--force", "-q", cwd=project)  # -q: no "building FMU ..." progress lines
    assert result.returncode != 0 and result.stderr.count("\n") == 1, result.stderr
    assert "Zsingular.mo: the equations are structurally singular" in result.stderr
    assert _snapshot(fmus) == before  # no FMU, record or scratch folder changed or left


@pytest.mark.slow
def test_a_replaced_fmu_is_rebuilt(project):
    fmus = project / "fmus"
    shutil.copy(fmus / "MotorDrive.fmu", fmus / "Muscle.fmu")
    rebuilt = {r.model: r.rebuilt for r in build_all(project / "modelica", fmus)}
    assert rebuilt.pop("Muscle") and rebuilt and not any(rebuilt.values())  # only the replaced one
    assert fmpy.read_model_description(str(fmus / "Muscle.fmu")).modelName == "Muscle"


@pytest.mark.slow
def test_another_c_compiler_rebuilds(project, monkeypatch):
    """CC names a compiler with another identity (a gcc wrapper reporting another version):
    every FMU is rebuilt with it, and again when CC goes back."""
    wrapper = project / "other-cc"
    wrapper.write_text('#!/bin/sh\nif [ "$1" = --version ]; then echo "other-cc 1.0"; exit 0; fi\n'
                       'exec gcc "$@"\n')
    wrapper.chmod(0o755)
    monkeypatch.setenv("CC", str(wrapper))
    assert all(r.rebuilt for r in build_all(project / "modelica", project / "fmus"))
    assert not any(r.rebuilt for r in build_all(project / "modelica", project / "fmus"))
    monkeypatch.setenv("CC", "gcc")
    assert all(r.rebuilt for r in build_all(project / "modelica", project / "fmus"))
