"""Exception hierarchy of sbtv.

Every error sbtv raises on purpose derives from :class:`SbtvError`, so a caller
can catch them all in one place; the subclasses say which layer complained.
"""

from __future__ import annotations

import threading
from typing import Any

INTERRUPTED = threading.Event()
"""Set by :func:`interrupt` (the command line's SIGINT and SIGTERM handler): a long loop
checks it with :func:`raise_if_interrupted`, so an interrupt is acted on even where its
KeyboardInterrupt was swallowed (a weakref callback, a C extension that catches it)."""


def interrupt(signum: int, frame: Any) -> None:
    """Signal handler: note the interrupt, then raise it as a KeyboardInterrupt."""
    INTERRUPTED.set()
    raise KeyboardInterrupt(f"signal {signum}")


def raise_if_interrupted() -> None:
    """Raise KeyboardInterrupt if :func:`interrupt` ran since :data:`INTERRUPTED` was
    last cleared."""
    if INTERRUPTED.is_set():
        raise KeyboardInterrupt("interrupted")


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
