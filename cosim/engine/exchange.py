"""The exchange of values between components: gather, extrapolation, input derivatives.

Every connected output owns a column of the sample buffer ``samples`` (row 0: the latest
values; rows 1..m+1: the values exchanged at the previous communication points t_k,
t_{k-1}, ...). Before a component steps, each of its inputs is computed from its source
column. A source is "advanced" when, in a sequential (Gauss-Seidel) pass, it has already
stepped to t_{k+1} when its target steps.

With extrapolation order m, an input is the polynomial through the last m+1 samples of its
source (at t_k, t_{k-1}, ... or, for an advanced source, t_{k+1}, t_k, ...). A component
that accepts input derivatives gets that polynomial's value and derivatives at t_k;
otherwise its value at the step midpoint is held during the step. Order 0 holds the latest
value (classic zero-order hold). Inputs of discrete types (integers, Booleans,
enumerations: ``VariableType.continuous`` False) are always held, whatever the order, so
that they only ever take values their source had.

STRING and BINARY connections are not in the sample buffer: ``ObjectExchange`` sets each
such input to the latest value of its source before its component steps (held).

Communication steps may vary (``advance`` takes the step as a whole number of ticks of the
time base): the sample times are kept in ticks, and the extrapolation weights for a pattern
of past step sizes are computed once and cached, so a fixed-step run uses one set.

The inputs of all components lie side by side in ``taylor`` (row 0: the values; row d: the
d-th derivatives), each component's in one column slice. ``compute_all`` fills every input
at once: with order 0 one ``take`` of the latest outputs; with order m >= 1 one gather of
the m+1 samples of every input, one product with the weights of the step pattern for all
inputs (cached per pattern) and one sum. ``set_inputs`` computes and sets one component's
inputs on their own; both give the same values bit for bit.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .component import Component
from .extrapolation import midpoint_weights, start_derivative_weights
from .system import Link

FIRST, ITERATE = 0, 1
"""Modes of a pass: the first of a step, or a repetition (every source advanced)."""


@dataclass(eq=False)
class Port:
    """The exchange buffers of one component (all ports are rebuilt on a disconnection)."""

    component: Component
    input_names: tuple[str, ...]
    input_handle: object
    sources: np.ndarray
    advanced: np.ndarray
    held: np.ndarray
    """Per input: True if it is held (a discrete type), never extrapolated."""
    input_values: np.ndarray
    output_handle: object
    output_view: np.ndarray
    taylor: np.ndarray
    """The component's slice of ``Exchange.taylor``, rows 0 .. capable (values, derivatives)."""
    gather: list[np.ndarray] = field(default_factory=list)
    """Per mode: flat indices (m+1, n_inputs) into the sample buffer."""
    plans: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    """Per step pattern (``Exchange.pattern``): weights (terms, m+1, n_inputs) per mode."""
    gathered: np.ndarray | None = None
    product: np.ndarray | None = None

    @property
    def terms(self) -> int:
        return len(self.taylor)


class Exchange:
    """The exchanged values of ``components`` along ``links``, with extrapolation of order
    ``order`` (0-2). ``rank`` gives each component's place in a sequential pass (None:
    all components step on the values of the previous communication point); the time base
    is ``tick`` s."""

    def __init__(self, components: Sequence[Component], links: Sequence[Link], order: int,
                 rank: dict[int, int] | None, tick: float) -> None:
        self._components = tuple(components)
        self._links = list(links)
        self._order_m = order
        self._rank = rank
        self._tick = tick
        outputs: list[list[str]] = [[] for _ in components]
        for link in links:
            if link.source_variable not in outputs[link.source_component]:
                outputs[link.source_component].append(link.source_variable)
        self.output_names = outputs
        """Per component, its connected outputs (their columns are consecutive)."""
        keys = [(position, name) for position, names in enumerate(outputs) for name in names]
        self._columns = {key: column for column, key in enumerate(keys)}
        self.samples = np.zeros((order + 2, len(self._columns)))
        self._flat_samples = self.samples.reshape(-1)
        self.signals = self.samples[0]
        """The latest exchanged outputs, one per connected output (a live view)."""
        self._gaps = (0,) * order
        """The ticks of the last m steps, the latest first (0 before the first step): the gaps
        between the past samples of the next step's pattern."""
        self.pattern: tuple[int, ...] = ()
        """(start-up index, step ticks, gaps between past samples) of the current step."""
        self._saved_samples = np.zeros_like(self.samples)
        self._saved_gaps = self._gaps
        self._plans: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}
        """Per step pattern: ``_plan_all``."""
        self._rules: dict[tuple, np.ndarray] = {}
        """Per (sample offsets, terms, step size): the weights of one input (``_plan_weights``;
        the walking system's 504 inputs share a handful, each a Vandermonde inverse)."""
        self.build_ports()

    @property
    def links(self) -> tuple[Link, ...]:
        return tuple(self._links)

    def column(self, component: int, output: str) -> int:
        """The column of ``signals`` of a connected output."""
        return self._columns[(component, output)]

    def disconnect(self, component: int, variable: str) -> bool:
        """Stop driving an input from its connection; False if it was not connected (the
        ports are rebuilt)."""
        before = len(self._links)
        self._links = [link for link in self._links
                       if (link.target_component, link.target_variable) != (component, variable)]
        if len(self._links) == before:
            return False
        self.build_ports()
        return True

    @property
    def history_rows(self) -> int:
        """How many sample rows below the latest a step moves down (m + 1, 0 for order 0)."""
        return self._order_m + 1 if self._order_m else 0

    def advance(self, step_index: int, ticks: int, shift: bool = True) -> None:
        """Shift the samples for a step of ``ticks`` after ``step_index`` steps (it selects
        the start-up rules of extrapolation); ``shift`` False leaves the rows to the native
        group, which moves them as it computes the step's first inputs (`pass_arrays`)."""
        m = self._order_m
        if not m:
            return
        if shift:
            samples = self.samples
            for row in range(m + 1, 0, -1):
                np.copyto(samples[row], samples[row - 1])
        self.pattern = (step_index if step_index < m else m, ticks, *self._gaps)
        self._gaps = (ticks, *self._gaps[:-1])

    def settle(self) -> None:
        """After initialisation: the past samples all equal the initial values."""
        self.samples[1:] = self.signals

    def save_history(self) -> None:
        """Remember the exchanged samples and their times (for ``restore_history``)."""
        np.copyto(self._saved_samples, self.samples)
        self._saved_gaps = self._gaps

    def restore_history(self) -> None:
        """Go back to the samples of the last ``save_history`` (after restoring states)."""
        np.copyto(self.samples, self._saved_samples)
        self._gaps = self._saved_gaps

    # -- inputs -----------------------------------------------------------------------------

    def compute_all(self, mode: int) -> None:
        """Every input (``taylor``) of a pass at once."""
        if self._order_m == 0:
            self.signals.take(self._sources, out=self.inputs, mode="clip")
            return
        self._flat_samples.take(self._gather[mode], out=self._gathered, mode="clip")
        np.multiply(self._current_plan()[mode], self._gathered, out=self._product)
        np.add.reduce(self._product, axis=1, out=self.taylor)  # as np.sum, without its wrapper

    def pass_arrays(self, mode: int) -> tuple[np.ndarray, np.ndarray | None]:
        """What `compute_all` multiplies in a pass of the current step pattern: flat indices
        (m+1, n_links) into the samples and weights (m+1, m+1, n_links); for order 0 the
        latest values' columns (1, n_links) and no weights."""
        if self._order_m == 0:
            return self._sources[np.newaxis], None
        return self._gather[mode], self._current_plan()[mode]

    def _current_plan(self) -> tuple[np.ndarray, np.ndarray]:
        plan = self._plans.get(self.pattern)
        if plan is None:
            plan = self._plans[self.pattern] = self._plan_all(self.pattern)
        return plan

    def set_inputs(self, port: Port, mode: int) -> None:
        """Compute and set one component's inputs (and derivatives)."""
        if not port.input_names:
            return
        if self._order_m == 0:
            self.hold_latest(port)
            return
        np.take(self._flat_samples, port.gather[mode], out=port.gathered)
        plan = port.plans.get(self.pattern)
        if plan is None:
            plan = port.plans[self.pattern] = self._plan_weights(port, self.pattern)
        weights = plan[mode]
        np.multiply(weights, port.gathered, out=port.product)
        np.sum(port.product, axis=1, out=port.taylor)
        rows = port.taylor
        port.component.set(port.input_handle, rows[0])
        for order in range(1, len(rows)):
            port.component.set_input_derivatives(port.input_handle, order, rows[order])

    def hold_latest(self, port: Port) -> None:
        """Set one component's inputs to the latest values of their sources."""
        if port.input_names:
            self.signals.take(port.sources, out=port.input_values, mode="clip")
            port.component.set(port.input_handle, port.input_values)

    # -- ports ------------------------------------------------------------------------------

    def build_ports(self) -> None:
        """The ports from the links; their inputs are consecutive column slices of
        ``taylor``, which ``_sources`` (order 0) or ``_gather`` (order m) fill from the
        sample buffer in one gather."""
        m, n = self._order_m, len(self._links)
        links_of = [[link for link in self._links if link.target_component == position]
                    for position in range(len(self._components))]
        self.taylor = np.zeros((m + 1, n))
        self.inputs = self.taylor[0]
        self.ports: list[Port] = []
        first = 0
        for position, links in enumerate(links_of):
            taylor = self.taylor[:, first:first + len(links)]
            self.ports.append(self._build_port(position, links, taylor))
            first += len(links)
        self._sources = np.concatenate([port.sources for port in self.ports] + [np.zeros(0, dtype=np.intp)])
        if m:
            self._gather = [np.concatenate([port.gather[mode] for port in self.ports if port.input_names]
                                           + [np.zeros((m + 1, 0), np.intp)], axis=1) for mode in (FIRST, ITERATE)]
            self._gathered = np.zeros((m + 1, n))
            self._product = np.zeros((m + 1, m + 1, n))
            self._plans.clear()

    def _build_port(self, position: int, links: list[Link], taylor: np.ndarray) -> Port:
        """``taylor``: the port's columns of ``self.taylor`` (all m+1 rows)."""
        component = self._components[position]
        input_values = taylor[0]
        capable = min(self._order_m, component.max_input_derivative_order) if links else 0
        input_names = tuple(link.target_variable for link in links)
        sources = np.array([self._columns[(link.source_component, link.source_variable)] for link in links],
                           dtype=np.intp)
        advanced = np.array([self._is_advanced(link) for link in links], dtype=bool)
        held = np.array([not component.variables[name].type.continuous for name in input_names],
                        dtype=bool)
        columns = [self._columns[(position, name)] for name in self.output_names[position]]
        first = columns[0] if columns else 0
        output_view = self.signals[first:first + len(columns)]
        port = Port(
            component=component,
            input_names=input_names,
            input_handle=component.resolve(input_names, input_values),
            sources=sources,
            advanced=advanced,
            held=held,
            input_values=input_values,
            output_handle=component.resolve(self.output_names[position], output_view),
            output_view=output_view,
            taylor=taylor[:capable + 1],
        )
        if self._order_m and links:
            self._plan_extrapolation(port)
        return port

    def _is_advanced(self, link: Link) -> bool:
        return self._rank is not None and self._rank[link.source_component] < self._rank[link.target_component]

    def _plan_extrapolation(self, port: Port) -> None:
        m, n_columns, terms = self._order_m, len(self._columns), port.terms
        samples = np.arange(m + 1)
        for mode in (FIRST, ITERATE):
            advanced = np.ones_like(port.advanced) if mode == ITERATE else port.advanced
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
        for port in self.ports:
            count = len(port.input_names)
            if count:
                for weights, rule in zip(plan, self._plan_weights(port, pattern)):
                    weights[:port.terms, :, first:first + count] = rule
            first += count
        return plan

    def _plan_weights(self, port: Port, pattern: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """Weights for a step pattern (start-up index, step ticks, gaps between past samples).

        Sample row r lies ``offsets[r]`` steps after the step start (row 1), so equal steps
        give offsets 1, 0, -1, ... as in the fixed-step rules.
        """
        m, terms = self._order_m, port.terms
        startup, ticks, gaps = pattern[0], pattern[1], pattern[2:]
        row_ticks = np.concatenate(([ticks, 0], -np.cumsum(gaps)))
        offsets_of_rows = row_ticks / ticks
        h = ticks * self._tick
        plan = []
        for mode in (FIRST, ITERATE):
            advanced = np.ones_like(port.advanced) if mode == ITERATE else port.advanced
            weights = np.zeros((terms, m + 1, len(port.sources)))
            for i, is_advanced in enumerate(advanced):
                degree = 0 if port.held[i] else min(m, startup + 1 if is_advanced else startup)
                first = 0 if is_advanced else 1
                offsets = tuple(offsets_of_rows[first:first + degree + 1].tolist())
                rule = self._rules.get((offsets, terms, h))
                if rule is None:
                    rule = self._rules[offsets, terms, h] = (start_derivative_weights(offsets, terms, h)
                                                             if terms > 1 else midpoint_weights(offsets))
                weights[:, : degree + 1, i] = rule
            plan.append(weights)
        return tuple(plan)


class ObjectExchange:
    """The STRING and BINARY connections of ``links``: before a component steps, each of
    its such inputs is set to the latest value of its source (``str`` / ``bytes``)."""

    def __init__(self, components: Sequence[Component], links: Sequence[Link]) -> None:
        self._components = tuple(components)
        self._links = list(links)
        self._build()

    def disconnect(self, component: int, variable: str) -> bool:
        """Stop driving an input from its connection; False if it was not connected."""
        before = len(self._links)
        self._links = [link for link in self._links
                       if (link.target_component, link.target_variable) != (component, variable)]
        if len(self._links) == before:
            return False
        self._build()
        return True

    def transfer(self, position: int) -> None:
        """Set the inputs of component ``position`` from their sources' current values."""
        target = self._components[position]
        for source, source_handle, target_handle in self._transfers[position]:
            target.set_objects(target_handle, source.get_objects(source_handle))

    def transfer_all(self) -> None:
        """Every input from the values its source has now (all read before any is set)."""
        values = [[source.get_objects(handle) for source, handle, _ in transfers]
                  for transfers in self._transfers]
        for target, transfers, read in zip(self._components, self._transfers, values):
            for (_, _, target_handle), value in zip(transfers, read):
                target.set_objects(target_handle, value)

    def _build(self) -> None:
        """Per target component: (source, source handle, target handle) per source."""
        self.empty = not self._links
        """True if there is no STRING / BINARY connection (left)."""
        self._transfers: list[list[tuple]] = [[] for _ in self._components]
        for position, target in enumerate(self._components):
            by_source: dict[int, list[Link]] = {}
            for link in self._links:
                if link.target_component == position:
                    by_source.setdefault(link.source_component, []).append(link)
            for source_position, links in by_source.items():
                source = self._components[source_position]
                self._transfers[position].append((
                    source, source.resolve_objects([link.source_variable for link in links]),
                    target.resolve_objects([link.target_variable for link in links])))
