"""Start a command as a terminal's foreground job starts it: SIGINT and SIGQUIT at their defaults.

A shell starts a background job (`make test &`, `nohup ...`, a CI step run
in the background) with SIGINT and SIGQUIT ignored, and exec keeps an
ignored signal ignored; Python then does not install its KeyboardInterrupt
handler. A test that sends a child Ctrl-C's SIGINT would then test a
process deaf to it, and pass or fail with the way the suite was launched.
The children of these tests get the defaults back before exec.
"""

from __future__ import annotations

import signal
import subprocess


def _terminal_defaults() -> None:
    for sig in (signal.SIGINT, signal.SIGQUIT):
        signal.signal(sig, signal.SIG_DFL)


def start_in_foreground(args: list[str], **options) -> subprocess.Popen:
    """`subprocess.Popen(args, **options)` with SIGINT and SIGQUIT at their defaults in the child."""
    return subprocess.Popen(args, preexec_fn=_terminal_defaults, **options)
