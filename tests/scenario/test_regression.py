"""Regression: every shipped scenario reproduces its reference in results/ through `cosim compare`."""

import pytest

from cosim.cli import main
from cosim.scenario.references import shipped_scenarios
from tests.conftest import ROOT

SCENARIOS = shipped_scenarios(ROOT / "scenarios")


def test_every_shipped_scenario_has_a_reference():
    assert SCENARIOS
    for scenario in SCENARIOS:
        assert (ROOT / "results" / f"{scenario.stem}.csv").exists(), scenario.stem


@pytest.mark.slow
@pytest.mark.parametrize("scenario", SCENARIOS, ids=[s.stem for s in SCENARIOS])
def test_scenario_matches_its_reference(tmp_path, scenario, capsys):
    result = tmp_path / f"{scenario.stem}.csv"
    assert main(["run", str(scenario), "-o", str(result), "-q"]) == 0
    reference = ROOT / "results" / f"{scenario.stem}.csv"
    assert main(["compare", str(result), str(reference), "--rtol", "1e-6"]) == 0, capsys.readouterr().out
