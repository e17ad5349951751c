"""Scenario mistakes that only the models reveal: an explicit Muscle FMU with an input the leg
system leaves unconnected, or with a unit that does not match its connection. Both are one
line naming the file, the line and the `fmus` key, exit code 2."""

import pytest

from cosim.cli import main
from cosim.toolchain.builder import build_fmu
from tests.conftest import MODELICA

pytestmark = pytest.mark.slow

VARIANTS = {
    "extra_input": (
        'input Real v_joint(unit = "m/s") "Joint-side velocity";',
        'input Real v_joint(unit = "m/s") "Joint-side velocity";\n  input Real extra(unit = "N") "Not driven";',
        "fmus.muscle: inputs left unconnected: muscle_e2.extra, muscle_f2.extra",
    ),
    "unit_mismatch": (
        'input Real x_motor(unit = "m")',
        'input Real x_motor(unit = "mm")',
        "fmus: connection 'drive_e2.x' -> 'muscle_e2.x_motor': unit 'm' of 'drive_e2.x' differs from unit 'mm'",
    ),
}


@pytest.mark.parametrize("variant", VARIANTS)
def test_model_mismatch_is_one_line_with_the_fmus_key(tmp_path, capsys, variant):
    old, new, message = VARIANTS[variant]
    source = (MODELICA / "Muscle.mo").read_text()
    assert old in source
    (tmp_path / "Muscle.mo").write_text(source.replace(old, new))
    fmu = build_fmu(tmp_path / "Muscle.mo", tmp_path / "fmus")
    scenario = tmp_path / "s.yaml"
    scenario.write_text(f"name: mismatch\nfmus:\n  muscle: {fmu}\n")
    assert main(["validate", str(scenario)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{scenario}:3: {message}" in err
