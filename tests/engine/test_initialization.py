"""Initialisation in the order of the connection graph: chains settle in one pass, whatever
their declaration order; algebraic loops are found, named and iterated."""

import pytest
from tests.engine.engine_models import Affine, Integrator

from cosim.engine import Connection, Execution, FmuComponent, Jacobi, Recorder, System, Table
from cosim.toolchain.builder import build_fmu

GAIN = """model Gain "y = k u + offset"
  parameter Real k(unit = "1") = 1 "Gain";
  parameter Real offset(unit = "1") = 0 "Offset";
  input Real u(unit = "1") "Input";
  output Real y(unit = "1") "Output";
equation
  y = k * u + offset;
end Gain;
"""


def first_row(system, variables):
    table = Table()
    execution = Execution(system, Jacobi(), 0.5, 0.0, 1.0, observers=[Recorder(variables, sinks=[table])])
    summary = execution.run()
    return {v: table.column(v)[0] for v in variables}, summary.coupling


@pytest.fixture(scope="module")
def gain_fmu(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gain")
    (folder / "Gain.mo").write_text(GAIN)
    return build_fmu(folder / "Gain.mo", folder)


def test_a_chain_of_100_fmus_declared_sinks_first_settles_in_one_pass(gain_fmu):
    """g0.y = 1 (offset, no input), g_i.y = g_{i-1}.y + 1: the far end reads 100 at t = 0."""
    n = 100
    gains = [FmuComponent(gain_fmu, f"g{i}", {"k": 0.0 if i == 0 else 1.0, "offset": 1.0}) for i in range(n)]
    connections = [Connection(f"g{i - 1}.y", f"g{i}.u") for i in range(1, n)]
    system = System(gains[::-1], connections[::-1])
    values, coupling = first_row(system, [f"g{n - 1}.y", "g50.y"])
    assert values == {f"g{n - 1}.y": 100.0, "g50.y": 51.0}
    assert coupling.initialization_settled and coupling.initialization_passes == 1
    assert coupling.algebraic_loops == ()


def test_the_fmu_declares_its_initial_dependencies(gain_fmu):
    assert FmuComponent(gain_fmu, "g").feedthrough == {"y": ("u",)}


def test_components_without_feedthrough_break_no_chain():
    """An integrator's output does not depend on its input: a loop through it is no loop."""
    a, i = Affine("a", {"offset": 2.0}), Integrator("i", {"y": 0.0})
    i.feedthrough = {}
    system = System([a, i], [Connection("i.y", "a.u"), Connection("a.y", "i.u")])
    values, coupling = first_row(system, ["a.y"])
    assert values == {"a.y": 2.0} and coupling.algebraic_loops == ()


def test_an_algebraic_loop_is_named_and_iterated_to_its_fixed_point():
    """a.y = 0.5 b.y + 1, b.y = 0.5 a.y: the fixed point a.y = 4/3, b.y = 2/3."""
    a, b = Affine("a", {"slope": 0.5, "offset": 1.0}), Affine("b", {"slope": 0.5})
    system = System([a, b], [Connection("b.y", "a.u"), Connection("a.y", "b.u")])
    values, coupling = first_row(system, ["a.y", "b.y"])
    assert values["a.y"] == pytest.approx(4 / 3, rel=1e-11) and values["b.y"] == pytest.approx(2 / 3, rel=1e-11)
    (loop,) = coupling.algebraic_loops
    assert set(loop.variables) == {"a.u", "a.y", "b.u", "b.y"} and loop.converged
    assert coupling.initialization_settled


def test_a_diverging_algebraic_loop_is_reported_unsettled():
    """Slope 2 around the loop: the fixed-point iteration diverges and says so."""
    a, b = Affine("a", {"slope": 2.0, "offset": 1.0}), Affine("b", {"slope": 1.0})
    system = System([a, b], [Connection("b.y", "a.u"), Connection("a.y", "b.u")])
    _, coupling = first_row(system, ["a.y"])
    (loop,) = coupling.algebraic_loops
    assert not loop.converged and not coupling.initialization_settled


def test_fmu_variability_comes_from_the_model_description(gain_fmu):
    from cosim.engine import Variability

    variables = FmuComponent(gain_fmu, "g").variables
    assert variables["k"].variability is Variability.TUNABLE and variables["k"].changeable
    assert variables["y"].variability is Variability.CONTINUOUS and not variables["y"].changeable
