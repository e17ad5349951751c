"""Stepping strategies: the runtime of a Jacobi or Gauss-Seidel algorithm on a system.

Both step every component once per pass over the values of the ``exchange``. Jacobi reads
all outputs after all components stepped; Gauss-Seidel reads each component's outputs
right after it stepped, so components later in the order see sources that are already at
t_{k+1} ("advanced").

Jacobi computes every input of a pass at once (with order 0, or with the native group: its
C code does, with the step's move of the sample history, as it starts the round).
Components that declare ``steps_natively`` (FMUs) are then set (values, derivatives),
stepped and read by one native call (``group``), shared with a worker thread (unless
``one_thread``) while the Python components step on the calling thread. Without a C
compiler, or with ``native=False``, every component is called from Python; both ways give
the same values bit for bit.

STRING and BINARY connections (``exchange.ObjectExchange``) are set before the pass
(Jacobi) or before each component (Gauss-Seidel) from their sources' current values; an FMU
with any non-real input or output connected is left out of the native group
(``group_member`` returns None) and stepped from Python.

Iterative coupling repeats a step from the components' saved states, every source now
advanced, until the exchanged outputs change by less than the tolerance. With
extrapolation order m >= 1, the first m steps have fewer than m+1 past samples; if every
component can save its state they are iterated (``STARTUP_ITERATION``) so that the start-up
does not lower the order of the scheme.
"""

from __future__ import annotations

import numpy as np

from .algorithm import CouplingStatistics, GaussSeidel, Iteration, Jacobi
from .errors import ComponentError, ConfigurationError, ConvergenceError, CosimError, TerminationRequested
from .exchange import FIRST, ITERATE, Exchange, ObjectExchange, Port
from .group import Group, Inputs, describe_inputs, library
from .initialization import Propagation
from .system import System

STARTUP_ITERATION = Iteration(tolerance=1e-13, max_iterations=30)


def coupling(system: System, algorithm: Jacobi | GaussSeidel, tick: float) -> Coupling:
    """The runtime of ``algorithm`` on ``system``; the time base is ``tick`` s."""
    if isinstance(algorithm, GaussSeidel):
        return GaussSeidelCoupling(system, algorithm, tick)
    return JacobiCoupling(system, algorithm, tick)


class Coupling:
    """Exchanges values and steps the components; subclasses define one pass (``_pass``)."""

    def __init__(self, system: System, algorithm: Jacobi | GaussSeidel, tick: float,
                 order: tuple[int, ...], sequential: bool) -> None:
        """``tick`` (s) is the time base: ``step`` advances by whole numbers of it;
        ``order``: component positions in stepping order."""
        if algorithm.extrapolation_order not in (0, 1, 2):
            raise ConfigurationError(
                f"extrapolation order must be 0, 1 or 2, not {algorithm.extrapolation_order}"
            )
        self._tick = tick
        self._h = tick
        self._iteration = algorithm.iteration
        self._startup_steps = 0
        self._live = False
        self.statistics = CouplingStatistics()
        self._components = system.components
        self._order = order
        if self._iteration is not None:
            for component in self._components:
                if not component.can_save_state:
                    raise ConfigurationError(
                        f"iterative coupling needs state saving, which component "
                        f"'{component.name}' cannot do"
                    )
        rank = {position: r for r, position in enumerate(order)} if sequential else None
        self.exchange = Exchange(self._components, system.links, algorithm.extrapolation_order, rank, tick)
        self.objects = ObjectExchange(self._components, system.object_links)
        self._graph_order = tuple(system.position(name) for name in system.dependency_order())
        self._previous = np.zeros(len(self.exchange.signals))
        self._residual = np.zeros(len(self.exchange.signals))
        self._states: list[object] = [None] * len(self._components)
        if self._iteration is None and all(c.can_save_state for c in self._components):
            self._startup_steps = algorithm.extrapolation_order
        self._ports_changed()

    @property
    def signals(self) -> np.ndarray:
        """The latest exchanged outputs, one per connected output (a live view)."""
        return self.exchange.signals

    @property
    def native(self) -> bool:
        """True while FMUs are stepped by the native group (between ``initialize`` and ``close``)."""
        return False

    @property
    def order(self) -> tuple[str, ...]:
        """Names of the components in stepping order."""
        return tuple(self._components[p].name for p in self._order)

    def disconnect(self, component: int, variable: str) -> bool:
        """Stop driving an input from its connection; False if it was not connected."""
        if self.objects.disconnect(component, variable):
            return True
        if not self.exchange.disconnect(component, variable):
            return False
        self._ports_changed()
        return True

    def initialize(self) -> None:
        """Propagate outputs to inputs in the order of the connection graph, iterating the
        algebraic loops (``initialization.Propagation``).

        The components are set up by now: their methods called on every step (and the
        native group) are bound here.
        """
        self._live = True
        self._ports_changed()
        exchange = self.exchange
        loops = Propagation(self._components, exchange.links, exchange.output_names, exchange.column,
                            exchange.signals).run()
        stats = self.statistics
        stats.algebraic_loops = loops
        stats.initialization_passes = 1 + sum(loop.iterations for loop in loops)
        stats.initialization_settled = all(loop.converged for loop in loops)
        for position in self._graph_order:
            self.objects.transfer(position)
        exchange.settle()

    def close(self) -> None:
        """Release what ``initialize`` bound (before the components terminate)."""
        self._live = False
        self._ports_changed()

    def save_history(self) -> None:
        self.exchange.save_history()

    def restore_history(self) -> None:
        self.exchange.restore_history()

    def step(self, step_index: int, time: float, ticks: int = 1) -> None:
        """Advance every component from ``time`` by ``ticks`` time-base steps (s).

        ``step_index`` counts the communication steps taken before this one (it selects the
        start-up rules of extrapolation).
        """
        self._h = ticks * self._tick
        self.exchange.advance(step_index, ticks, shift=not self.native)
        iteration = self._iteration
        if iteration is None:
            if step_index >= self._startup_steps:
                self._guarded_pass(time, FIRST)
                return
            iteration = STARTUP_ITERATION
        self._iterate(iteration, time)

    def _iterate(self, iteration: Iteration, time: float) -> None:
        """Repeat the step from saved states until the exchanged outputs settle."""
        signals = self.exchange.signals
        self._save_states()
        self._guarded_pass(time, FIRST)
        residual = np.inf
        for _ in range(iteration.max_iterations):
            np.copyto(self._previous, signals)
            self._restore_states()
            self._guarded_pass(time, ITERATE)
            self.statistics.iterations += 1
            residual = self._relative_change()
            if residual <= iteration.tolerance:
                return
        self.statistics.unconverged_steps += 1
        self.statistics.largest_unconverged_residual = max(
            self.statistics.largest_unconverged_residual, residual
        )
        if iteration.raise_on_failure:
            raise ConvergenceError(
                f"iterative coupling did not converge at t={time:.9g} s after "
                f"{iteration.max_iterations} iterations (relative change {residual:.3g}, "
                f"tolerance {iteration.tolerance:.3g})"
            )

    def _guarded_pass(self, time: float, mode: int) -> None:
        """``_pass``, with any failure turned into a ComponentError at ``time``."""
        self._stepping = None
        try:
            self._pass(time, mode)
        except ComponentError as error:
            if error.time is not None:
                raise
            raise error.at_time(time) from error
        except (CosimError, TerminationRequested):
            raise
        except Exception as error:
            name = self._stepping.name if self._stepping is not None else "?"
            raise ComponentError(name, "do_step", f"{type(error).__name__}: {error}", time) from error

    def _pass(self, time: float, mode: int) -> None:
        """Step every component once (sets ``self._stepping`` to the one being called)."""
        raise NotImplementedError

    def _ports_changed(self) -> None:
        """The exchange's ports were (re)built, or the components set up or closed."""
        self._ordered_ports = [self.exchange.ports[p] for p in self._order]

    def _relative_change(self) -> float:
        signals = self.exchange.signals
        if not signals.size:
            return 0.0
        residual = self._residual
        np.subtract(signals, self._previous, out=residual)
        np.abs(residual, out=residual)
        np.divide(residual, np.abs(signals) + 1.0, out=residual)
        return float(residual.max())

    def _save_states(self) -> None:
        for position, component in enumerate(self._components):
            self._states[position] = component.get_state(self._states[position])

    def _restore_states(self) -> None:
        for position, component in enumerate(self._components):
            component.set_state(self._states[position])


class GaussSeidelCoupling(Coupling):
    """Components step one after another, each on the newest outputs of those before it."""

    def __init__(self, system: System, algorithm: GaussSeidel, tick: float) -> None:
        names = algorithm.order if algorithm.order is not None else system.dependency_order()
        if sorted(names) != sorted(c.name for c in system.components):
            raise ConfigurationError(
                f"Gauss-Seidel order {list(names)} must name every component exactly once"
            )
        super().__init__(system, algorithm, tick, tuple(system.position(name) for name in names), True)

    def _pass(self, time: float, mode: int) -> None:
        h, exchange, objects = self._h, self.exchange, self.objects
        for position, port in zip(self._order, self._ordered_ports):
            self._stepping = component = port.component
            if not objects.empty:
                objects.transfer(position)
            exchange.set_inputs(port, mode)
            component.do_step(time, h)
            component.get(port.output_handle, port.output_view)


class JacobiCoupling(Coupling):
    """All components step on the outputs of the previous communication point."""

    def __init__(self, system: System, algorithm: Jacobi, tick: float) -> None:
        self._library = library() if algorithm.native else None
        self._one_thread = algorithm.one_thread
        self._group: Group | None = None
        """The FMUs' native group while the components are set up (``initialize`` .. ``close``)."""
        self._all_at_once = algorithm.extrapolation_order == 0 or self._library is not None
        """Every input of a pass is computed at once (order 0, or native)."""
        super().__init__(system, algorithm, tick, tuple(range(len(system.components))), False)

    @property
    def native(self) -> bool:
        return self._group is not None

    def _pass(self, time: float, mode: int) -> None:
        h, exchange = self._h, self.exchange
        if not self.objects.empty:
            self.objects.transfer_all()
        if not self._all_at_once:
            for port in self._ordered_ports:
                self._stepping = component = port.component
                exchange.set_inputs(port, mode)
                component.do_step(time, h)
            self._read()
            return
        group = self._group
        if group is None:
            exchange.compute_all(mode)
        else:
            inputs = self._inputs.get((exchange.pattern, mode))
            if inputs is None:
                inputs = self._inputs[(exchange.pattern, mode)] = self._native_inputs(mode)
            group.start(time, h, inputs)
        try:
            for component, set_inputs, handle, values, derivatives, do_step in self._steps:
                self._stepping = component
                if handle is not None:
                    set_inputs(handle, values)
                    for order, rates in derivatives:
                        component.set_input_derivatives(handle, order, rates)
                do_step(time, h)
            self._read()
        finally:
            failure = group.finish() if group is not None else None
        if failure is not None:
            raise failure

    def _native_inputs(self, mode: int) -> Inputs:
        """The native group's description of ``compute_all`` for a pass of the current step
        pattern; the first pass of a step moves the sample history down first."""
        exchange = self.exchange
        gather, weights = exchange.pass_arrays(mode)
        return describe_inputs(exchange.samples, exchange.history_rows if mode == FIRST else 0, gather,
                               weights, exchange.taylor)

    def _read(self) -> None:
        for component, get, handle, view in self._reads:
            self._stepping = component
            get(handle, view)

    def _ports_changed(self) -> None:
        """Per component in stepping order: what a pass calls; while the components are set
        up, those that step natively go into the native group."""
        super()._ports_changed()
        self._inputs: dict[tuple, Inputs] = {}
        """Per (step pattern, mode): ``_native_inputs``."""
        if self._group is not None:
            self._group.close()
            self._group = None
        ports: list[Port] = self._ordered_ports
        if self._library is not None and self._live:
            members, grouped = [], []
            for port in ports:
                member = port.component.group_member(
                    port.input_handle if port.input_names else None, port.output_handle,
                    port.taylor[1:]) if port.component.steps_natively else None
                if member is not None:
                    members.append(member)
                    grouped.append(port)
            if grouped:
                self._group = Group(self._library, [port.component for port in grouped],
                                    members, not self._one_thread)
                ports = [port for port in ports if port not in grouped]
        self._steps = tuple(
            (port.component, port.component.set,
             port.input_handle if port.input_names else None, port.input_values,
             tuple(enumerate(port.taylor[1:], 1)), port.component.do_step)
            for port in ports
        )
        self._reads = tuple(
            (port.component, port.component.get, port.output_handle, port.output_view)
            for port in ports
        )
