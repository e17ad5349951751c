"""A sweep re-run reuses a completed run only if nothing it depends on changed: a run's id
hashes its scenario, the contents of the FMU and SSP files it reads and cosim's sources. An
FMU rebuilt with another solver tolerance is a new run (its results those of a direct run
of the new FMU); a run that an FMU ended cleanly ("terminated by ...") counts as done."""

import json
import math
import shutil
from pathlib import Path

import pandas as pd

import cosim.leg.jit
from cosim.cache import sources_hash
from cosim.cli import main
from cosim.sweep import execute, load
from cosim.sweep.config import run_files, run_id
from cosim.toolchain.builder import build_fmu

SPRING = """model Spring
  Real x(start = 1, fixed = true);
  Real v(start = 0, fixed = true);
equation
  der(x) = v;
  der(v) = -400 * x;
  annotation(experiment(StopTime = 0.1, Tolerance = {tolerance}));
end Spring;
"""
"""x = cos(20 t)."""
SYSTEM = ("name: spring\nsystem:\n  components:\n    spring: {{fmu: {fmu}}}\n"
          "simulation: {{step: 0.02, stop_time: 0.1}}\noutputs: [spring.x]\n")
SWEEP = "base: system.yaml\naxes:\n  simulation.step: [0.02, 0.05]\nmetrics: [final:spring.x]\n"


def build_spring(folder: Path, tolerance: str) -> Path:
    (folder / "Spring.mo").write_text(SPRING.format(tolerance=tolerance))
    return build_fmu(folder / "Spring.mo", folder / "fmus", 2)


def test_a_rebuilt_fmu_makes_its_runs_new_and_an_unchanged_one_reuses_them(tmp_path):
    fmu = build_spring(tmp_path, "1e-3")
    (tmp_path / "system.yaml").write_text(SYSTEM.format(fmu=fmu))
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    first = execute(load(tmp_path / "sweep.yaml", tmp_path / "out"), progress=False, serial=True)
    assert (first.ran, first.reused) == (2, 0) and first.ok
    again = execute(load(tmp_path / "sweep.yaml", tmp_path / "out"), progress=False, serial=True)
    assert (again.ran, again.reused) == (0, 2)
    loose = {row["simulation.step"]: row["final:spring.x"] for _, row in first.table.iterrows()}

    assert build_spring(tmp_path, "1e-9") == fmu  # the same file, other bytes
    rebuilt = execute(load(tmp_path / "sweep.yaml", tmp_path / "out"), progress=False, serial=True)
    assert (rebuilt.ran, rebuilt.reused) == (2, 0) and rebuilt.ok
    assert set(rebuilt.table["run"]).isdisjoint(first.table["run"])
    for _, row in rebuilt.table.iterrows():
        step = row["simulation.step"]
        (tmp_path / "direct.yaml").write_text(SYSTEM.format(fmu=fmu).replace("step: 0.02", f"step: {step}"))
        assert main(["run", str(tmp_path / "direct.yaml"), "-o", str(tmp_path / "direct.csv"), "-q"]) == 0
        pd.testing.assert_frame_equal(pd.read_csv(row["csv"], comment="#"),
                                      pd.read_csv(tmp_path / "direct.csv", comment="#"), check_exact=True)
        exact = math.cos(20 * 0.1)
        assert abs(row["final:spring.x"] - exact) < 1e-7 < abs(loose[step] - exact)  # the tighter solver's


def test_a_run_an_fmu_terminated_counts_as_done(test_fmus, tmp_path):
    stopper = test_fmus[2] / "stopper.fmu"
    (tmp_path / "system.yaml").write_text(
        f"name: stop\nsystem:\n  components:\n    stopper: {{fmu: {stopper}}}\n"
        "simulation: {step: 0.01, stop_time: 0.5}\noutputs: [stopper.y, stopper.steps]\n")
    (tmp_path / "sweep.yaml").write_text(
        "base: system.yaml\naxes:\n  system.components.stopper.parameters.t_stop: [0.2, 0.3]\n"
        "metrics: [final:stopper.steps]\n")
    first = execute(load(tmp_path / "sweep.yaml", tmp_path / "out"), progress=False, serial=True)
    assert first.ran == 2 and first.ok
    for _, row in first.table.iterrows():
        t_stop = row["system.components.stopper.parameters.t_stop"]
        sidecar = json.loads(Path(row["csv"] + ".json").read_text())
        assert sidecar["status"] == f"terminated by stopper at t={t_stop:g} s"
        assert row["final:stopper.steps"] == round(t_stop / 0.01)  # the rows up to the termination
    again = execute(load(tmp_path / "sweep.yaml", tmp_path / "out"), progress=False, serial=True)
    assert (again.ran, again.reused) == (0, 2) and again.ok


def test_the_sources_hash_follows_every_source_file_of_its_scope(tmp_path):
    scope = tmp_path / "package"
    shutil.copytree(Path(cosim.leg.jit.__file__).parent, scope, ignore=shutil.ignore_patterns("__pycache__"))
    (scope / "native").mkdir()
    (scope / "native" / "step.c").write_text("int f(void) { return 1; }\n")
    before = sources_hash(scope)
    assert sources_hash(scope) == before
    (scope / "notes.txt").write_text("not a source file")
    assert sources_hash(scope) == before
    (scope / "native" / "step.c").write_text("int f(void) { return 2; }\n")
    assert sources_hash(scope) != before
    # the leg's kernel cache is named by the same helper over the leg package
    assert Path(cosim.leg.jit.numba.config.CACHE_DIR).name == f"leg-kernels-{sources_hash(Path(cosim.leg.jit.PACKAGE))}"


def test_a_run_id_changes_with_the_code_and_the_files(tmp_path):
    fmu = build_spring(tmp_path, "1e-3")
    (tmp_path / "system.yaml").write_text(SYSTEM.format(fmu=fmu))
    (tmp_path / "sweep.yaml").write_text(SWEEP)
    run = load(tmp_path / "sweep.yaml", tmp_path / "out").runs[0]
    files = run_files(run.scenario, {})
    assert files == [fmu]
    assert run.id == run_id(run.scenario, files, sources_hash())
    assert run_id(run.scenario, files, "other code") != run.id
    assert run_id(run.scenario, [], sources_hash()) != run.id
