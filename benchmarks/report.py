"""Report benchmark: the time and size of a report of a large study, in its three forms,
against the plotly.js report of the same file (the reference, built in the same run).

Run:  python benchmarks/report.py [--cases 200] [--results FILE]

A grid study of small envelopes (2 modes x 5 speeds x 2 mu x N/20 spacer widths, 3 initial
and at most 8 points each) is computed once (or ``--results`` is read), then ``sbtv report``
is built as a folder (the default: the report's own hoverable plotter), as one file
(``--single-file``) and with ``--plotly``. Printed per form: seconds, the folder's or the
file's size in MB, and both as ratios against ``--plotly``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

STUDY = """
[study]
name = "report_bench"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [30.0, 50.0, 70.0, 90.0, 110.0]
mu = [1.0, 0.5]
steering = false
[envelope]
n_initial = 3
max_points = 8
[grid]
parameters = {{ "front.spacer_width" = [{widths}] }}
"""


def _size(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200, help="a multiple of 20")
    ap.add_argument("--results", help="an existing results file instead of computing one")
    a = ap.parse_args()
    from sbtv.report import build_report

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        if a.results:
            results = Path(a.results)
        else:
            from sbtv.study import load_study
            from sbtv.study.runner import run_study

            n = max(1, a.cases // 20)
            widths = ", ".join(f"{0.005 * k:.3f}" for k in range(n))
            study = work / "study.toml"
            study.write_text(STUDY.format(widths=widths))
            results = work / "r.h5"
            t0 = time.perf_counter()
            run_study(load_study(study), results, quiet=True)
            print(f"computed {20 * n} cases in {time.perf_counter() - t0:.1f} s")
        rows = {}
        for form, kw, out in (("plotly (reference)", {"plotly": True}, work / "plotly"),
                              ("folder", {}, work / "folder"),
                              ("single file", {"single_file": True}, work / "one.html")):
            t0 = time.perf_counter()
            page = build_report(results, out, **kw)
            rows[form] = (time.perf_counter() - t0, _size(out if not out.suffix else page))
        ref_t, ref_s = rows["plotly (reference)"]
        print(f"{'form':<20} {'seconds':>8} {'MB':>7} {'time ratio':>11} {'size ratio':>11}")
        for form, (t, size) in rows.items():
            print(f"{form:<20} {t:8.1f} {size / 1e6:7.2f} {t / ref_t:11.2f} {size / ref_s:11.3f}")


if __name__ == "__main__":
    main()
