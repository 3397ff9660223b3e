"""Reports from results files: HTML with PNG/SVG figures and CSV/LaTeX tables, and exports.

Reads only HDF5 (``sbtv.store.open_results`` / the solver-comparison reader); never
re-solves. ``build_report(path, out_dir)`` writes ``index.html`` (self-contained apart from
its figure and table files), ``figures/*.png`` and ``*.svg``, ``tables/*.csv`` and ``*.tex``;
``single_file=True`` writes one page with all of them embedded. The modules: ``page`` (the
templates, escaping, :class:`~sbtv.report.page.Report`), ``columns`` (headers and rounding),
``figures`` and ``hover`` (the static and the hoverable figures), one per section (``study``,
``architectures``, ``sweeps``, ``sensitivity``, ``optimisation``, ``solvers``), ``export``.
"""

from sbtv.report.build import build_report
from sbtv.report.export import export

__all__ = ["build_report", "export"]
