"""Diagnostics of the command line: Python `logging` on stderr, quieter or louder on request.

Results (a report, JSON, "valid") go to stdout with `print`; everything said
about the work (errors, warnings, progress notes, debugging detail) goes
through the `bt_synth` logger. `configure(verbosity)` gives it one handler
that writes plain messages to whatever `sys.stderr` is when a record is
emitted (so a caller that swaps stderr, as a test does, still sees them)
and does not propagate to the root logger (whose handlers belong to the
caller). Verbosity: -1 (`-q`) warnings and errors only, 0 informational
notes too, 1 (`-v`) debugging detail with the logger's name.
"""

from __future__ import annotations

import logging
import sys

LOGGER = "bt_synth"
_LEVELS = {-1: logging.WARNING, 0: logging.INFO, 1: logging.DEBUG}


class _StderrHandler(logging.Handler):
    def emit(self, record: logging.LogRecord) -> None:
        try:
            print(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)


def configure(verbosity: int = 0) -> logging.Logger:
    """Set up the `bt_synth` logger for a command-line run (see the module docstring)."""
    logger = logging.getLogger(LOGGER)
    for handler in [h for h in logger.handlers if isinstance(h, _StderrHandler)]:
        logger.removeHandler(handler)
    handler = _StderrHandler()
    detailed = verbosity > 0
    handler.setFormatter(logging.Formatter("%(name)s: %(levelname)s: %(message)s" if detailed else "%(message)s"))
    logger.addHandler(handler)
    logger.setLevel(_LEVELS[max(-1, min(1, verbosity))])
    logger.propagate = False
    return logger
