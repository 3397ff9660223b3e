"""Building the HTML report (see package docstring)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import h5py

from sbtv.errors import ConfigError
from sbtv.report.page import Report, safe_name
from sbtv.report.solvers import comparison_report
from sbtv.report.study import study_report


def build_report(path: str | Path, out: str | Path | None = None, single_file: bool = False,
                 plotly: bool = False) -> Path:
    """Write the report of a results file (study or solver comparison); return its page.

    Parameters
    ----------
    path : str or Path
        The results file (.h5).
    out : str or Path, optional
        The report's folder (default ``reports/<file stem>/``), or with ``single_file`` the
        page's file (default ``reports/<file stem>.html``).
    single_file : bool
        One HTML file with every figure and table embedded, to send as it is.
    plotly : bool
        Hoverable figures by plotly.js (4.8 MB inlined) instead of the report's own plotter.
    """
    from sbtv.store.hdf5 import check_results_file, parts_dir

    path = Path(path)
    kind = "study"
    if not (parts_dir(path) / "header.h5").is_file():  # else: an interrupted study run
        path = check_results_file(path)
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("kind", "study")
    # a default stays under reports/ whatever the file is called (a stem of "..")
    stem = safe_name(path.stem.strip(".") or "_")
    if not single_file:
        folder = Path(out) if out else Path("reports") / stem
        if folder.exists() and not folder.is_dir():
            raise ConfigError(str(folder), "--out", "a folder for the report (this is a file; "
                              "--single-file writes one file)")
        return _write(path, kind, Report(folder, plotly=plotly))
    page = Path(out) if out else Path("reports") / f"{stem}.html"
    if page.is_dir():
        raise ConfigError(str(page), "--out", "a file for the single-file report (this is a "
                          "folder)")
    page.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        return _write(path, kind, Report(Path(tmp), single_file=True, plotly=plotly), page)


def _write(path: Path, kind: str, rep: Report, page: Path | None = None) -> Path:
    if kind == "solver_comparison":
        comparison_report(rep, path)
        return rep.write(f"Solver comparison — {path.name}", page)
    from sbtv.store import open_results

    res = open_results(path)
    cases = list(res.cases.values())
    study_report(rep, res, cases)
    return rep.write(f"sbtv report — {res.attrs.get('study_name', path.stem)}", page)
