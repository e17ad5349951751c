"""cosim.engine: a generic co-simulation master (it knows nothing about the models).

Concepts, one module each, after libcosim:

- **components** (``component``, ``fmu``): slaves behind one protocol, ``Component``.
  FMI 2.0/3.0 Co-Simulation FMUs (``FmuComponent``) and Python models
  (``PythonComponent``) expose their ``Variable``s, resolve names to handles once, and
  get/set values through preallocated float64 arrays; they can save and restore state.
- **system** (``system``): components plus ``Connection``s from an output to an input,
  written ``"component.variable"`` and checked when the ``System`` is built (existence,
  causality, type, unit). ``System.unconnected_inputs()`` lists what no connection drives.
- **algorithm** (``algorithm``): what to run, as configuration: ``Jacobi`` or
  ``GaussSeidel`` coupling, with input extrapolation of order 0-2 and optional iterative
  (strong) coupling (``Iteration``); ``Adaptive(base=Jacobi() | GaussSeidel(),
  absolute_tolerance=...)`` for error-controlled communication steps.
- **exchange** (``exchange``): the exchange of values: sample buffer, gather,
  extrapolation, input derivatives.
- **coupling** (``coupling``): the stepping strategies, Jacobi and Gauss-Seidel passes and
  iteration, on the exchange.
- **adaptive** (``adaptive``): step doubling (one step of H against two of H/2 from saved
  states, error on the exchanged outputs, rollback on rejection), an algorithm of its own.
- **initialization** (``initialization``): outputs propagated to inputs in the order of the
  connection graph, algebraic loops iterated and named.
- **group** (``group``): the native group stepper; the components that declare
  ``steps_natively`` (FMUs) are set, stepped and read in one C call per pass (compiled with
  gcc at first use, cached), shared with a worker thread while Python components step
  (``Jacobi(native=..., one_thread=...)``).
- **timebase** (``timebase``): the one owner of the time grid, start + k * tick.
- **events** (``events``): ``SetValue`` and ``Ramp`` on inputs or parameters at given times.
- **execution** (``execution``): owns the ``TimeBase``, initialises, applies events before
  each step, steps the coupling and notifies observers after it. Steps are one tick
  (fixed), a given ``step_sequence`` of ticks, or chosen by ``Adaptive`` (power-of-two
  ticks, landing on event times and the stop time); ``RunSummary`` reports
  accepted/rejected steps and the smallest/largest step.
- **observers** (``observers``): ``Recorder`` feeding ``CsvWriter`` / ``ParquetWriter`` / ``Table`` sinks,
  ``Statistics`` (extremes, RMS, time with flags set, without keeping samples) and
  ``ProgressBar``.
- **errors** (``errors``): ``CosimError`` and its subclasses.

Example::

    system = System([a, b], [Connection("a.x", "b.u"), Connection("b.y", "a.v")])
    recorder = Recorder(["a.x", "b.y"], sinks=[CsvWriter("out.csv")])
    Execution(system, GaussSeidel(), step_size=1e-3, start_time=0.0, stop_time=1.0,
              observers=[recorder, ProgressBar()]).run()
    # error-controlled: steps are power-of-two multiples of the 1e-4 s time base
    Execution(system, Adaptive(GaussSeidel(), absolute_tolerance=1e-6), step_size=1e-4,
              start_time=0.0, stop_time=1.0, observers=[recorder]).run()
"""

from .algorithm import Adaptive, Algorithm, CouplingStatistics, GaussSeidel, Iteration, Jacobi
from .component import Component, PythonComponent
from .errors import (
    ComponentError,
    ConfigurationError,
    ConnectionCheckError,
    ConvergenceError,
    CosimError,
    FmuFileError,
    TerminationRequested,
)
from .events import Event, Ramp, SetValue
from .execution import Execution, RunSummary
from .fmu import FmuComponent, describe_fmu
from .observers import (CsvWriter, Observer, ParquetWriter, ProgressBar, Recorder, RunInfo, SignalStatistics,
                        Sink, Statistics, Table)
from .system import Connection, System
from .timebase import TimeBase
from .variables import Causality, Variability, Variable, VariableType

__all__ = [
    "Adaptive",
    "Algorithm",
    "Causality",
    "Component",
    "ComponentError",
    "ConfigurationError",
    "Connection",
    "ConnectionCheckError",
    "ConvergenceError",
    "CosimError",
    "CouplingStatistics",
    "CsvWriter",
    "Event",
    "Execution",
    "FmuComponent",
    "FmuFileError",
    "describe_fmu",
    "GaussSeidel",
    "Iteration",
    "Jacobi",
    "Observer",
    "ParquetWriter",
    "ProgressBar",
    "PythonComponent",
    "Ramp",
    "Recorder",
    "RunInfo",
    "RunSummary",
    "SetValue",
    "SignalStatistics",
    "TerminationRequested",
    "Sink",
    "Statistics",
    "System",
    "Table",
    "TimeBase",
    "Variability",
    "Variable",
    "VariableType",
]
