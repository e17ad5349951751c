"""The coupling algorithms, as configuration: what to run, not how (see ``coupling``,
``exchange`` and ``adaptive`` for the runtimes).

- ``Jacobi``: all components step in parallel on the outputs of the previous communication
  point; ``GaussSeidel``: one after another, each on the newest outputs of those before it.
- Either with input extrapolation of order 0-2 and optional iterative (strong) coupling
  (``Iteration``).
- ``Adaptive``: error-controlled communication steps around one of them.
"""

from __future__ import annotations

from dataclasses import dataclass

from .initialization import AlgebraicLoop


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
    one_thread: bool = False
    """With ``native``: no worker thread shares the FMUs while Python components step (for a
    machine whose other cores are busy, or runs that fill the cores already)."""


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
    ``absolute_tolerance + relative_tolerance * |y|`` and, with ``per_unit_step``, by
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
    absolute_tolerance: float = 1e-6
    """Absolute tolerance on the exchanged outputs (their units)."""
    relative_tolerance: float = 0.0
    """Tolerance relative to each output's size (1)."""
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
