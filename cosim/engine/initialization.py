"""Initialisation in the order of the connection graph.

Before the first step every connected input must hold its source's value, and every
output that depends on inputs must have seen them. The variables form a directed graph:
a connection links an output to an input, and inside a component an input links to each
output that depends on it directly (``Component.feedthrough``: an FMU's ModelStructure
``InitialUnknowns``, a Python component's declaration). Its strongly connected components
(Tarjan), taken sources first, are propagated once each: an input is set from its source,
an output is read. A chain of any length therefore settles in one pass, whatever order the
components were declared in.

A strongly connected component of more than one variable is an algebraic loop: it is
iterated (set all its inputs, read all its outputs) until the outputs change by at most
``tolerance`` relative to their size, and reported by the names of its variables, with
whether it converged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .component import Component
from .system import Link

Node = tuple[int, str, bool]
"""(component position, variable name, True for an output)."""


@dataclass(frozen=True)
class AlgebraicLoop:
    """An algebraic loop met at initialisation: its variables ("component.variable", in
    graph order), the iterations it took, whether it converged, its last relative change."""

    variables: tuple[str, ...]
    iterations: int
    converged: bool
    residual: float


def dependencies(component: Component, inputs: Sequence[str], output: str) -> Sequence[str]:
    """The connected ``inputs`` of ``component`` that ``output`` depends on directly while it
    initialises (all of them where the component does not say)."""
    declared = getattr(component, "feedthrough", None)
    if declared is None:
        return inputs
    depends = set(declared.get(output, ()))
    return [name for name in inputs if name in depends]


def strongly_connected(nodes: Sequence[Node], successors: dict[Node, list[Node]]) -> list[list[Node]]:
    """Tarjan's strongly connected components, sources first (iterative, so a chain of
    thousands of variables needs no deep recursion); each component in discovery order."""
    index: dict[Node, int] = {}
    low: dict[Node, int] = {}
    on_stack: set[Node] = set()
    stack: list[Node] = []
    found: list[list[Node]] = []
    for root in nodes:
        if root in index:
            continue
        work = [(root, iter(successors.get(root, ())))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            for child in children:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(successors.get(child, ()))))
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            else:
                work.pop()
                if work:
                    parent = work[-1][0]
                    low[parent] = min(low[parent], low[node])
                if low[node] == index[node]:
                    members = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        members.append(member)
                        if member == node:
                            break
                    found.append(members[::-1])
    return found[::-1]


class Propagation:
    """The initialisation of the connected variables of ``components`` along ``links``;
    ``outputs[p]`` are the connected outputs of component p, ``column(p, name)`` their
    column in ``signals`` (the coupling's latest exchanged outputs, written here)."""

    def __init__(self, components: Sequence[Component], links: Sequence[Link],
                 outputs: Sequence[Sequence[str]], column, signals: np.ndarray) -> None:
        self._components, self._signals = components, signals
        self._source = {(l.target_component, l.target_variable): column(l.source_component, l.source_variable)
                        for l in links}
        self._column = {(p, name): column(p, name) for p, names in enumerate(outputs) for name in names}
        inputs: list[list[str]] = [[] for _ in components]
        for link in links:
            inputs[link.target_component].append(link.target_variable)
        successors: dict[Node, list[Node]] = {}
        nodes: list[Node] = []
        for link in links:
            source, target = (link.source_component, link.source_variable, True), (
                link.target_component, link.target_variable, False)
            successors.setdefault(source, []).append(target)
        for p, component in enumerate(components):
            for name in outputs[p]:
                node = (p, name, True)
                nodes.append(node)
                for depends in dependencies(component, inputs[p], name):
                    successors.setdefault((p, depends, False), []).append(node)
            nodes += [(p, name, False) for name in inputs[p]]
        self._groups = strongly_connected(nodes, successors)
        self._self_loops = {node for node, targets in successors.items() if node in targets}
        self._handles: dict[Node, tuple[object, np.ndarray]] = {}

    def run(self, tolerance: float = 1e-12, max_iterations: int = 100) -> tuple[AlgebraicLoop, ...]:
        """Propagate every variable once in graph order, iterating the algebraic loops; the
        loops met, with their outcome."""
        loops = []
        for group in self._groups:
            if len(group) == 1 and group[0] not in self._self_loops:
                self._propagate(group[0])
                continue
            loops.append(self._iterate(group, tolerance, max_iterations))
        return tuple(loops)

    def _iterate(self, group: list[Node], tolerance: float, max_iterations: int) -> AlgebraicLoop:
        columns = [self._column[(p, name)] for p, name, output in group if output]
        previous = self._signals[columns].copy()
        residual = np.inf
        iterations = 0
        while iterations < max_iterations and not residual <= tolerance:
            iterations += 1
            for node in group:
                self._propagate(node)
            now = self._signals[columns]
            residual = float(np.max(np.abs(now - previous) / (1.0 + np.abs(now)), initial=0.0))
            previous = now
        names = tuple(f"{self._components[p].name}.{name}" for p, name, _ in group)
        return AlgebraicLoop(names, iterations, bool(residual <= tolerance), residual)

    def _propagate(self, node: Node) -> None:
        position, name, output = node
        component = self._components[position]
        if node not in self._handles:
            buffer = np.zeros(1)
            self._handles[node] = (component.resolve([name], buffer), buffer)
        handle, buffer = self._handles[node]
        if output:
            component.get(handle, buffer)
            self._signals[self._column[(position, name)]] = buffer[0]
        else:
            buffer[0] = self._signals[self._source[(position, name)]]
            component.set(handle, buffer)
