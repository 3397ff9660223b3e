"""``sbtv report`` and ``sbtv export``: read a results file, never re-solve."""

from __future__ import annotations

import argparse

from sbtv.report.export import FORMATS


def cmd_report(args: argparse.Namespace) -> int:
    """Write the HTML report of a results file."""
    from sbtv.report import build_report

    index = build_report(args.results, args.out)
    print(f"report written to {index}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export envelopes as CSV / JSON / g-g-v table."""
    from sbtv.report import export

    out = export(args.results, args.format, args.out, args.mode, args.mu)
    print(f"exported to {out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``report`` and ``export``."""
    rp = sub.add_parser("report", help="HTML report (figures, tables) of a results file")
    rp.add_argument("results", help="results file (.h5): a study or a solver comparison")
    rp.add_argument("--out", help="output folder (default reports/<file stem>/)")
    rp.set_defaults(func=cmd_report)
    ex = sub.add_parser("export", help="export envelopes (csv, json, ggv-csv)")
    ex.add_argument("results")
    ex.add_argument("--format", required=True, choices=list(FORMATS))
    ex.add_argument("--out")
    ex.add_argument("--mode", help="ggv-csv: steering mode (default: the first)")
    ex.add_argument("--mu", type=float, help="ggv-csv: friction level if several")
    ex.set_defaults(func=cmd_export)
