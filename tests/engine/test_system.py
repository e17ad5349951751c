"""Connection checks when a System is built, unconnected inputs, Gauss-Seidel order."""

import pytest
from tests.engine.engine_models import Affine, Integrator, LinearState, Source

from cosim.engine import (
    Causality, Connection, ConnectionCheckError, GaussSeidel, PythonComponent, System, Variable,
)
from cosim.engine.coupling import coupling


def test_unknown_component_is_named():
    with pytest.raises(ConnectionCheckError, match="unknown component 'nowhere'"):
        System([Source("s")], [Connection("nowhere.y", "s.y")])


def test_unknown_variable_is_named_with_the_candidates():
    with pytest.raises(ConnectionCheckError,
                       match=r"component 'i' has no variable 'speed' \(inputs: u\)"):
        System([Source("s"), Integrator("i")], [Connection("s.y", "i.speed")])


def test_wrong_causality_is_named():
    with pytest.raises(ConnectionCheckError, match="'i.u' is input, expected output"):
        System([Source("s"), Integrator("i")], [Connection("i.u", "s.y")])
    with pytest.raises(ConnectionCheckError, match="'i.k' is parameter, expected input"):
        System([Source("s"), Integrator("i")], [Connection("s.y", "i.k")])


def test_unit_mismatch_is_named():
    # Source.y is in m/s, LinearState.u in m.
    with pytest.raises(ConnectionCheckError,
                       match=r"unit 'm/s' of 's.y' differs from unit 'm' of 'x.u'"):
        System([Source("s"), LinearState("x")], [Connection("s.y", "x.u")])


def test_an_empty_unit_matches_any_unit():
    system = System([Source("s"), Affine("a")], [Connection("s.y", "a.u")])
    assert system.unconnected_inputs() == []


def test_an_input_driven_twice_is_rejected():
    with pytest.raises(ConnectionCheckError, match="input 'i.u' is driven twice"):
        System([Source("s"), Source("t"), Integrator("i")],
               [Connection("s.y", "i.u"), Connection("t.y", "i.u")])


def test_unconnected_inputs_are_listed_in_declaration_order():
    system = System([Integrator("first"), Source("s"), Integrator("second")],
                    [Connection("s.y", "second.u")])
    assert system.unconnected_inputs() == ["first.u"]


class Pass(PythonComponent):
    VARIABLES = (Variable("u", Causality.INPUT), Variable("y", Causality.OUTPUT))

    def step(self, time, step_size):
        self.values[1] = self.values[0]


def test_dependency_order_follows_connections_and_breaks_cycles_by_declaration():
    components = [Pass(n) for n in "abcd"]
    connections = [Connection("d.y", "c.u"), Connection("c.y", "b.u"), Connection("b.y", "a.u")]
    assert System(components, connections).dependency_order() == ("d", "c", "b", "a")
    cycle = [Connection("a.y", "b.u"), Connection("b.y", "a.u")]
    assert System([Pass("b"), Pass("a")], cycle).dependency_order() == ("b", "a")


def test_gauss_seidel_order_can_be_given_and_is_checked():
    system = System([Pass("a"), Pass("b")], [Connection("a.y", "b.u")])
    assert coupling(system, GaussSeidel(order=("b", "a")), 0.1).order == ("b", "a")
    with pytest.raises(Exception, match="must name every component exactly once"):
        coupling(system, GaussSeidel(order=("a",)), 0.1)
