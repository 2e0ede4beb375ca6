"""Node status codes, the same numbers BehaviorTree.CPP v4 uses.

The engine reports statuses as `uint8` arrays so they can be published,
logged and compared with BT.CPP (and Groot2) without a translation table:
IDLE=0, RUNNING=1, SUCCESS=2, FAILURE=3, SKIPPED=4. A node returns
SKIPPED through BT.CPP v4's pre-conditions (`_skipIf`, `_while`), a
`RunOnce` that already ran, or a `Precondition` with `else="SKIPPED"`;
as in BT.CPP, a node tick that returns SKIPPED does not store it as the
node's status, and controls skip such a child.

`EngineError` is the one error type for problems found while ticking (a
leaf returning IDLE, a blackboard key read before anything wrote it, a
result of the wrong shape). Problems with the tree itself are found earlier,
when compiling, and raised as `bt_synth.errors.InputError` with the node's
source line.
"""

from __future__ import annotations

IDLE = 0
RUNNING = 1
SUCCESS = 2
FAILURE = 3
SKIPPED = 4

STATUS_NAMES = {IDLE: "IDLE", RUNNING: "RUNNING", SUCCESS: "SUCCESS", FAILURE: "FAILURE",
                SKIPPED: "SKIPPED"}
STATUS_CODES = {name: code for code, name in STATUS_NAMES.items()}


def status_name(code: int) -> str:
    """`2 -> "SUCCESS"`; unknown codes are shown as numbers."""
    return STATUS_NAMES.get(int(code), str(int(code)))


class EngineError(RuntimeError):
    """A problem found while ticking; the message names the node and the agents."""
