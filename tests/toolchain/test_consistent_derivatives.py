"""After an input is set between steps, the FMU solves F(xdot, x, zr, u) = 0 again for the
derivatives (the first substep's error estimate starts from them): in one Newton step when F is
affine in them (the DC motor: the armature and rotor equations solved by hand), by Newton's
iterations when not (der(x) + der(x)^3 = u - x, against the cubic's real root)."""

import numpy as np
import pytest

from cosim.toolchain.builder import build_fmu
from tests.toolchain.stepping import get_values, initialise, open_fmu, set_values
from tests.toolchain.test_plant_models import parameters

CUBIC = """model Cubic
  input Real u;
  Real x(start = 0.5, fixed = true);
equation
  der(x) + der(x) ^ 3 = u - x;
end Cubic;
"""


def test_an_affine_models_derivatives_follow_a_new_input(fmu_dir):
    fmu = fmu_dir / "DCMotor.fmu"
    p = parameters(fmu)
    slave, vrs = open_fmu(fmu)
    try:
        initialise(slave, vrs, {})
        set_values(slave, vrs, {"V": 5.0, "tau_load": 0.01})
        for k in range(3):
            slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        set_values(slave, vrs, {"V": -2.0, "tau_load": 0.02})
        w, i, dw, di = get_values(slave, vrs, ["w", "i", "der(w)", "der(i)"])
        assert i != 0.0 and w != 0.0
        assert di == pytest.approx((-2.0 - p["R"] * i - p["Ke"] * w) / p["L"], rel=1e-12)
        assert dw == pytest.approx((p["Kt"] * i - p["b"] * w - 0.02) / p["J"], rel=1e-12)
    finally:
        slave.freeInstance()


def test_a_non_affine_models_derivative_follows_a_new_input(tmp_path):
    (tmp_path / "Cubic.mo").write_text(CUBIC)
    slave, vrs = open_fmu(build_fmu(tmp_path / "Cubic.mo", tmp_path / "out"))
    try:
        initialise(slave, vrs, {"u": 1.0})
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=1e-2)
        set_values(slave, vrs, {"u": 9.0})
        x, dx = get_values(slave, vrs, ["x", "der(x)"])
        root = [r.real for r in np.roots([1.0, 0.0, 1.0, -(9.0 - x)]) if abs(r.imag) < 1e-12]
        assert dx == pytest.approx(root[0], rel=1e-12)
    finally:
        slave.freeInstance()
