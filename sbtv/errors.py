"""Exception hierarchy of sbtv.

Every error sbtv raises on purpose derives from :class:`SbtvError`, so a caller
can catch them all in one place; the subclasses say which layer complained.
"""

from __future__ import annotations


class SbtvError(Exception):
    """Base class of all sbtv errors."""


class ConfigError(SbtvError, ValueError):
    """A vehicle or study file (or an override) is malformed or out of range.

    The message always names the file (or ``<override>``), the key and what was
    expected, so the user can fix the input before any computation starts.
    """

    def __init__(self, source: str, key: str, expected: str, got: object | None = None) -> None:
        self.source = source
        self.key = key
        self.expected = expected
        self.got = got
        msg = f"{source}: key '{key}': expected {expected}"
        if got is not None:
            msg += f", got {got!r}"
        super().__init__(msg)


class ModelError(SbtvError):
    """The vehicle model cannot be built from the given parameters."""


class ProblemError(SbtvError):
    """A problem declaration is inconsistent (unknown name, bad shape, ...)."""


class SolverError(SbtvError):
    """A solver is unknown, not installed, or was called incorrectly."""
