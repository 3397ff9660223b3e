"""The ``sbtv`` command line: one module per command group (``vehicle``, ``point``:
envelope and steering, ``study``: run, ``solvers``, ``results``: report and export), the
shared argument helpers in :mod:`sbtv.cli.args`."""

from __future__ import annotations

import argparse
import logging
import sys
import textwrap
from collections.abc import Sequence

from sbtv import __version__
from sbtv.cli import point, results, solvers, study, vehicle
from sbtv.errors import SbtvError


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sbtv`` command."""
    parser = argparse.ArgumentParser(
        prog="sbtv",
        description="Performance envelopes and steering-system ratings from QSS vehicle NLPs.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=textwrap.dedent("""\
            examples:
              sbtv vehicle show                       # the default vehicle, with sources
              sbtv vehicle show x5_e70_sbtv --set front.spacer_width=0.035
            """),
    )
    parser.add_argument("--version", action="version", version=f"sbtv {__version__}")
    sub = parser.add_subparsers(dest="command")

    for group in (vehicle, point, study, solvers, results):
        group.register(sub)
    return parser


def _log_to_stderr() -> None:
    """The library logs progress (compilations, per-case lines of ``--quiet``) on the
    ``sbtv`` loggers; the command line shows INFO and above on stderr."""
    log = logging.getLogger("sbtv")
    if not any(getattr(h, "_sbtv_cli", False) for h in log.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("sbtv: %(message)s"))
        handler._sbtv_cli = True  # type: ignore[attr-defined]
        log.addHandler(handler)
    log.setLevel(logging.INFO)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sbtv`` console script."""
    _log_to_stderr()
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        return int(args.func(args) or 0)
    except SbtvError as exc:
        print(f"sbtv: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `sbtv vehicle show | head`
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
