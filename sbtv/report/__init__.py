"""Reports from results files: HTML with PNG/SVG figures and CSV/LaTeX tables, and exports.

Reads only HDF5 (``sbtv.store.open_results`` / the solver-comparison reader); never
re-solves. ``build_report(path, out_dir)`` writes ``index.html`` (self-contained apart from
its figure files), ``figures/*.png`` and ``*.svg``, ``tables/*.csv`` and ``*.tex``.
"""

from sbtv.report.build import build_report
from sbtv.report.export import export

__all__ = ["build_report", "export"]
