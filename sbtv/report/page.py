"""The report page: the HTML templates, escaping, and the Report that writes figures,
tables and sections."""

from __future__ import annotations

import base64
import csv
import hashlib
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import jinja2
import numpy as np
from markupsafe import Markup

from sbtv.report.columns import NOTE_COLUMNS, cell, header


def subplots(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (7.5, 5.0)
              ) -> tuple[Any, Any]:
    """A figure and axes without pyplot (no backend is selected or changed: the report
    writes files only, through the figure's own Agg canvas)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")  # room for labels and legends
    return fig, fig.subplots(nrows, ncols)


PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{{ title }}</title>
<style>
body { font-family: sans-serif; margin: 2em; max-width: 1200px; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 2px 6px; text-align: right; }
th { background: #eee; } caption { text-align: left; font-weight: bold; }
img { max-width: 100%; border: 1px solid #ddd; } figure { margin: 0.5em 0; }
.files { font-size: 0.8em; } pre { background: #f6f6f6; padding: 0.5em; overflow-x: auto; }
.fail { color: #b00; } .plot { width: 100%; height: 560px; } .key { font-size: 0.85em; }
.wide { overflow-x: auto; max-width: 100%; } td:first-child, th:first-child { text-align: left; }
.notes { font-size: 0.8em; color: #444; margin: 0.2em 0 0.5em; }
</style>
<script>
// every script error is counted on the page (the report test reads it in a browser)
window.addEventListener("error", function (e) {
  var n = Number(document.documentElement.dataset.jsErrors || 0) + 1;
  document.documentElement.dataset.jsErrors = String(n);
  document.documentElement.dataset.jsError = String(e.message);
});
window.addEventListener("load", function () {
  document.documentElement.dataset.plots = String(
    document.querySelectorAll(".js-plotly-plot, .hplot[data-drawn]").length);
});
</script>
{% if hover_js %}<style>{{ hover_css }}</style><script>{{ hover_js }}</script>{% endif %}
{% if plotly_js %}<script>{{ plotly_js }}</script>{% endif %}
</head><body>
<h1>{{ title }}</h1><nav><ol>
{% for s in sections %}<li><a href="#{{ s.id }}">{{ s.title }}</a></li>{% endfor %}
</ol></nav>
{% for s in sections %}<section id="{{ s.id }}"><h2>{{ s.title }}</h2>{{ s.body }}</section>
{% endfor %}
</body></html>
"""
"""The page: every value is escaped by Jinja2's autoescaping (titles, ids, bodies that are
not already :class:`markupsafe.Markup` built here)."""
TABLE_FILES = """<a href="tables/{{ file }}.csv">CSV</a> ·
<a href="tables/{{ file }}.tex">LaTeX</a>"""
TABLE_EMBEDDED = """<a href="data:text/csv;base64,{{ csv }}" download="{{ file }}.csv">CSV</a> ·
<a href="data:application/x-tex;base64,{{ tex }}" download="{{ file }}.tex">LaTeX</a>"""
TABLE = """<div class="wide"><table>{% if caption %}<caption>{{ caption }}</caption>{% endif %}
<thead><tr>{%- for c in columns %}<th>{{ c }}</th>{% endfor %}</tr></thead><tbody>
{%- for r in rows %}<tr>{% for v in r %}<td>{{ v }}</td>{% endfor %}</tr>{% endfor -%}
</tbody></table></div>{% if notes %}<ol class="notes">{% for n in notes %}<li>{{ n }}</li>
{% endfor %}</ol>{% endif %}<p class="files">{{ links }} (machine column names, every
digit)</p>"""
FIGURE = """<figure><img src="figures/{{ file }}.png" alt="{{ name }}"><figcaption>
<a href="figures/{{ file }}.svg">SVG</a></figcaption></figure>"""
FIGURE_EMBEDDED = """<figure><img src="data:image/png;base64,{{ png }}" alt="{{ name }}">
</figure>"""
ENV = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)


def html_text(template: str, *args: Any) -> Markup:
    """A fragment of HTML from a trusted ``template`` with ``{}`` fields: every argument is
    escaped (markupsafe, the escaping of Jinja2) unless it is already Markup."""
    return Markup(template).format(*args)


def safe_name(name: str) -> str:
    """A file-name and HTML-id safe form of ``name``: letters, digits, ``_`` and ``-`` kept,
    anything else replaced, with a short hash appended when something was replaced (so two
    names never share a file). Names in new results files are validated identifiers
    already; this also covers files written before that or by other tools."""
    clean = re.sub(r"[^A-Za-z0-9_-]", "_", name)[:64] or "_"
    if clean == name:
        return name
    return f"{clean}-{hashlib.sha1(name.encode()).hexdigest()[:8]}"


class Report:
    """The report being built: its sections, and the files its figures and tables write
    into ``out`` (``figures/``, ``tables/``).

    ``single_file``: the page embeds every figure (PNG as a data URI) and table file (CSV
    and LaTeX as download links), so ``index.html`` alone is the whole report and can be
    sent as one file. ``plotly``: hoverable figures drawn by plotly.js (inlined, 4.8 MB)
    instead of the report's own 6 kB plotter (:mod:`sbtv.report.hover`).
    """

    def __init__(self, out: Path, single_file: bool = False, plotly: bool = False) -> None:
        self.out = out
        self.single_file = single_file
        self.plotly = plotly
        (out / "figures").mkdir(parents=True, exist_ok=True)
        (out / "tables").mkdir(parents=True, exist_ok=True)
        self.sections: list[dict[str, Any]] = []
        self.n_interactive = 0

    def figure(self, fig: Any, name: str) -> Markup:
        file = safe_name(name)
        # a legend beside or below the axes is kept whole by the tight bounding box at
        # saving; tight_layout cannot place it and would only warn on stderr
        png = self.out / "figures" / f"{file}.png"
        fig.savefig(png, dpi=110, bbox_inches="tight")
        fig.savefig(self.out / "figures" / f"{file}.svg", bbox_inches="tight")
        if self.single_file:
            return Markup(ENV.from_string(FIGURE_EMBEDDED).render(
                png=base64.b64encode(png.read_bytes()).decode(), name=name))
        return Markup(ENV.from_string(FIGURE).render(file=file, name=name))

    def table(self, rows: Sequence[dict[str, Any]], name: str, columns: Sequence[str],
              caption: str = "") -> Markup:
        """A table: CSV with the machine column names and every digit, LaTeX and HTML with
        the headers and rounding of :mod:`sbtv.report.columns`, the text of its note
        columns as numbered footnotes."""
        file = safe_name(name)
        csv_path = self.out / "tables" / f"{file}.csv"
        tex_path = self.out / "tables" / f"{file}.tex"
        with open(csv_path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(columns)
            for r in rows:
                w.writerow([csv_cell(r.get(c)) for c in columns])
        notes: list[str] = []

        def shown(c: str, v: Any) -> str:
            if c in NOTE_COLUMNS and v:
                if str(v) not in notes:
                    notes.append(str(v))
                return f"[{notes.index(str(v)) + 1}]"
            return cell(c, v)

        body = [[shown(c, r.get(c)) for c in columns] for r in rows]
        heads = [header(c) for c in columns]
        with open(tex_path, "w") as f:
            f.write("\\begin{tabular}{" + "l" * len(columns) + "}\n\\hline\n")
            f.write(" & ".join(tex_text(h) for h in heads) + " \\\\\n\\hline\n")
            for row in body:
                f.write(" & ".join(tex_text(v) for v in row) + " \\\\\n")
            f.write("\\hline\n\\end{tabular}\n")
            for k, n in enumerate(notes, 1):
                f.write(f"% [{k}] {n}\n")
        if self.single_file:
            links = Markup(ENV.from_string(TABLE_EMBEDDED).render(
                file=file, csv=base64.b64encode(csv_path.read_bytes()).decode(),
                tex=base64.b64encode(tex_path.read_bytes()).decode()))
        else:
            links = Markup(ENV.from_string(TABLE_FILES).render(file=file))
        return Markup(ENV.from_string(TABLE).render(
            caption=caption, columns=heads, file=file, rows=body, notes=notes, links=links))

    def section(self, sid: str, title: str, body: Markup | str) -> None:
        """Add a section; a plain-text ``body`` is escaped, Markup goes in as it is."""
        self.sections.append({"id": safe_name(sid), "title": title, "body": body})

    def interactive(self, traces: list[dict[str, Any]], layout: dict[str, Any], name: str
                    ) -> Markup:
        """A figure the reader can hover, needing no network at view time.

        ``traces``: ``{name, colour, dash, x, y, tips}`` each (``tips``: a list of text
        lines per point); ``layout``: ``{title, xlabel, ylabel}``. Drawn by
        :mod:`sbtv.report.hover`, or by plotly.js with ``plotly``; either way every string
        reaches the page as text, never as markup."""
        self.n_interactive += 1
        div = f"iplot-{safe_name(name)}-{self.n_interactive}"
        if not self.plotly:
            from sbtv.report.hover import figure_json

            return Markup(f'<div class="hplot" id="{div}"><script type="application/json">'
                          f'{figure_json(traces, layout)}</script></div>')
        dash = {"solid": "solid", "dash": "dash", "dot": "dot", "dashdot": "dashdot"}
        data = [{"type": "scatter", "mode": "lines+markers", "name": t["name"],
                 "x": list(t["x"]), "y": list(t["y"]),
                 "text": [html_text("<br>".join(["{}"] * len(tip)), *tip)
                          for tip in t.get("tips", [])],
                 "hoverinfo": "text",
                 "line": {"color": t["colour"],
                          "dash": dash.get(str(t.get("dash", "solid")), "solid")},
                 "marker": {"size": 5}} for t in traces]
        lay = {"title": {"text": layout.get("title", "")},
               "xaxis": {"title": {"text": layout.get("xlabel", "")}},
               "yaxis": {"title": {"text": layout.get("ylabel", "")}},
               "hovermode": "closest", "legend": {"font": {"size": 10}}, "margin": {"t": 40}}
        js = (f'Plotly.newPlot("{div}", '
              f'{json.dumps(escape_strings(data), allow_nan=False, default=float)}, '
              f'{json.dumps(escape_strings(lay), allow_nan=False, default=float)}, '
              '{"responsive": true});').replace("</", "<\\/")
        return Markup(f'<div class="plot" id="{div}"></div><script>{js}</script>')

    def write(self, title: str, path: Path | None = None) -> Path:
        """Write the page to ``path`` (default ``<out>/index.html``); return it."""
        from sbtv.report.hover import SCRIPT, STYLE

        plotly_js = Markup("")
        if self.n_interactive and self.plotly:
            from plotly.offline import get_plotlyjs

            plotly_js = Markup(get_plotlyjs().replace("</script", "<\\/script"))
        hover = self.n_interactive and not self.plotly
        page = ENV.from_string(PAGE).render(
            title=title, sections=self.sections, plotly_js=plotly_js,
            hover_js=Markup(SCRIPT) if hover else "", hover_css=Markup(STYLE))
        path = path or self.out / "index.html"
        path.write_text(page)
        return path


def escape_strings(obj: Any) -> Any:
    """``obj`` (plotly JSON) with every string HTML-escaped, except :class:`Markup` built by
    :func:`html_text` (whose fields were escaped when it was made, so a tooltip's own
    ``<br>`` stays a line break), and every non-finite number None (plotly draws a gap)."""
    import html

    if isinstance(obj, Markup):  # the template's own markup (html_text): args escaped
        return str(obj)
    if isinstance(obj, str):
        return html.escape(obj)
    if isinstance(obj, dict):
        return {k: escape_strings(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [escape_strings(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(float(obj)) else None
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    return obj


def fmt_cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float | np.floating):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return f"{v:.5g}"
    return str(v)


def csv_cell(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return v


TEX = {"\\": "\\textbackslash{}", "_": "\\_", "%": "\\%", "&": "\\&", "#": "\\#",
        "$": "\\$", "{": "\\{", "}": "\\}", "^": "\\^{}", "~": "\\~{}"}


def tex_text(s: str) -> str:
    """``s`` as LaTeX text (every special character escaped)."""
    return "".join(TEX.get(ch, ch) for ch in s)


def count_points(table: dict[str, Any], column: str, value: str) -> Any:
    """How many of a table's converged points have ``value`` in ``column`` ("-" when the
    column is absent, e.g. a file written before stability was computed, or nothing in it
    was computed)."""
    if not table or column not in table:
        return "-"
    col = np.asarray(table[column], dtype=object)
    ok = np.asarray(table["success"], bool)
    if not np.any(col[ok] != "not computed"):
        return "-"
    return int(np.sum((col == value) & ok))


def provenance(attrs: dict[str, Any]) -> Markup:
    keys = [k for k in sorted(attrs) if k not in ("study_text", "study_resolved", "meta")]
    rows = Markup("").join(html_text("<tr><th>{}</th><td>{}</td></tr>", k, fmt_cell(attrs[k]))
                           for k in keys)
    text = attrs.get("study_text", "")
    return (html_text("<table>{}</table>", rows)
            + (html_text("<h3>Study file</h3><pre>{}</pre>", text) if text else Markup("")))
