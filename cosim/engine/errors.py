"""Exceptions of the co-simulation engine; each message names the component and variable."""

from __future__ import annotations


from cosim.errors import UserError


class CosimError(UserError):
    """Base class of every error raised by the engine."""


class ConfigurationError(CosimError):
    """A system, algorithm, event or observer is set up inconsistently (found before the run)."""


class FmuFileError(ConfigurationError):
    """A file given as an FMU that is not a usable FMU: missing, not a zip archive, truncated,
    without or with a broken modelDescription.xml, without a binary for this platform, or
    naming its shared library by anything but a plain C identifier (exit code 2)."""

    exit_code = 2


class ConnectionCheckError(ConfigurationError):
    """A connection names an unknown component or variable, or links incompatible variables."""


class ComponentError(CosimError):
    """A component failed during the run.

    Carries the component name, the simulation time in s (None before the first step),
    the failing function (an FMI function name such as ``fmi2DoStep``, or a Python method)
    and the log messages the component emitted shortly before. Exit code 1: the run failed.
    """

    exit_code = 1

    def __init__(
        self,
        component: str,
        function: str,
        message: str,
        time: float | None = None,
        log: tuple[str, ...] = (),
    ) -> None:
        self.component = component
        self.function = function
        self.detail = message
        self.time = time
        self.log = log
        super().__init__(self._render())

    def at_time(self, time: float) -> ComponentError:
        """The same error with the simulation time filled in."""
        return ComponentError(self.component, self.function, self.detail, time, self.log)

    @property
    def summary(self) -> str:
        """The error on one line, without the captured log."""
        when = "" if self.time is None else f" at t={self.time:.9g} s"
        return " ".join(f"component '{self.component}' failed in {self.function}{when}: {self.detail}".split())

    def _render(self) -> str:
        text = self.summary
        if self.log:
            text += "\n  log: " + "\n  log: ".join(self.log)
        return text


class ConvergenceError(CosimError):
    """Iterative coupling did not converge within its iteration limit (exit code 1: the run failed)."""

    exit_code = 1


class TerminationRequested(Exception):
    """A component asked to end the simulation in its step from ``time`` (s): FMI 2
    fmi2Discard with fmi2GetBooleanStatus(fmi2Terminated) true, FMI 3 doStep's
    terminateSimulation. Not an error: the execution ends the run cleanly at ``time``, the
    last communication point every component reached."""

    def __init__(self, component: str, time: float) -> None:
        self.component = component
        self.time = time
        super().__init__(f"terminated by {component} at t={time:.9g} s")
