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

    out = export(args.results, args.format, args.out, args.mode, args.mu, args.case)
    print(f"exported to {out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``report`` and ``export``."""
    rp = sub.add_parser("report", help="HTML report (figures, tables) of a results file")
    rp.add_argument("results", help="results file (.h5): a study or a solver comparison")
    rp.add_argument("--out", help="output folder (default reports/<file stem>/)")
    rp.set_defaults(func=cmd_report)
    ex = sub.add_parser("export", help="export envelopes (csv, json) or g-g-v files for "
                        "racing-line tools (ggv-csv: TUM global_racetrajectory_optimization; "
                        "ggv-polar: TUM online_3D_racing_line_planning)")
    ex.add_argument("results")
    ex.add_argument("--format", required=True, choices=list(FORMATS))
    ex.add_argument("--out", help="output file (ggv-polar: folder); default next to the "
                    "results file")
    ex.add_argument("--mode", help="g-g-v: the mode or architecture (required when the file "
                    "has several)")
    ex.add_argument("--mu", type=float, help="g-g-v: the friction level (required when the "
                    "file has several)")
    ex.add_argument("--case", metavar="PATTERN", help="g-g-v: a case-label pattern (fnmatch, "
                    "e.g. 'sbtv_*_mu1') choosing one variant per speed")
    ex.set_defaults(func=cmd_export)
