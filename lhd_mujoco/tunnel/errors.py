"""The one error the tunnel import raises for bad input: it names the file and the problem."""

from __future__ import annotations

from pathlib import Path


class TunnelImportError(Exception):
    """A scan (or another input file) cannot be turned into a tunnel.

    ``str(error)`` is ``"<file>: <problem>"``, one line, ready for the command line's
    ``lhd tunnel import: error: <file>: <problem>``.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        self.path = Path(path)
        self.problem = " ".join(str(problem).split())  # always one line
        super().__init__(f"{self.path}: {self.problem}")
