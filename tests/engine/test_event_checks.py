"""Events check what they change: only inputs and tunable parameters, never a fixed one."""

import pytest
from tests.engine.engine_models import Integrator, Source

from cosim.engine import (
    Causality, ConfigurationError, Connection, Execution, Jacobi, PythonComponent, SetValue, System,
    Variability, Variable,
)


class Plant(PythonComponent):
    VARIABLES = (Variable("u", Causality.INPUT), Variable("y", Causality.OUTPUT),
                 Variable("mass", Causality.PARAMETER, start=1.0, variability=Variability.FIXED),
                 Variable("gain", Causality.PARAMETER, start=1.0, variability=Variability.TUNABLE))

    def step(self, time, step_size):
        pass


def run(events):
    system = System([Plant("p"), Source("s"), Integrator("i")], [Connection("s.y", "i.u")])
    Execution(system, Jacobi(), 0.1, 0.0, 1.0, events=events).run()


def test_a_fixed_parameter_cannot_be_changed_by_an_event():
    with pytest.raises(ConfigurationError, match="'p.mass' is a fixed parameter: it cannot change after initialisation"):
        run([SetValue(0.5, "p.mass", 2.0)])


@pytest.mark.parametrize("target", ["p.gain", "p.u", "i.u"])
def test_inputs_and_tunable_parameters_can(target):
    run([SetValue(0.5, target, 2.0)])


def test_outputs_cannot():
    with pytest.raises(ConfigurationError, match="'p.y' is output; only inputs and parameters can be set"):
        run([SetValue(0.5, "p.y", 2.0)])
