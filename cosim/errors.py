"""The one base class of the mistakes a user can make or meet: the CLI prints them in one line."""


class UserError(Exception):
    """An error caused by the user's input or environment, not by a bug in cosim."""

    exit_code = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by the CLI's handler: every path that stops
    cleanly on Ctrl-C stops the same way on it (exit code 143 = 128 + SIGTERM)."""
