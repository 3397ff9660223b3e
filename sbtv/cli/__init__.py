"""The ``sbtv`` command line: one module per command group (``vehicle``, ``point``:
envelope and steering, ``study``: run, ``solvers``, ``results``: report and export), the
shared argument helpers in :mod:`sbtv.cli.args`."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import textwrap
from collections.abc import Sequence

# one BLAS/OpenMP thread per process, set before numpy is imported: the model's matrices are
# tiny (19 x 19), so threads only compete with the study's worker processes
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from sbtv import __version__  # noqa: E402  (after the thread settings above)
from sbtv.errors import SbtvError  # noqa: E402

# the command modules (numpy, CasADi, h5py behind them) are imported by build_parser, after
# main() has installed its signal handlers: a Ctrl-C while they load is the one-line
# message and rc 130, not an import's KeyboardInterrupt traceback


class _Defaults(argparse.ArgumentDefaultsHelpFormatter):
    """Help that states an option's default where it has one (not for flags and options
    without a default)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, argparse.SUPPRESS) or not action.option_strings:
            return action.help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """A sub-command's parser: ``--help`` shows every option's default."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        kwargs.setdefault("formatter_class", _Defaults)
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self.add_argument("--no-compile", action="store_true",
                          help="evaluate the model's functions interpreted: no C compiler "
                               "needed and no compile wait on a new structure, each "
                               "envelope 2-2.5x slower once warm; the same as SBTV_JIT=0")


def _did_you_mean(parser: argparse.ArgumentParser, argv: Sequence[str]) -> str | None:
    """The error for a misspelt (sub-)command, with the nearest ones, or None."""
    import difflib

    action: object = parser
    words = list(argv)
    while words and not words[0].startswith("-"):
        subs = next((a for a in getattr(action, "_actions", [])
                     if isinstance(a, argparse._SubParsersAction)), None)
        if subs is None:
            return None
        word = words.pop(0)
        if word not in subs.choices:
            near = difflib.get_close_matches(word, list(subs.choices), n=3, cutoff=0.5)
            hint = f"; did you mean {' or '.join(repr(n) for n in near)}?" if near else ""
            return (f"sbtv: error: unknown command {word!r}{hint} (commands: "
                    f"{', '.join(subs.choices)})")
        action = subs.choices[word]
    return None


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
              sbtv kinematics --kinematics hardpoints --plot kc/   # the K&C table
            """),
    )
    parser.add_argument("--version", action="version", version=f"sbtv {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    from sbtv.cli import kinematics, point, results, solvers, study, vehicle, ymd

    for group in (vehicle, kinematics, point, ymd, study, solvers, results):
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

    from sbtv.errors import INTERRUPTED, interrupt

    # SIGTERM stops a run as Ctrl-C does; both are also noted (INTERRUPTED), so an
    # interrupt whose KeyboardInterrupt something swallowed still ends the run (rc 130)
    INTERRUPTED.clear()
    previous = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        return _main(argv)
    finally:
        INTERRUPTED.clear()  # handled: a later call in this process starts afresh
        for sig, handler in previous.items():  # main() called from Python leaves them
            signal.signal(sig, handler)


def _main(argv: Sequence[str] | None) -> int:
    from sbtv.errors import INTERRUPTED

    try:
        parser = build_parser()
        wrong = _did_you_mean(parser, list(sys.argv[1:] if argv is None else argv))
        if wrong:
            print(wrong, file=sys.stderr)
            return 2
        args = parser.parse_args(argv)
        if getattr(args, "no_compile", False):
            os.environ["SBTV_JIT"] = "0"  # read by sbtv.solvers.jit, inherited by workers
        if not hasattr(args, "func"):
            parser.print_help()
            return 0 if args.command is None else 2
        rc = int(args.func(args) or 0)
        if INTERRUPTED.is_set():  # the command finished although it was interrupted
            raise KeyboardInterrupt("interrupted")
        return rc
    except SbtvError as exc:
        print(f"sbtv: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `sbtv vehicle show | head`
        return 0
    except KeyboardInterrupt:
        print("sbtv: interrupted; committed cases are kept (sbtv run --resume completes a "
              "study)", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
