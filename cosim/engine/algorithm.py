"""Coupling algorithms: Jacobi and Gauss-Seidel, with input extrapolation and iteration.

Both algorithms share one exchange machinery: every connected output owns a column of the
sample buffer ``samples`` (row 0: the latest values; rows 1..m+1: the values exchanged at
the previous communication points t_k, t_{k-1}, ...). Before a component steps, each of its
inputs is computed from its source column. Jacobi reads all outputs after all components
stepped; Gauss-Seidel reads each component's outputs right after it stepped, so components
later in the order see sources that are already at t_{k+1} ("advanced").

With extrapolation order m, an input is the polynomial through the last m+1 samples of its
source (at t_k, t_{k-1}, ... or, for an advanced source, t_{k+1}, t_k, ...). A component
that accepts input derivatives gets that polynomial's value and derivatives at t_k;
otherwise its value at the step midpoint is held during the step. Order 0 holds the latest
value (classic zero-order hold).

Communication steps may vary (``Coupling.step`` takes the step as a whole number of ticks
of the time base): the sample times are kept in ticks, and the extrapolation weights for a
pattern of past step sizes are computed once and cached, so a fixed-step run uses one set.

Iterative coupling repeats a step from the components' saved states, every source now
advanced, until the exchanged outputs change by less than the tolerance. With
extrapolation order m >= 1, the first m steps have fewer than m+1 past samples; if every
component can save its state they are iterated (``STARTUP_ITERATION``) so that the start-up
does not lower the order of the scheme.

The inputs of all components lie side by side in ``_taylor`` (row 0: the values,
``_inputs``; row d: the d-th derivatives), each component's in one column slice. Jacobi
computes every input of a pass at once: with order 0 one ``take`` of the latest outputs;
with order m >= 1 (``native``) one gather of the m+1 samples of every input, one product
with the weights of the step pattern for all inputs (``_plan_all``, cached per pattern, from
each component's ``_plan_weights``) and one sum. By default (``Jacobi(native=True)``) the components that offer ``group_member``
(FMUs) are then set (values, derivatives), stepped and read by one native call (``group``),
shared with a worker thread (``parallel``) while the Python components step on the calling
thread. Without a C compiler, or with ``native=False``, every component is called from
Python, and with order m >= 1 each component's inputs are computed on their own
(``_set_inputs``, as Gauss-Seidel always does); both ways give the same values bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .component import Component
from .errors import ComponentError, ConfigurationError, ConvergenceError, CosimError
from .extrapolation import midpoint_weights, start_derivative_weights
from .group import Group, library
from .initialization import AlgebraicLoop, Propagation
from .system import Link, System


@dataclass(frozen=True)
class Iteration:
    """Strong coupling: repeat each step until max |Δy| / (1 + |y|) <= tolerance."""

    tolerance: float = 1e-10
    max_iterations: int = 50
    raise_on_failure: bool = False
    """Raise ConvergenceError when a step does not converge (otherwise count it)."""


@dataclass(frozen=True)
class Jacobi:
    """All components step in parallel on the outputs of the previous communication point."""

    extrapolation_order: int = 0
    iteration: Iteration | None = None
    native: bool = True
    """Step the FMUs by one native call per pass (if a C compiler is found)."""
    parallel: bool = True
    """With ``native``: a worker thread shares the FMUs while Python components step."""


@dataclass(frozen=True)
class GaussSeidel:
    """Components step one after another, each on the newest outputs of those before it.

    ``order`` lists component names; None takes the dependency order of the connections.
    """

    order: tuple[str, ...] | None = None
    extrapolation_order: int = 0
    iteration: Iteration | None = None


@dataclass(frozen=True)
class Adaptive:
    """Error-controlled communication steps by step doubling, around a ``base`` algorithm.

    From the saved states of every component, one step of H is taken, the states are
    restored and two steps of H/2 are taken. The error estimate is the largest difference
    of the exchanged (connected) outputs, and of the ``watch`` outputs, between the two, each scaled by
    ``tolerance + relative_tolerance * |y|`` and, with ``per_unit_step``, by
    ``run length / H``. At most 1 the two half steps are kept (the step is accepted);
    otherwise components and exchange history are restored and H shrinks. The next H is
    ``H * safety * error**(-1/q)``, rounded down to a power of two and at most doubling,
    with q = p (``per_unit_step``) or p + 1 and p the order of the scheme (``order``;
    None: extrapolation order + 1).

    With ``per_unit_step`` the per-step estimates add up to at most the tolerance over the
    run, so the global error on the exchanged outputs stays near the tolerance; without
    it each step's estimate is bounded by the tolerance (fewer steps; the global error can
    reach the number of steps times the tolerance).

    With this algorithm the execution's ``step_size`` is the time base: every communication
    step is a power-of-two multiple of it, H ranges from 2 to ``max_step`` in those units,
    and steps are clipped to land on event times and on the stop time.
    """

    base: Jacobi | GaussSeidel = Jacobi()
    tolerance: float = 1e-6
    """Absolute tolerance on the exchanged outputs (their units)."""
    relative_tolerance: float = 0.0
    max_step: float | None = None
    """Largest H (s); None: the run length."""
    initial_step: float | None = None
    """First H tried (s); None: ``max_step``."""
    safety: float = 0.9
    order: int | None = None
    per_unit_step: bool = True
    watch: tuple[str, ...] = ()
    """Further outputs ("component.variable") in the estimate, e.g. the end of a chain,
    which no connection exchanges."""


Algorithm = Jacobi | GaussSeidel | Adaptive

STARTUP_ITERATION = Iteration(tolerance=1e-13, max_iterations=30)


@dataclass
class CouplingStatistics:
    """What the coupling did during a run."""

    iterations: int = 0
    unconverged_steps: int = 0
    largest_unconverged_residual: float = 0.0
    initialization_passes: int = 0
    """1 for the pass in graph order, plus the iterations of the algebraic loops."""
    initialization_settled: bool = False
    """True if every algebraic loop met at initialisation converged (or there was none)."""
    algebraic_loops: tuple[AlgebraicLoop, ...] = ()


_FIRST, _ITERATE = 0, 1


@dataclass(eq=False)
class _Port:
    """The exchange buffers of one component (all ports are rebuilt on a disconnection)."""

    component: Component
    input_names: tuple[str, ...]
    input_handle: object
    sources: np.ndarray
    advanced: np.ndarray
    input_values: np.ndarray
    output_handle: object
    output_view: np.ndarray
    taylor: np.ndarray
    """The component's slice of ``Coupling._taylor``, rows 0 .. capable (values, derivatives)."""
    gather: list[np.ndarray] = field(default_factory=list)
    """Per mode: flat indices (m+1, n_inputs) into the sample buffer."""
    plans: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Per step pattern (``Coupling._pattern``): weights (terms, m+1, n_inputs) per mode."""
    gathered: np.ndarray | None = None
    product: np.ndarray | None = None

    @property
    def terms(self) -> int:
        return len(self.taylor)


class Coupling:
    """Runtime of an algorithm on a system: exchanges values and steps the components."""

    def __init__(self, system: System, algorithm: Jacobi | GaussSeidel, step_size: float) -> None:
        """``step_size`` (s) is the time base: ``step`` advances by whole numbers of it."""
        if algorithm.extrapolation_order not in (0, 1, 2):
            raise ConfigurationError(
                f"extrapolation order must be 0, 1 or 2, not {algorithm.extrapolation_order}"
            )
        self._step_size = step_size
        self._h = step_size
        self._order_m = algorithm.extrapolation_order
        self._live = False
        self._sequential = isinstance(algorithm, GaussSeidel)
        self._iteration = algorithm.iteration
        self._startup_steps = 0
        self.statistics = CouplingStatistics()
        components = system.components
        self._order = self._stepping_order(system, algorithm)
        rank = {position: r for r, position in enumerate(self._order)}
        if self._iteration is not None:
            for component in components:
                if not component.can_save_state:
                    raise ConfigurationError(
                        f"iterative coupling needs state saving, which component "
                        f"'{component.name}' cannot do"
                    )

        outputs: list[list[str]] = [[] for _ in components]
        for link in system.links:
            if link.source_variable not in outputs[link.source_component]:
                outputs[link.source_component].append(link.source_variable)
        keys = [(position, name) for position, names in enumerate(outputs) for name in names]
        self._columns = {key: column for column, key in enumerate(keys)}
        self._samples = np.zeros((self._order_m + 2, len(self._columns)))
        self._flat_samples = self._samples.reshape(-1)
        self._signals = self._samples[0]
        self._previous = np.zeros(len(self._columns))
        self._residual = np.zeros(len(self._columns))
        self._ticks = [0] * (self._order_m + 2)
        """Time of each sample row in ticks of the time base (row 0: the step's end)."""
        self._pattern: tuple[int, ...] = ()
        self._saved_samples = np.zeros_like(self._samples)
        self._saved_ticks = [0] * (self._order_m + 2)

        self._components = components
        self._links = list(system.links)
        self._rank = rank
        self._output_names = outputs
        native = not self._sequential and algorithm.native
        self._library = library() if native else None
        self._parallel = native and algorithm.parallel
        self._all_at_once = not self._sequential and (
            self._order_m == 0 or self._library is not None)
        """Jacobi (order 0, or native): every input of a pass is computed at once."""
        self._plans: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        """Per step pattern: ``_plan_all`` (with ``_all_at_once`` and order m >= 1)."""
        self._group: Group | None = None
        """The FMUs' native group while the components are set up (``initialize`` .. ``close``)."""
        self._build_ports()
        self._bind_calls()
        self._states: list[object] = [None] * len(components)
        if self._iteration is None and all(c.can_save_state for c in components):
            self._startup_steps = self._order_m

    @property
    def signals(self) -> np.ndarray:
        """The latest exchanged outputs, one per connected output (a live view)."""
        return self._signals

    @property
    def native(self) -> bool:
        """True while FMUs are stepped by the native group (between ``initialize`` and ``close``)."""
        return self._group is not None

    @property
    def order(self) -> tuple[str, ...]:
        """Names of the components in stepping order."""
        return tuple(self._ports[p].component.name for p in self._order)

    def disconnect(self, component: int, variable: str) -> bool:
        """Stop driving an input from its connection; False if it was not connected."""
        before = len(self._links)
        self._links = [
            link for link in self._links
            if (link.target_component, link.target_variable) != (component, variable)
        ]
        if len(self._links) == before:
            return False
        self._build_ports()
        self._bind_calls()
        return True

    def initialize(self) -> None:
        """Propagate outputs to inputs in the order of the connection graph, iterating the
        algebraic loops (``initialization.Propagation``).

        The components are set up by now: their methods called on every step (and the
        native group) are bound here.
        """
        self._live = True
        self._bind_calls()
        loops = Propagation(self._components, self._links, self._output_names,
                            lambda p, name: self._columns[(p, name)], self._signals).run()
        stats = self.statistics
        stats.algebraic_loops = loops
        stats.initialization_passes = 1 + sum(loop.iterations for loop in loops)
        stats.initialization_settled = all(loop.converged for loop in loops)
        self._samples[1:] = self._signals

    def close(self) -> None:
        """Release the native group (before the components terminate)."""
        self._live = False
        self._bind_calls()

    def save_history(self) -> None:
        """Remember the exchanged samples and their times (for ``restore_history``)."""
        np.copyto(self._saved_samples, self._samples)
        self._saved_ticks[:] = self._ticks

    def restore_history(self) -> None:
        """Go back to the samples of the last ``save_history`` (after restoring states)."""
        np.copyto(self._samples, self._saved_samples)
        self._ticks[:] = self._saved_ticks

    def step(self, step_index: int, time: float, ticks: int = 1) -> None:
        """Advance every component from ``time`` by ``ticks`` time-base steps (s).

        ``step_index`` counts the communication steps taken before this one (it selects the
        start-up rules of extrapolation).
        """
        self._h = ticks * self._step_size
        m = self._order_m
        if m:
            samples = self._samples
            for row in range(m + 1, 0, -1):
                np.copyto(samples[row], samples[row - 1])
            t = self._ticks
            for row in range(m + 1, 0, -1):
                t[row] = t[row - 1]
            t[0] = t[1] + ticks
            startup = step_index if step_index < m else m
            if m == 1:
                self._pattern = (startup, ticks, t[1] - t[2])
            else:
                self._pattern = (startup, ticks, t[1] - t[2], t[2] - t[3])
        iteration = self._iteration
        if iteration is None:
            if step_index >= self._startup_steps:
                self._pass(step_index, time, _FIRST)
                return
            iteration = STARTUP_ITERATION
        self._save_states()
        self._pass(step_index, time, _FIRST)
        residual = np.inf
        for _ in range(iteration.max_iterations):
            np.copyto(self._previous, self._signals)
            self._restore_states()
            self._pass(step_index, time, _ITERATE)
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

    def _pass(self, step_index: int, time: float, mode: int) -> None:
        h = self._h
        component = None
        try:
            if self._all_at_once:
                self._compute_inputs(mode)
                group = self._group
                if group is not None:
                    group.start(time, h)
                try:
                    for component, set_inputs, handle, values, derivatives, do_step in self._steps:
                        if handle is not None:
                            set_inputs(handle, values)
                            for order, rates in derivatives:
                                component.set_input_derivatives(handle, order, rates)
                        do_step(time, h)
                    for component, get, handle, view in self._reads:
                        get(handle, view)
                finally:
                    failure = group.finish() if group is not None else None
                if failure is not None:
                    raise failure
            else:
                for port in self._ordered_ports:
                    component = port.component
                    self._set_inputs(port, step_index, mode)
                    component.do_step(time, h)
                    if self._sequential:
                        component.get(port.output_handle, port.output_view)
                if not self._sequential:
                    for component, get, handle, view in self._reads:
                        get(handle, view)
        except ComponentError as error:
            if error.time is not None:
                raise
            raise error.at_time(time) from error
        except CosimError:
            raise
        except Exception as error:
            raise ComponentError(
                component.name, "do_step", f"{type(error).__name__}: {error}", time
            ) from error

    def _compute_inputs(self, mode: int) -> None:
        """Every input (``_taylor``) of a pass at once (``_all_at_once``)."""
        if self._order_m == 0:
            self._signals.take(self._sources, out=self._inputs, mode="clip")
            return
        plan = self._plans.get(self._pattern)
        if plan is None:
            plan = self._plans[self._pattern] = self._plan_all(self._pattern)
        self._flat_samples.take(self._gather[mode], out=self._gathered, mode="clip")
        np.multiply(plan[mode], self._gathered, out=self._product)
        np.add.reduce(self._product, axis=1, out=self._taylor)  # as np.sum, without its wrapper

    def _set_inputs(self, port: _Port, step_index: int, mode: int) -> None:
        if not port.input_names:
            return
        if self._order_m == 0:
            self._hold_latest(port)
            return
        np.take(self._flat_samples, port.gather[mode], out=port.gathered)
        plan = port.plans.get(self._pattern)
        if plan is None:
            plan = port.plans[self._pattern] = self._plan_weights(port, self._pattern)
        weights = plan[mode]
        np.multiply(weights, port.gathered, out=port.product)
        np.sum(port.product, axis=1, out=port.taylor)
        rows = port.taylor
        port.component.set(port.input_handle, rows[0])
        for order in range(1, len(rows)):
            port.component.set_input_derivatives(port.input_handle, order, rows[order])

    def _hold_latest(self, port: _Port) -> None:
        if port.input_names:
            self._signals.take(port.sources, out=port.input_values, mode="clip")
            port.component.set(port.input_handle, port.input_values)

    def _relative_change(self) -> float:
        if not self._signals.size:
            return 0.0
        residual = self._residual
        np.subtract(self._signals, self._previous, out=residual)
        np.abs(residual, out=residual)
        np.divide(residual, np.abs(self._signals) + 1.0, out=residual)
        return float(residual.max())

    def _save_states(self) -> None:
        for position, port in enumerate(self._ports):
            self._states[position] = port.component.get_state(self._states[position])

    def _restore_states(self) -> None:
        for position, port in enumerate(self._ports):
            port.component.set_state(self._states[position])

    @staticmethod
    def _stepping_order(system: System, algorithm: Algorithm) -> tuple[int, ...]:
        if isinstance(algorithm, Jacobi):
            return tuple(range(len(system.components)))
        names = algorithm.order if algorithm.order is not None else system.dependency_order()
        if sorted(names) != sorted(c.name for c in system.components):
            raise ConfigurationError(
                f"Gauss-Seidel order {list(names)} must name every component exactly once"
            )
        return tuple(system.position(name) for name in names)

    def _build_ports(self) -> None:
        """The ports from ``self._links``; their inputs are consecutive column slices of
        ``self._taylor``, which ``self._sources`` (order 0) or ``self._gather`` (order m)
        fill from the sample buffer in one gather."""
        m, n = self._order_m, len(self._links)
        links_of = [[link for link in self._links if link.target_component == position]
                    for position in range(len(self._components))]
        self._taylor = np.zeros((m + 1, n))
        self._inputs = self._taylor[0]
        self._ports: list[_Port] = []
        first = 0
        for position, links in enumerate(links_of):
            taylor = self._taylor[:, first:first + len(links)]
            self._ports.append(self._build_port(position, links, taylor))
            first += len(links)
        self._sources = np.concatenate(
            [port.sources for port in self._ports] + [np.zeros(0, dtype=np.intp)]
        )
        self._ordered_ports = [self._ports[p] for p in self._order]
        if m:
            self._gather = [np.concatenate([port.gather[mode] for port in self._ports
                                            if port.input_names] + [np.zeros((m + 1, 0), np.intp)],
                                           axis=1) for mode in (_FIRST, _ITERATE)]
            self._gathered = np.zeros((m + 1, n))
            self._product = np.zeros((m + 1, m + 1, n))
            self._plans.clear()

    def _bind_calls(self) -> None:
        """Per component in stepping order: what a Jacobi pass calls (see ``_pass``); while
        the components are set up, those with ``group_member`` go into the native group."""
        if self._group is not None:
            self._group.close()
            self._group = None
        ports = self._ordered_ports
        if self._library is not None and self._live:
            grouped = [port for port in ports if hasattr(port.component, "group_member")]
            if grouped:
                members = [port.component.group_member(
                    port.input_handle if port.input_names else None, port.output_handle,
                    port.taylor[1:]) for port in grouped]
                self._group = Group(self._library, [port.component for port in grouped],
                                    members, self._parallel)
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

    def _build_port(self, position: int, links: list[Link], taylor: np.ndarray) -> _Port:
        """``taylor``: the port's columns of ``self._taylor`` (all m+1 rows)."""
        component = self._components[position]
        input_values = taylor[0]
        capable = min(self._order_m, component.max_input_derivative_order) if links else 0
        input_names = tuple(link.target_variable for link in links)
        sources = np.array(
            [self._columns[(link.source_component, link.source_variable)] for link in links],
            dtype=np.intp,
        )
        advanced = np.array(
            [self._is_advanced(link) for link in links], dtype=bool
        )
        columns = [self._columns[(position, name)] for name in self._output_names[position]]
        first = columns[0] if columns else 0
        output_view = self._signals[first:first + len(columns)]
        port = _Port(
            component=component,
            input_names=input_names,
            input_handle=component.resolve(input_names, input_values),
            sources=sources,
            advanced=advanced,
            input_values=input_values,
            output_handle=component.resolve(self._output_names[position], output_view),
            output_view=output_view,
            taylor=taylor[:capable + 1],
        )
        if self._order_m and links:
            self._plan_extrapolation(port)
        return port

    def _is_advanced(self, link: Link) -> bool:
        return self._sequential and self._rank[link.source_component] < self._rank[link.target_component]

    def _plan_extrapolation(self, port: _Port) -> None:
        m, n_columns, terms = self._order_m, len(self._columns), port.terms
        samples = np.arange(m + 1)
        for mode in (_FIRST, _ITERATE):
            advanced = np.ones_like(port.advanced) if mode == _ITERATE else port.advanced
            first_row = np.where(advanced, 0, 1)
            port.gather.append((first_row[np.newaxis, :] + samples[:, np.newaxis]) * n_columns
                               + port.sources[np.newaxis, :])
        port.gathered = np.zeros((m + 1, len(port.sources)))
        port.product = np.zeros((terms, m + 1, len(port.sources)))

    def _plan_all(self, pattern: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """Per mode: the weights (m+1, m+1, n_links) of every input (``_plan_weights`` of
        each port in its columns; zero in the rows beyond a port's terms)."""
        m, n = self._order_m, len(self._links)
        plan = (np.zeros((m + 1, m + 1, n)), np.zeros((m + 1, m + 1, n)))
        first = 0
        for port in self._ports:
            count = len(port.input_names)
            if count:
                for weights, rule in zip(plan, self._plan_weights(port, pattern)):
                    weights[:port.terms, :, first:first + count] = rule
            first += count
        return plan

    def _plan_weights(self, port: _Port, pattern: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """Weights for a step pattern (start-up index, step ticks, gaps between past samples).

        Sample row r lies ``offsets[r]`` steps after the step start (row 1), so equal steps
        give offsets 1, 0, -1, ... as in the fixed-step rules.
        """
        m, terms = self._order_m, port.terms
        startup, ticks, gaps = pattern[0], pattern[1], pattern[2:]
        row_ticks = np.concatenate(([ticks, 0], -np.cumsum(gaps)))
        offsets_of_rows = row_ticks / ticks
        h = ticks * self._step_size
        plan = []
        for mode in (_FIRST, _ITERATE):
            advanced = np.ones_like(port.advanced) if mode == _ITERATE else port.advanced
            weights = np.zeros((terms, m + 1, len(port.sources)))
            for i, is_advanced in enumerate(advanced):
                degree = min(m, startup + 1 if is_advanced else startup)
                first = 0 if is_advanced else 1
                offsets = offsets_of_rows[first:first + degree + 1]
                rule = (start_derivative_weights(offsets, terms, h) if terms > 1
                        else midpoint_weights(offsets))
                weights[:, : degree + 1, i] = rule
            plan.append(weights)
        return tuple(plan)
