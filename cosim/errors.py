"""The one base class of the mistakes a user can make or meet: the CLI prints them in one line
and exits with ``exit_code`` (the codes are listed in `cosim.cli`)."""


class UserError(Exception):
    """An error caused by the user's input or environment, not by a bug in cosim: exit code 2,
    unless a subclass says the job ran and its outcome failed (1)."""

    exit_code = 2


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by the CLI's handler: every path that stops
    cleanly on Ctrl-C stops the same way on it (exit code 143 = 128 + SIGTERM)."""
