"""Typed errors raised by library code; only the CLI turns them into exit codes.

Hierarchy::

    EmpcError
    ├── ProblemFileError   bad problem file (file, field path, line)     exit 2
    ├── DimensionError     an array has the wrong shape (also ValueError) exit 2
    ├── PartitionFileError unreadable / incompatible partition file      exit 2
    ├── PluginError        unknown or unusable plugin                    exit 2
    ├── BackendError       a backend could not solve the program         exit 2
    └── VerificationFailed explicit law and online solve disagree        exit 1
"""

from __future__ import annotations


class EmpcError(Exception):
    """Base class of every error empc raises on purpose."""

    exit_code = 2

    def one_line(self) -> str:
        """The message as one line, for ``error: ...`` output."""
        return " ".join(str(self).split())


class DimensionError(EmpcError, ValueError):
    """An array does not have the expected shape: says expected vs actual."""


class ProblemFileError(EmpcError):
    """A problem file is invalid.

    Rendered as ``<file>:<line>: <key_path>: <message>`` (line only when YAML
    gives it), e.g. ``problems/drone.yaml:12: objective.output.weight:
    expected 2×2, got 3×3``.
    """

    def __init__(self, file: str | None, key_path: str, message: str, line: int | None = None):
        self.file = file
        self.key_path = key_path
        self.message = message
        self.line = line
        super().__init__(self._render())

    def _render(self) -> str:
        where = self.file or "<problem>"
        if self.line is not None:
            where = f"{where}:{self.line}"
        path = f"{self.key_path}: " if self.key_path else ""
        return f"{where}: {path}{self.message}"


class PartitionFileError(EmpcError):
    """A partition file is missing, corrupt, truncated or of a newer format."""


class PluginError(EmpcError):
    """A plugin is unknown, broken, or cannot handle the given program."""


class BackendError(EmpcError):
    """A backend failed to compute an explicit law."""


class VerificationFailed(EmpcError):
    """The explicit law disagrees with the online solution (exit code 1)."""

    exit_code = 1
