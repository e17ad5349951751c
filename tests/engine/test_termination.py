"""An FMU's request to terminate (FMI 2 fmi2Discard + fmi2Terminated, FMI 3 terminateSimulation)
ends the run cleanly at the start of the requesting step, its rows kept: through the native
group stepper and through Python calls, for both FMI versions. The FMU is the project's own
first-order lag (y' = (u - y) / T, y = 1 - exp(-t / T) for u = 1) with a terminating doStep."""

import math

import numpy as np
import pytest

from cosim.engine import Execution, FmuComponent, Jacobi, Recorder, System, Table
from cosim.toolchain.builder import build_fmu
from tests.engine.terminating import terminating_fmu
from tests.engine.test_fmu_component import LAG

pytestmark = pytest.mark.slow

STOP_AT, T = 0.3, 0.25


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def terminating_lag(request, tmp_path_factory):
    folder = tmp_path_factory.mktemp(f"lag{request.param}")
    (folder / "Lag.mo").write_text(LAG)
    fmu = build_fmu(folder / "Lag.mo", folder / "built", fmi_version=request.param)
    return terminating_fmu(fmu, STOP_AT, folder / "TerminatingLag.fmu")


@pytest.mark.parametrize("native", [True, False], ids=["native", "python"])
def test_a_termination_request_ends_the_run_cleanly_with_its_rows(terminating_lag, native):
    h = 1e-3
    lag = FmuComponent(terminating_lag, "lag", start_values={"u": 1.0, "T": T})
    table = Table()
    execution = Execution(System([lag], []), Jacobi(native=native), h, 0.0, 1.0,
                          observers=[Recorder(["lag.y"], [table])])
    summary = execution.run()
    assert summary.terminated == f"terminated by lag at t={STOP_AT:g} s"
    assert summary.end_time == pytest.approx(STOP_AT, abs=1e-12)
    assert summary.steps == round(STOP_AT / h)
    assert table.ended_early is None
    assert table.times[-1] == pytest.approx(STOP_AT, abs=1e-12) and len(table.times) == round(STOP_AT / h) + 1
    expected = 1.0 - np.exp(-table.times / T)
    assert np.max(np.abs(table.column("lag.y") - expected)) < 1e-4
    assert table.column("lag.y")[-1] == pytest.approx(1.0 - math.exp(-STOP_AT / T), abs=1e-4)
