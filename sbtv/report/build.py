"""Building the HTML report (see package docstring)."""

from __future__ import annotations

from pathlib import Path

import h5py

from sbtv.report.page import Report, safe_name
from sbtv.report.solvers import comparison_report
from sbtv.report.study import study_report


def build_report(path: str | Path, out: str | Path | None = None) -> Path:
    """Write the report of a results file (study or solver comparison); return index.html."""
    from sbtv.store.hdf5 import check_results_file, parts_dir

    path = Path(path)
    kind = "study"
    if not (parts_dir(path) / "header.h5").is_file():  # else: an interrupted study run
        path = check_results_file(path)
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("kind", "study")
    # a default folder stays under reports/ whatever the file is called (a stem of "..")
    out = Path(out) if out else Path("reports") / safe_name(path.stem.strip(".") or "_")
    rep = Report(out)
    if kind == "solver_comparison":
        comparison_report(rep, path)
        return rep.write(f"Solver comparison — {path.name}")
    from sbtv.store import open_results

    res = open_results(path)
    cases = list(res.cases.values())
    study_report(rep, res, cases)
    return rep.write(f"sbtv report — {res.attrs.get('study_name', path.stem)}")
