"""Components and the connections between them, checked once when the system is built."""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass

from .component import Component
from .errors import ConfigurationError, ConnectionCheckError
from .variables import Causality, Variable


@dataclass(frozen=True)
class VariableRef:
    """A variable addressed as ``"component.variable"`` (the variable name may contain dots)."""

    component: str
    variable: str

    @classmethod
    def parse(cls, text: str) -> VariableRef:
        component, dot, variable = text.partition(".")
        if not dot or not component or not variable:
            raise ConfigurationError(f"'{text}' is not of the form 'component.variable'")
        return cls(component, variable)

    def __str__(self) -> str:
        return f"{self.component}.{self.variable}"


@dataclass(frozen=True)
class Connection:
    """Output ``source`` drives input ``target``, both written ``"component.variable"``."""

    source: str
    target: str


@dataclass(frozen=True)
class Link:
    """A checked connection: positions of the components and names of the variables."""

    source_component: int
    source_variable: str
    target_component: int
    target_variable: str


class System:
    """A set of uniquely named components and checked output-to-input connections."""

    def __init__(self, components: Sequence[Component], connections: Sequence[Connection]) -> None:
        self.components: tuple[Component, ...] = tuple(components)
        self._positions: dict[str, int] = {}
        for position, component in enumerate(self.components):
            if component.name in self._positions:
                raise ConfigurationError(f"two components are named '{component.name}'")
            self._positions[component.name] = position
        checked = [self._check(c) for c in connections]
        numeric = [self._numeric(link) for link in checked]
        self.links: tuple[Link, ...] = tuple(l for l, n in zip(checked, numeric) if n)
        """The connections of numeric variables (exchanged as float64 values)."""
        self.object_links: tuple[Link, ...] = tuple(l for l, n in zip(checked, numeric) if not n)
        """The connections of STRING and BINARY variables (exchanged as Python objects)."""
        driven: dict[tuple[int, str], Connection] = {}
        for link, connection in zip(checked, connections):
            key = (link.target_component, link.target_variable)
            if key in driven:
                raise ConnectionCheckError(
                    f"input '{connection.target}' is driven twice: by "
                    f"'{driven[key].source}' and by '{connection.source}'"
                )
            driven[key] = connection

    def position(self, component: str) -> int:
        """Index of the component named ``component``."""
        try:
            return self._positions[component]
        except KeyError:
            raise ConfigurationError(
                f"unknown component '{component}' (known: {', '.join(self._positions)})"
            ) from None

    def variable(self, reference: str) -> tuple[Component, Variable]:
        """The component and variable addressed by ``"component.variable"``."""
        ref = VariableRef.parse(reference)
        component = self.components[self.position(ref.component)]
        try:
            return component, component.variables[ref.variable]
        except KeyError:
            raise ConfigurationError(
                f"component '{ref.component}' has no variable '{ref.variable}'"
            ) from None

    def unconnected_inputs(self) -> list[str]:
        """Inputs no connection drives, as ``"component.variable"``, in declaration order."""
        driven = {(link.target_component, link.target_variable)
                  for link in self.links + self.object_links}
        return [
            f"{component.name}.{variable.name}"
            for position, component in enumerate(self.components)
            for variable in component.variables.values()
            if variable.causality is Causality.INPUT and (position, variable.name) not in driven
        ]

    def dependency_order(self) -> tuple[str, ...]:
        """Component names so that sources come before the components they drive.

        Topological sort (ties broken by declaration order); inside a cycle the
        earliest-declared remaining component goes first, so the order is deterministic.
        """
        count = len(self.components)
        successors: list[set[int]] = [set() for _ in range(count)]
        for link in self.links + self.object_links:
            if link.source_component != link.target_component:
                successors[link.source_component].add(link.target_component)
        pending = [0] * count
        for targets in successors:
            for target in targets:
                pending[target] += 1
        ready = [p for p in range(count) if pending[p] == 0]
        heapq.heapify(ready)
        remaining = set(range(count))
        order: list[int] = []
        while remaining:
            position = heapq.heappop(ready) if ready else min(remaining)
            if position not in remaining:
                continue
            remaining.discard(position)
            order.append(position)
            for target in successors[position]:
                pending[target] -= 1
                if pending[target] == 0 and target in remaining:
                    heapq.heappush(ready, target)
        return tuple(self.components[p].name for p in order)

    def _check(self, connection: Connection) -> Link:
        label = f"connection '{connection.source}' -> '{connection.target}'"
        source, source_var = self._endpoint(label, connection.source, Causality.OUTPUT)
        target, target_var = self._endpoint(label, connection.target, Causality.INPUT)
        if source_var.type is not target_var.type:
            raise ConnectionCheckError(
                f"{label}: type {source_var.type.value} of '{connection.source}' differs "
                f"from type {target_var.type.value} of '{connection.target}'"
            )
        if target_var.element_of is not None:
            raise ConnectionCheckError(
                f"{label}: '{connection.target}' is an element of array '{target_var.element_of}'; "
                "array elements can be recorded or connected from, not set"
            )
        if source_var.unit and target_var.unit and source_var.unit != target_var.unit:
            raise ConnectionCheckError(
                f"{label}: unit '{source_var.unit}' of '{connection.source}' differs "
                f"from unit '{target_var.unit}' of '{connection.target}'"
            )
        return Link(source, source_var.name, target, target_var.name)

    def _numeric(self, link: Link) -> bool:
        return self.components[link.source_component].variables[link.source_variable].type.numeric

    def _endpoint(self, label: str, text: str, causality: Causality) -> tuple[int, Variable]:
        try:
            ref = VariableRef.parse(text)
        except ConfigurationError as error:
            raise ConnectionCheckError(f"{label}: {error}") from None
        if ref.component not in self._positions:
            raise ConnectionCheckError(
                f"{label}: unknown component '{ref.component}' "
                f"(known: {', '.join(self._positions)})"
            )
        position = self._positions[ref.component]
        variables = self.components[position].variables
        if ref.variable not in variables:
            candidates = [v.name for v in variables.values() if v.causality is causality]
            raise ConnectionCheckError(
                f"{label}: component '{ref.component}' has no variable '{ref.variable}' "
                f"({causality.value}s: {', '.join(candidates) or 'none'})"
            )
        variable = variables[ref.variable]
        if variable.causality is not causality:
            raise ConnectionCheckError(
                f"{label}: '{text}' is {variable.causality.value}, expected {causality.value}"
            )
        return position, variable
