"""Run health: the data-driven checks on a small engine system (closed forms), the stance leg's
ankle force against the momentum of its recorded motion, and the paper's failing push case
through the command line (warnings, exit 0, and 3 with --strict)."""

import json
from fnmatch import fnmatchcase
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from tests.engine.engine_models import Source

from cosim.cli import STRICT_EXIT, main
from cosim.engine import Execution, GaussSeidel, System
from cosim.engine.variables import Causality
from cosim.scenario import health
from cosim.scenario.health import Check
from cosim.scenario.loader import load_built

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "scenarios"


def test_checks_bind_to_matching_variables_and_read_parameter_limits():
    """y = slope t on [0, 1] s for two sources (slopes 1 and 3): a maximum against each
    source's own `slope` parameter passes (max = slope at t = 1); against a fixed 2 m/s the
    steeper source fails, named with its time; a minimum bound and an unmatched check."""
    system = System([Source("a", {"slope": 1.0}), Source("b", {"slope": 3.0})], [])
    checks = (Check("own", ("*.y",), "maximum", "m/s", "slope", margin=1e-12, problem="above its slope"),
              Check("fixed", ("*.y",), "maximum", "m/s", 2.0, problem="too fast"),
              Check("floor", ("a.y",), "minimum", "m/s", 0.5, below=True, problem="too slow"),
              Check("absent", ("c.*",), "maximum", "1", 0.0))
    bound = health.watches(system, checks)
    assert [w.check.key for w in bound] == ["own", "fixed", "floor"]
    stats = health.observer(bound)
    Execution(system, GaussSeidel(), 0.25, 0.0, 1.0, observers=[stats]).run()
    result = health.summary(bound, stats, coupling=None)
    own, fixed, floor = (result["checks"][k] for k in ("own", "fixed", "floor"))
    assert own["ok"] and own["value"] == 3.0 and own["limit"] == 3.0
    assert not fixed["ok"] and (fixed["value"], fixed["variable"], fixed["time"]) == (3.0, "b.y", 1.0)
    assert not floor["ok"] and (floor["value"], floor["time"]) == (0.0, 0.0)
    assert result["warnings"] == ["too fast: fixed 3 m/s (b.y at t = 1 s), limit <= 2 m/s",
                                  "too slow: floor 0 m/s (a.y at t = 0 s), limit >= 0.5 m/s"]


@pytest.mark.parametrize("scenario", ["stance_push.yaml", "walking_push.yaml"])
def test_checks_watch_what_fnmatch_on_every_variable_matches(scenario):
    """Matching per component (and by name without a wildcard) binds the variables, in the
    same order, that fnmatch on every "component.variable" pair binds: the checks' own
    definition, for every shipped check and for patterns with ?, [] and wildcards on both sides."""
    _, built, _ = load_built(SCENARIOS / scenario)
    checks = health.CHECKS + (Check("any", ("*_?[24].f", "leg.q_*", "drive*.V", "*.hip_?"), "maximum", "1"),
                              Check("parameters", ("drive_*.I_peak",), "maximum", "A"))
    pairs = [(c.name, v) for c in built.system.components for v, var in c.variables.items()
             if var.causality is not Causality.PARAMETER]
    bound = {w.check.key: w.variables for w in health.watches(built.system, checks)}
    for check in checks:
        patterns = [p.partition(".")[::2] for p in check.patterns]
        expected = tuple(f"{c}.{v}" for c, v in pairs
                         if any(fnmatchcase(c, pc) and fnmatchcase(v, pv) for pc, pv in patterns))
        assert bound.get(check.key, ()) == expected, check.key
    assert len(bound["any"]) > 10 and "parameters" not in bound  # parameters are not watched


def run(scenario: Path, csv: Path, *flags: str) -> int:
    return main(["run", "-q", *flags, str(scenario), "-o", str(csv)])


def sidecar(csv: Path) -> dict:
    return json.loads(csv.with_name(csv.name + ".json").read_text())


@pytest.mark.slow
def test_stance_ankle_force_equals_the_momentum_rate_of_the_recorded_motion(tmp_path):
    """The recorded ankle force R (ground on leg) against Newton for the whole leg from the
    recorded positions alone: over every 20 ms window, the change of the centre of mass's
    momentum (central differences of the recorded knee, hip and ankle: uniform rods, 2 kg each)
    equals the impulse of R + m g + F_ext. The forces are held over each 1 ms step, so the
    recorded end-of-step value stands for the step: bound 1.5 % of the force's range."""
    csv = tmp_path / "push.csv"
    assert run(SCENARIOS / "stance_push.yaml", csv) == 0
    t = pd.read_csv(csv)
    h, m, g = 1e-3, 4.0, 9.81
    point = lambda name: t[[f"leg.{name}_x", f"leg.{name}_z"]].to_numpy()  # noqa: E731
    com = ((point("ankle") + point("knee")) / 2 + (point("knee") + point("hip")) / 2) / 2
    velocity = (com[2:] - com[:-2]) / (2 * h)  # at t[1:-1]
    ankle = t[["leg.ankle_Fx", "leg.ankle_Fz"]].to_numpy()
    total = ankle + t[["leg.F_ext_x", "leg.F_ext_z"]].to_numpy() + [0.0, -m * g]
    window = 20
    for a in range(1, len(t) - window - 1, window):
        b = a + window
        change = m * (velocity[b - 1] - velocity[a - 1])
        impulse = np.trapezoid(total[a:b + 1], dx=h, axis=0)
        assert np.all(np.abs(change - impulse) / (window * h) <= 0.015 * np.ptp(ankle, axis=0)), t.time[a]
    assert sidecar(csv)["health"]["checks"]["min_ankle_normal_force"]["value"] == pytest.approx(ankle[:, 1].min())


@pytest.mark.slow
def test_paper_push_fails_physically_with_warnings_and_strict_exit_code(tmp_path, capsys):
    """scenarios/stance_push_paper.yaml (K = 3000 N/m, 24 V): the run completes (exit 0) and
    warns that the leg goes below the ground, the foot would pull, the drives saturate; with
    --strict the exit code is 3. The health figures are those of the recorded CSV, and no drive
    current exceeds its amplifier's peak. The quiet stance passes --strict."""
    csv = tmp_path / "paper.csv"
    assert run(SCENARIOS / "stance_push_paper.yaml", csv) == 0
    err = capsys.readouterr().err
    for reason in ("leg below the ground", "foot pulling the ground", "drive voltage saturated"):
        assert f"warning: {reason}" in err
    meta = sidecar(csv)
    assert meta["status"] == "completed" and meta["health"]["warnings"]
    t = pd.read_csv(csv)
    checks = meta["health"]["checks"]
    lowest = t[["leg.hip_z", "leg.knee_z", "leg.ankle_z"]].to_numpy().min()
    assert lowest < -0.1 and checks["lowest_point"]["value"] == lowest and not checks["lowest_point"]["ok"]
    currents = np.abs(t[[c for c in t.columns if c.startswith("drive_") and c.endswith(".i")]].to_numpy())
    assert checks["peak_current"]["value"] == currents.max() <= checks["peak_current"]["limit"] + 1e-6
    assert run(SCENARIOS / "stance_push_paper.yaml", csv, "--strict") == STRICT_EXIT
    quiet = tmp_path / "stance.csv"
    assert run(SCENARIOS / "stance.yaml", quiet, "--strict") == 0
    assert sidecar(quiet)["health"]["warnings"] == []
