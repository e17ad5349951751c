"""The component protocol every slave meets, and a base class for components written in Python.

Lifecycle, as in libcosim's slave: ``setup`` (instantiate, enter initialisation) ->
get/set during initialisation -> ``exit_initialization`` -> ``do_step`` ... -> ``terminate``.
Handles returned by ``resolve`` are opaque to the engine; ``get``/``set`` with a handle do
no name look-ups and write into / read from caller-owned float64 arrays. A handle may be
resolved with the array it is used with (``buffer``), so a component that needs the values
in a buffer of its own (an FMU) can use that array and copy nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from .errors import ConfigurationError
from .variables import Variable


@runtime_checkable
class Component(Protocol):
    """What the engine needs from a slave (an FMU instance or a Python model)."""

    name: str
    variables: Mapping[str, Variable]
    can_save_state: bool
    """True if ``get_state``/``set_state`` work (needed for iterative coupling)."""
    steps_natively: bool
    """True if the component offers ``group_member``: what the native group stepper needs to
    set its inputs, step it and get its outputs in C (an FMU's FMI function pointers)."""
    max_input_derivative_order: int
    """Highest time derivative of inputs the component uses during a step (0: none)."""
    feedthrough: Mapping[str, tuple[str, ...]] | None
    """Per output, the inputs it depends on directly while the component initialises (an
    output not listed depends on none); None: every output may depend on every input."""

    def resolve(self, names: Sequence[str], buffer: np.ndarray | None = None) -> Any:
        """Handle for the variables ``names``, used by ``get``/``set`` in that order.

        ``buffer``, if given, is a contiguous float64 array of ``len(names)``, the one the
        caller will pass to ``get``/``set`` with this handle; the component may read and
        write it in any call with the handle (``get``/``set`` still accept other arrays).
        """

    def get(self, handle: Any, out: np.ndarray) -> None:
        """Write the current values of the handle's variables into ``out``."""

    def set(self, handle: Any, values: np.ndarray) -> None:
        """Set the handle's variables to ``values``."""

    def set_input_derivatives(self, handle: Any, order: int, values: np.ndarray) -> None:
        """Set the ``order``-th time derivative of inputs at the start of the next step."""

    def setup(self, start_time: float, stop_time: float) -> None:
        """Prepare a run over [start_time, stop_time] s and enter initialisation."""

    def exit_initialization(self) -> None:
        """Leave initialisation; ``do_step`` may be called from now on."""

    def do_step(self, time: float, step_size: float) -> None:
        """Advance from ``time`` to ``time + step_size`` (s)."""

    def get_state(self, reuse: Any = None) -> Any:
        """Snapshot of the internal state; ``reuse`` is a previous snapshot to overwrite."""

    def set_state(self, state: Any) -> None:
        """Restore a snapshot taken by ``get_state``."""

    def terminate(self) -> None:
        """End the run and release resources."""


class PythonComponent:
    """Base for components written in Python.

    A subclass declares ``VARIABLES`` (or passes ``variables`` when they depend on its
    configuration) and implements ``step``. All values, including
    internal state declared as LOCAL variables, live in the float64 array ``self.values``
    (use ``self.index(name)`` once, in ``__init__``, to address it), so saving the state is
    copying that array. Outputs that depend directly on inputs are computed in
    ``update_outputs``, which runs lazily before outputs are read after a ``set`` or a step.
    Input derivatives set for a step are in ``self.input_derivatives[order - 1]`` and are
    cleared after the step. ``FEEDTHROUGH`` declares which outputs ``update_outputs``
    computes from which inputs (see ``Component.feedthrough``; None: every output from
    every input), so that initialisation follows the connection graph.
    """

    VARIABLES: ClassVar[tuple[Variable, ...]] = ()
    FEEDTHROUGH: ClassVar[Mapping[str, tuple[str, ...]] | None] = None
    max_input_derivative_order: ClassVar[int] = 0
    can_save_state: ClassVar[bool] = True
    steps_natively: ClassVar[bool] = False

    def __init__(self, name: str, start_values: Mapping[str, float] | None = None,
                 variables: tuple[Variable, ...] | None = None) -> None:
        declared = self.VARIABLES if variables is None else variables
        self.name = name
        self.feedthrough = self.FEEDTHROUGH
        self.variables = {v.name: v for v in declared}
        self._positions = {v.name: i for i, v in enumerate(declared)}
        self._start = np.array([0.0 if v.start is None else v.start for v in declared], dtype=float)
        for variable, value in (start_values or {}).items():
            self._start[self.index(variable)] = value
        self.values = self._start.copy()
        self.input_derivatives = np.zeros((self.max_input_derivative_order, len(declared)))
        self._outputs_stale = True

    def index(self, name: str) -> int:
        """Position of variable ``name`` in ``self.values``."""
        try:
            return self._positions[name]
        except KeyError:
            raise ConfigurationError(
                f"component '{self.name}' has no variable '{name}'"
            ) from None

    def resolve(self, names: Sequence[str], buffer: np.ndarray | None = None) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=np.intp)

    def get(self, handle: np.ndarray, out: np.ndarray) -> None:
        if self._outputs_stale:
            self.update_outputs()
            self._outputs_stale = False
        self.values.take(handle, out=out)

    def set(self, handle: np.ndarray, values: np.ndarray) -> None:
        self.values[handle] = values
        self._outputs_stale = True

    def set_input_derivatives(self, handle: np.ndarray, order: int, values: np.ndarray) -> None:
        self.input_derivatives[order - 1, handle] = values

    def setup(self, start_time: float, stop_time: float) -> None:
        np.copyto(self.values, self._start)
        self.input_derivatives.fill(0.0)
        self._outputs_stale = True

    def exit_initialization(self) -> None:
        pass

    def do_step(self, time: float, step_size: float) -> None:
        self.step(time, step_size)
        self.input_derivatives.fill(0.0)
        self._outputs_stale = True

    def step(self, time: float, step_size: float) -> None:
        """Advance ``self.values`` from ``time`` to ``time + step_size`` (s)."""
        raise NotImplementedError

    def update_outputs(self) -> None:
        """Recompute outputs that depend directly on inputs (default: none do)."""

    def get_state(self, reuse: np.ndarray | None = None) -> np.ndarray:
        if reuse is None:
            return self.values.copy()
        np.copyto(reuse, self.values)
        return reuse

    def set_state(self, state: np.ndarray) -> None:
        np.copyto(self.values, state)
        self._outputs_stale = True

    def terminate(self) -> None:
        pass

