"""Child processes of the tests that receive signals as from a terminal."""

import signal
import subprocess


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def popen(args, **kwargs) -> subprocess.Popen:
    """`subprocess.Popen` whose child starts with SIGINT at its default action, as a command
    typed in a terminal does. A shell starts a background job (`nohup pytest ... &`) with
    SIGINT ignored and children inherit that; a Python started so installs no Ctrl-C
    (KeyboardInterrupt) handler, and a test that sends it SIGINT would wait in vain."""
    return subprocess.Popen(args, preexec_fn=_default_sigint, **kwargs)
