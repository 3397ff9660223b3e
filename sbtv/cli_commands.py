"""Sub-commands of ``sbtv`` beyond ``vehicle`` (envelope, run, report, ...)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the computation sub-commands to the ``sbtv`` parser."""
