"""``sbtv report`` and ``sbtv export``: read a results file, never re-solve."""

from __future__ import annotations

import argparse

from sbtv.cli.args import check_writable
from sbtv.report.export import FORMATS


def _check_exists(path: str) -> None:
    """A missing results file is an error naming the study that makes it (a study file under
    ./studies whose [study] name is the file's stem), before any work."""
    import tomllib
    from pathlib import Path

    from sbtv.errors import ConfigError
    from sbtv.store.hdf5 import parts_dir

    p = Path(path)
    if p.exists() or (parts_dir(p) / "header.h5").is_file():  # or an interrupted run's parts
        return
    makers = []
    for f in sorted(Path("studies").rglob("*.toml")) if Path("studies").is_dir() else []:
        try:
            name = tomllib.loads(f.read_text()).get("study", {}).get("name")
        except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
            continue
        if name == p.stem.removesuffix(".parts"):
            makers.append(str(f))
    hint = f"`sbtv run {makers[0]}` makes it" if makers else \
        "`sbtv run STUDY.toml` makes results/<study name>.h5"
    raise ConfigError(str(p), "<file>", f"an existing results file ({hint})")


def cmd_report(args: argparse.Namespace) -> int:
    """Write the HTML report of a results file."""
    from sbtv.report import build_report

    _check_exists(args.results)
    if args.out:
        check_writable(args.out, "--out")
    index = build_report(args.results, args.out, single_file=args.single_file,
                         plotly=args.plotly)
    size = index.stat().st_size if args.single_file else sum(
        f.stat().st_size for f in index.parent.rglob("*") if f.is_file())
    print(f"report written to {index} ({size / 1e6:.1f} MB"
          + (", one file to send)" if args.single_file else " in its folder)"))
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export envelopes as CSV / JSON / g-g-v table."""
    from sbtv.report import export

    _check_exists(args.results)
    if args.out:
        check_writable(args.out, "--out")
    out = export(args.results, args.format, args.out, args.mode, args.mu, args.case,
                 overwrite=args.overwrite)
    print(f"exported to {out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``report`` and ``export``."""
    rp = sub.add_parser("report", help="HTML report (figures, tables) of a results file")
    rp.add_argument("results", help="results file (.h5): a study or a solver comparison")
    rp.add_argument("--out", help="output folder (default reports/<file stem>/); with "
                    "--single-file the page's file (default reports/<file stem>.html)")
    rp.add_argument("--single-file", action="store_true",
                    help="one HTML file with every figure and table embedded, to send as it "
                    "is")
    rp.add_argument("--plotly", action="store_true",
                    help="draw the hoverable figures with plotly.js (zoom and pan; adds "
                    "4.8 MB) instead of the report's own 6 kB plotter")
    rp.set_defaults(func=cmd_report)
    ex = sub.add_parser("export", help="export envelopes (csv, json), g-g-v files for "
                        "racing-line tools (ggv-csv: TUM global_racetrajectory_optimization; "
                        "ggv-polar: TUM online_3D_racing_line_planning) or yaw-moment "
                        "diagram points (ymd-csv)")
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
    ex.add_argument("--overwrite", action="store_true",
                    help="replace an existing export (never the results file or any HDF5 "
                    "file)")
    ex.set_defaults(func=cmd_export)
