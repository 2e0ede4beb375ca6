"""One error type for bad input: it names the file, the line and what is wrong.

Readers of user files (trees, libraries, scenarios) raise `InputError`; the
CLI prints `str(error)` and exits 1, never a traceback. Several problems in
one file are reported together through `InputErrors`.
"""

from __future__ import annotations


class InputError(Exception):
    """A problem in a user file: `path:line: message` (line may be unknown)."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None):
        super().__init__(message)
        self.message = message
        self.path = path
        self.line = line

    def located(self, path: str | None = None, line: int | None = None) -> InputError:
        """A copy with the location filled in where it was missing."""
        return InputError(self.message, self.path or path, self.line if self.line is not None else line)

    def __str__(self) -> str:
        where = self.path or "<input>"
        if self.line is not None:
            where += f":{self.line}"
        return f"{where}: {self.message}"


class InputErrors(InputError):
    """Several InputErrors found in one pass (printed one per line)."""

    def __init__(self, errors: list[InputError]):
        super().__init__("; ".join(e.message for e in errors),
                         errors[0].path if errors else None, errors[0].line if errors else None)
        self.errors = list(errors)

    def __str__(self) -> str:
        return "\n".join(str(e) for e in self.errors)
