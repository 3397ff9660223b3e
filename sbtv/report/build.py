"""Building the HTML report (see package docstring)."""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import jinja2
import numpy as np
from markupsafe import Markup

from sbtv.ratings import steering_word
from sbtv.store.comparison import performance_profile, read_comparison, summary
from sbtv.style import CRITERION_KEY, MARKERS, mode_colours


def _subplots(nrows: int = 1, ncols: int = 1, figsize: tuple[float, float] = (7.5, 5.0)
              ) -> tuple[Any, Any]:
    """A figure and axes without pyplot (no backend is selected or changed: the report
    writes files only, through the figure's own Agg canvas)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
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
</style>
<script>
// every script error is counted on the page (the report test reads it in a browser)
window.addEventListener("error", function (e) {
  var n = Number(document.documentElement.dataset.jsErrors || 0) + 1;
  document.documentElement.dataset.jsErrors = String(n);
  document.documentElement.dataset.jsError = String(e.message);
});
window.addEventListener("load", function () {
  document.documentElement.dataset.plots =
    String(document.querySelectorAll(".js-plotly-plot").length);
});
</script>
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
TABLE = """<table>{% if caption %}<caption>{{ caption }}</caption>{% endif %}<thead><tr>
{%- for c in columns %}<th>{{ c }}</th>{% endfor %}</tr></thead><tbody>
{%- for r in rows %}<tr>{% for v in r %}<td>{{ v }}</td>{% endfor %}</tr>{% endfor -%}
</tbody></table><p class="files"><a href="tables/{{ file }}.csv">CSV</a> ·
<a href="tables/{{ file }}.tex">LaTeX</a></p>"""
FIGURE = """<figure><img src="figures/{{ file }}.png" alt="{{ name }}"><figcaption>
<a href="figures/{{ file }}.svg">SVG</a></figcaption></figure>"""
_ENV = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)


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


class _Report:
    def __init__(self, out: Path) -> None:
        self.out = out
        (out / "figures").mkdir(parents=True, exist_ok=True)
        (out / "tables").mkdir(parents=True, exist_ok=True)
        self.sections: list[dict[str, Any]] = []
        self.n_interactive = 0

    def figure(self, fig: Any, name: str) -> Markup:
        file = safe_name(name)
        fig.tight_layout()
        fig.savefig(self.out / "figures" / f"{file}.png", dpi=110)
        fig.savefig(self.out / "figures" / f"{file}.svg")
        return Markup(_ENV.from_string(FIGURE).render(file=file, name=name))

    def table(self, rows: Sequence[dict[str, Any]], name: str, columns: Sequence[str],
              caption: str = "") -> Markup:
        file = safe_name(name)
        with open(self.out / "tables" / f"{file}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(columns)
            for r in rows:
                w.writerow([_csv(r.get(c)) for c in columns])
        with open(self.out / "tables" / f"{file}.tex", "w") as f:
            f.write("\\begin{tabular}{" + "l" * len(columns) + "}\n\\hline\n")
            f.write(" & ".join(_tex(c) for c in columns) + " \\\\\n\\hline\n")
            for r in rows:
                f.write(" & ".join(_tex(_fmt(r.get(c))) for c in columns) + " \\\\\n")
            f.write("\\hline\n\\end{tabular}\n")
        return Markup(_ENV.from_string(TABLE).render(
            caption=caption, columns=list(columns), file=file,
            rows=[[_fmt(r.get(c)) for c in columns] for r in rows]))

    def section(self, sid: str, title: str, body: Markup | str) -> None:
        """Add a section; a plain-text ``body`` is escaped, Markup goes in as it is."""
        self.sections.append({"id": safe_name(sid), "title": title, "body": body})

    def interactive(self, traces: list[dict[str, Any]], layout: dict[str, Any], name: str
                    ) -> Markup:
        """A figure the reader can hover (plotly.js, inlined once per page: no network at
        view time). ``traces`` and ``layout`` are plotly's JSON; every string in them is
        HTML-escaped, and the JSON is made safe inside a script element."""
        self.n_interactive += 1
        div = f"iplot-{safe_name(name)}-{self.n_interactive}"
        data = json.dumps(_escape_strings(traces), allow_nan=False, default=float)
        lay = json.dumps(_escape_strings(layout), allow_nan=False, default=float)
        js = (f'Plotly.newPlot("{div}", {data}, {lay}, {{"responsive": true}});'
              ).replace("</", "<\\/")
        return Markup(f'<div class="plot" id="{div}"></div><script>{js}</script>')

    def write(self, title: str) -> Path:
        plotly_js = Markup("")
        if self.n_interactive:
            from plotly.offline import get_plotlyjs

            plotly_js = Markup(get_plotlyjs().replace("</script", "<\\/script"))
        page = _ENV.from_string(PAGE).render(title=title, sections=self.sections,
                                             plotly_js=plotly_js)
        path = self.out / "index.html"
        path.write_text(page)
        return path


def _escape_strings(obj: Any) -> Any:
    """``obj`` (plotly JSON) with every string HTML-escaped, except :class:`Markup` built by
    :func:`html_text` (whose fields were escaped when it was made, so a tooltip's own
    ``<br>`` stays a line break), and every non-finite number None (plotly draws a gap)."""
    import html

    if isinstance(obj, Markup):  # the template's own markup (html_text): args escaped
        return str(obj)
    if isinstance(obj, str):
        return html.escape(obj)
    if isinstance(obj, dict):
        return {k: _escape_strings(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_escape_strings(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return float(obj) if math.isfinite(float(obj)) else None
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    return obj


def _interactive_envelopes(rep: _Report, cases: list[Any], name: str, title: str) -> Markup:
    """The envelopes as hoverable lines: case, point, kind, a_x, a_y, border criterion,
    torque difference, rack position and stability of every converged point."""
    traces = []
    colours = mode_colours(list(dict.fromkeys(str(c.attrs.get("mode")) for c in cases)))
    for c in cases:
        e = c.envelope
        ok = np.flatnonzero(np.asarray(e["success"], bool))
        ok = ok[np.argsort(np.asarray(e["ax"])[ok])]
        rack = c.column("envelope", "state", "rack")[ok] * 1e3 if "envelope.state" in \
            c.columns else np.full(ok.size, np.nan)
        stab = np.asarray(e["stability"], dtype=object)[ok] if "stability" in e else \
            np.array(["-"] * ok.size, dtype=object)
        text = [html_text("{}<br>point {} ({})<br>a_x {}, a_y {} m/s²<br>criterion {}<br>"
                          "ΔT {} N m, rack {} mm<br>stability {}", c.label, int(k),
                          e["kind"][k], f"{e['ax'][k]:.3f}", f"{e['ay'][k]:.3f}",
                          e["border"][k] or "none", f"{e['torque_difference'][k]:.1f}",
                          f"{r:.2f}", st)
                for k, r, st in zip(ok, rack, stab, strict=True)]
        traces.append({"type": "scatter", "mode": "lines+markers", "name": c.label,
                       "x": [float(v) for v in np.asarray(e["ax"])[ok]],
                       "y": [float(v) for v in np.asarray(e["ay"])[ok]],
                       "text": text, "hoverinfo": "text",
                       "line": {"color": colours[str(c.attrs.get("mode"))]},
                       "marker": {"size": 5}})
    layout = {"title": {"text": title}, "xaxis": {"title": {"text": "a_x [m/s²]"}},
              "yaxis": {"title": {"text": "a_y [m/s²]"}}, "hovermode": "closest",
              "legend": {"font": {"size": 10}}, "margin": {"t": 40}}
    return rep.interactive(traces, layout, name)


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float | np.floating):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return f"{v:.5g}"
    return str(v)


def _csv(v: Any) -> Any:
    if isinstance(v, float | np.floating):
        return repr(float(v))
    return v


_TEX = {"\\": "\\textbackslash{}", "_": "\\_", "%": "\\%", "&": "\\&", "#": "\\#",
        "$": "\\$", "{": "\\{", "}": "\\}", "^": "\\^{}", "~": "\\~{}"}


def _tex(s: str) -> str:
    """``s`` as LaTeX text (every special character escaped)."""
    return "".join(_TEX.get(ch, ch) for ch in s)


def _criterion_markers(cases: list[Any]) -> dict[str, str]:
    keys: dict[str, str] = {}
    for c in cases:
        for b in c.envelope.get("border", []):
            keys.setdefault(b or "none", MARKERS[len(keys) % len(MARKERS)])
    return keys


def short_labels(cases: list[Any]) -> list[str]:
    """Labels naming only what differs between ``cases`` (mode, speed, mu, slip limits, the
    grid parameters that vary), in study order; the full labels are in the cases table."""
    def parts(c: Any) -> dict[str, str]:
        a = c.attrs
        ov = _overrides(c)
        return {"mode": str(a.get("mode")), "speed": f"{a.get('speed_kph'):g} km/h",
                "mu": f"mu {a.get('mu'):g}", "slip": str(a.get("slip_limits")),
                **{k: f"{k.rsplit('.', 1)[-1]}={v:g}" if isinstance(v, int | float)
                   else f"{k}={v}" for k, v in ov.items()}}
    ps = [parts(c) for c in cases]
    keys = list(dict.fromkeys(k for p in ps for k in p))
    varied = [k for k in keys if len({p.get(k) for p in ps}) > 1] or ["mode"]
    return [", ".join(p[k] for k in varied if k in p) for p in ps]


CRITERIA_UP_TO = 4
"""Most cases in one static g-g figure whose points are marked by criterion (beyond, the
lines alone; the interactive figure shows every point's criterion on hover)."""


def _envelope_figure(rep: _Report, cases: list[Any], name: str, title: str) -> Markup:
    """g-g overlay of a few cases (study order, the first thick: the base), every point
    marked by its border criterion, unstable and failed points marked; short labels."""
    fig, ax = _subplots(figsize=(7.5, 5.5))
    markers = _criterion_markers(cases)
    seen: set[str] = set()
    labels = short_labels(cases)
    for n, c in enumerate(cases):
        e = c.envelope
        if not e:
            continue
        ok = np.asarray(e["success"], bool)
        order = np.argsort(e["ax"][ok])
        a = c.attrs
        pi = float(a.get("performance_index", float("nan")))
        lab = f"{labels[n]}{' (base)' if n == 0 and len(cases) > 1 else ''}: " \
              + (f"PI={pi:.1f}, " if math.isfinite(pi) else "") \
              + f"PI_acc={a.get('performance_index_acc', float('nan')):.1f}"
        line, = ax.plot(e["ax"][ok][order], e["ay"][ok][order], "-",
                        lw=2.6 if n == 0 and len(cases) > 1 else 1.2, label=lab)
        for x, y, b in zip(e["ax"][ok], e["ay"][ok], np.asarray(e["border"])[ok], strict=True):
            if len(cases) > CRITERIA_UP_TO:
                break  # many lines: the criteria are in the hover figure and per mode
            key = b or "none"
            ax.plot(x, y, markers[key], color=line.get_color(), mfc="none", ms=6,
                    label=f"criterion {key}" if key not in seen else None)
            seen.add(key)
        if "stability" in e:
            unstable = ok & (np.asarray(e["stability"], dtype=object) == "unstable")
            if unstable.any():
                ax.plot(e["ax"][unstable], e["ay"][unstable], "^", color="crimson", ms=9,
                        mfc="crimson", alpha=0.6,
                        label="unstable point" if "unstable" not in seen else None)
                seen.add("unstable")
        bad = ~ok
        if bad.any():
            xt = np.where(np.isfinite(e["ax_target"][bad]), e["ax_target"][bad], e["ax"][bad])
            ax.plot(xt, np.zeros(bad.sum()), "x", color="red", ms=9,
                    label="failed point" if "failed" not in seen else None)
            seen.add("failed")
    ax.set_xlabel("a_x [m/s²]")
    ax.set_ylabel("a_y [m/s²]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    return rep.figure(fig, name)


def _overlay_figure(rep: _Report, cases: list[Any], name: str, title: str) -> Markup:
    """Envelopes of a few cases as lines labelled by their mode (architecture) and PI, the
    unstable points marked, the legend inside (a comparison, not a point-by-point view:
    the border criteria are in the per-mode figures)."""
    fig, ax = _subplots(figsize=(7.5, 5.5))
    seen = False
    colours = mode_colours(list(dict.fromkeys(str(c.attrs.get("mode")) for c in cases)))
    for c in cases:
        e = c.envelope
        ok = np.asarray(e["success"], bool)
        order = np.argsort(e["ax"][ok])
        a = c.attrs
        line, = ax.plot(e["ax"][ok][order], e["ay"][ok][order], "-", lw=1.6,
                        color=colours[str(a.get("mode"))],
                        label=f"{a.get('mode')}: PI {a.get('performance_index', float('nan')):.1f}")
        if "stability" in e:
            bad = ok & (np.asarray(e["stability"], dtype=object) == "unstable")
            if bad.any():
                ax.plot(e["ax"][bad], e["ay"][bad], "^", color=line.get_color(), ms=5)
                seen = True
    if seen:  # one grey legend entry for the markers of every colour
        ax.plot([], [], "^", color="grey", ms=5,
                label="unstable point (free racks, ΔT held; held racks held)")
    ax.set_xlabel("a_x [m/s²]")
    ax.set_ylabel("a_y [m/s²]")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="lower center")
    return rep.figure(fig, name)


def _steering_figure(rep: _Report, cases: list[Any], name: str) -> Markup:
    fig, ax = _subplots(figsize=(7.5, 5))
    for c in cases:
        s = c.steering
        ok = np.asarray(s["success"], bool)
        a = c.attrs
        si = a.get("steering_index", float("nan"))
        vc = a.get("critical_speed", float("nan"))
        lab = f"{c.label}: SI={si:.4g} rad/(m/s²) ({steering_word(si)})"
        if isinstance(vc, float) and math.isfinite(vc):
            lab += f", v_crit={vc * 3.6:.0f} km/h"
        line, = ax.plot(s["ay"][ok], np.degrees(s["slip_angle_difference"][ok]), "o-", ms=3,
                        label=lab)
        lo, hi = a.get("fit_ay_min", float("nan")), a.get("fit_ay_max", float("nan"))
        if all(isinstance(v, float) and math.isfinite(v) for v in (lo, hi, si)):
            xs = np.linspace(lo, hi, 5)
            ax.plot(xs, np.degrees(a.get("fit_intercept", 0.0) + si * xs), "--", lw=2,
                    color=line.get_color(), alpha=0.6)
    ax.set_xlabel("a_y [m/s²]")
    ax.set_ylabel("α_f − α_r [deg]")
    ax.set_title("Steering characteristic (dashed: SI fit over its range)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return rep.figure(fig, name)


def _xy_figure(rep: _Report, cases: list[Any], name: str, x: str, y: str, xl: str, yl: str,
               title: str, yscale: float = 1.0) -> Markup:
    fig, ax = _subplots(figsize=(7.5, 5))
    for c in cases:
        e = c.envelope
        ok = np.asarray(e["success"], bool)
        xs = e[x][ok] if x in e else c.column("envelope", "state", x)[ok]
        ys = e[y][ok] if y in e else c.column("envelope", "state", y)[ok]
        ax.plot(xs, ys * yscale, "o", ms=4, label=c.label)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return rep.figure(fig, name)


def _tornado(rep: _Report, rows: list[dict[str, Any]], name: str, metric: str,
             colours: dict[str, str]) -> Markup:
    """Elasticities of one metric per parameter, a bar per mode in the modes' colours."""
    sel = [r for r in rows if r["metric"] == metric and np.isfinite(r["elasticity"])]
    if not sel:
        return html_text("<p>{}: no finite elasticity (see the table's notes).</p>", metric)
    modes = list(dict.fromkeys(str(r["mode"]) for r in sel))
    params = sorted({r["parameter"] for r in sel},
                    key=lambda p: -max(abs(r["elasticity"]) for r in sel if r["parameter"] == p))
    fig, ax = _subplots(figsize=(7.5, 0.45 * len(params) + 1.5))
    h = 0.8 / max(1, len(modes))
    for k, m in enumerate(modes):
        vals = [next((r["elasticity"] for r in sel if r["parameter"] == p and r["mode"] == m),
                     0.0) for p in params]
        ax.barh(np.arange(len(params)) + k * h, vals, height=h, label=m, color=colours[m])
    ax.set_yticks(np.arange(len(params)) + 0.4 - h / 2)
    ax.set_yticklabels(params, fontsize=8)
    ax.invert_yaxis()
    ax.axvline(0, color="k", lw=0.8)
    ax.set_xlabel(f"elasticity of {metric}: (d{metric}/{metric}) / (dp/p)")
    ax.set_title(f"Sensitivity of {_METRIC_NAMES.get(metric, metric)}")
    ax.legend(fontsize=8)
    return rep.figure(fig, name)


_METRIC_NAMES = {"pi": "PI", "pi_acc": "PI_acc", "ay_max": "a_y,max", "si": "SI"}
_METRIC_UNITS = {"pi": "(m/s²)²", "pi_acc": "(m/s²)²", "ay_max": "m/s²", "si": "rad/(m/s²)"}


def _sensitivity_pivot(rep: _Report, name: str, rows: list[dict[str, Any]]) -> Markup:
    """Parameter x metric: elasticity and derivative (metric unit per parameter unit) per
    parameter, mode and operating point, sorted by the largest |elasticity|."""
    metrics = list(dict.fromkeys(str(r["metric"]) for r in rows))
    table: dict[tuple[Any, ...], dict[str, Any]] = {}
    for r in rows:
        key = (r["parameter"], r["mode"], r["speed_kph"], r["mu"])
        row = table.setdefault(key, {"parameter": r["parameter"], "unit": r["unit"],
                                     "mode": r["mode"], "speed_kph": r["speed_kph"],
                                     "mu": r["mu"], "base_value": r["base_value"]})
        row[f"e_{r['metric']}"] = r["elasticity"]
        row[f"d_{r['metric']}"] = r["derivative"]
    out = sorted(table.values(), key=lambda row: -max(
        [abs(v) for k, v in row.items() if k.startswith("e_") and np.isfinite(v)] or [0.0]))
    cols = ["parameter", "unit", "mode", "speed_kph", "mu", "base_value",
            *[f"e_{m}" for m in metrics], *[f"d_{m}" for m in metrics]]
    units = "; ".join(f"d_{m} in {_METRIC_UNITS.get(m, '')} per parameter unit"
                      for m in metrics)
    return rep.table(out, f"sensitivity_{name}_pivot", cols, html_text(
        "Parameter × metric, sorted by the largest |elasticity|: e_<metric> the elasticity "
        "(% of the metric per % of the parameter, -), {}.", units))


def _optimisation(rep: _Report, name: str, rec: dict[str, Any]) -> Markup:
    """The result as a table (method, optimum per parameter with unit and bounds,
    objective before and after, evaluations, time) and the history, labelled."""
    a = rec["attrs"]
    spec = json.loads(a["spec"])
    obj = _METRIC_NAMES.get(spec.get("objective"), spec.get("objective"))
    unit = _METRIC_UNITS.get(spec.get("objective"), "")
    opt = json.loads(a.get("optimum") or "{}")
    h = rec.get("history", {})
    times = h.get("wall_time")
    rows = [{"item": "method", "value": spec.get("method")},
            {"item": "case", "value": f"{spec.get('mode')}, {spec.get('speed_kph'):g} km/h, "
                                      f"mu {spec.get('mu'):g}"},
            {"item": f"objective {obj} before [{unit}]", "value": a.get("initial_value")},
            {"item": f"objective {obj} after [{unit}]", "value": a.get("value")},
            {"item": "evaluations", "value": len(h.get("value", []))},
            {"item": "time [s]", "value": float(np.nansum(times)) if times is not None
             else "not recorded"},
            {"item": "outcome", "value": str(a.get("message", "interrupted"))}]
    for p, (lo, hi) in spec.get("parameters", {}).items():
        rows.append({"item": f"{p} (bounds [{lo:g}, {hi:g}] SI)", "value": opt.get(p, "-")})
    body = rep.table(rows, f"optimisation_{name}_result", ["item", "value"],
                     html_text("Optimisation {}: maximise {}", name, obj))
    if h:
        fig, ax = _subplots(1, 2, figsize=(10, 4))
        ax[0].plot(h["value"], "o-")
        ax[0].set_xlabel("evaluation")
        ax[0].set_ylabel(f"{obj} [{unit}]")
        ax[0].set_title(f"objective: {obj} ({spec.get('method')})")
        ax[0].grid(True, alpha=0.3)
        for j, c in enumerate(rec["columns"]):
            ax[1].plot(h["parameters"][:, j], "o-", label=c)
        ax[1].set_xlabel("evaluation")
        ax[1].set_ylabel("parameter value (SI)")
        ax[1].set_title("parameters")
        ax[1].legend(fontsize=7)
        ax[1].grid(True, alpha=0.3)
        body += rep.figure(fig, f"optimisation_{name}")
        hist_rows = [{"evaluation": k, "value": float(h["value"][k]),
                      **{c: float(h["parameters"][k, j]) for j, c in
                         enumerate(rec["columns"])}} for k in range(len(h["value"]))]
        body += rep.table(hist_rows, f"optimisation_{name}",
                          ["evaluation", "value", *rec["columns"]], f"history ({obj})")
    return body


_SWEEP_METRICS = (("performance_index", "PI [(m/s²)²]"),
                  ("performance_index_acc", "PI_acc [(m/s²)²]"),
                  ("ay_max", "a_y,max [m/s²]"), ("steering_index", "SI [rad/(m/s²)]"))
MAX_LINES = 8
"""Most lines of one sweep figure (more are left out, with a note)."""


def _overrides(c: Any) -> dict[str, Any]:
    ov = c.attrs.get("overrides") or "{}"
    return json.loads(ov) if isinstance(ov, str) else dict(ov)


def _sweeps(rep: _Report, cases: list[Any]) -> None:
    """1-D sweeps (a grid parameter, the speed or mu with >= 3 values) as line plots of PI,
    PI_acc, a_y,max and SI, one line per combination of the other inputs; a 2-D grid as a
    heat map of PI (or PI_acc) per mode and operating point with its optimum marked."""
    grid = [c for c in cases if c.attrs.get("kind") == "grid"]
    if len(grid) < 3:
        return
    ovs = [_overrides(c) for c in grid]
    keys = sorted({k for o in ovs for k in o})
    varied = [k for k in keys if len({json.dumps(o.get(k)) for o in ovs}) > 1]
    axes = [(k, f"{k}") for k in varied]
    for k, lab in (("speed_kph", "speed [km/h]"), ("mu", "mu [-]")):
        if len({c.attrs.get(k) for c in grid}) >= 3:
            axes.append((k, lab))
    body = Markup("")
    main = "performance_index_acc" if any(c.attrs.get("accelerating_only") for c in grid) \
        else "performance_index"
    if len(varied) == 2:
        body += _heat_maps(rep, grid, varied, main)
    for k, lab in axes if len(varied) != 2 else axes[2:]:
        def x_of(c: Any, k: str = k) -> float:
            return float(_overrides(c)[k]) if k in varied else float(c.attrs.get(k))

        def rest(c: Any, k: str = k) -> str:
            other = {**_overrides(c), "mode": c.attrs.get("mode"),
                     "speed_kph": c.attrs.get("speed_kph"), "mu": c.attrs.get("mu"),
                     "slip": c.attrs.get("slip_limits")}
            other.pop(k, None)
            return ", ".join(f"{n}={v:g}" if isinstance(v, float) else f"{n}={v}"
                             for n, v in other.items() if n not in varied or n == k)
        lines: dict[str, list[Any]] = {}
        for c in grid:
            lines.setdefault(rest(c), []).append(c)
        shown = list(lines.items())[:MAX_LINES]
        fig, axs = _subplots(2, 2, figsize=(11, 7.5))
        for ax, (metric, ylab) in zip(axs.ravel(), _SWEEP_METRICS, strict=True):
            drawn = False
            for label, cs in shown:
                cs = sorted(cs, key=x_of)
                ys = [float(c.attrs.get(metric, float("nan"))) for c in cs]
                drawn |= any(math.isfinite(y) for y in ys)
                ax.plot([x_of(c) for c in cs], ys, "o-", ms=4, label=label)
            if not drawn:
                ax.text(0.5, 0.5, "not computed in this study", ha="center",
                        transform=ax.transAxes, color="grey")
            ax.set_xlabel(lab)
            ax.set_ylabel(ylab)
            ax.grid(True, alpha=0.3)
        axs[0, 0].legend(fontsize=7)
        fig.suptitle(f"Sweep over {lab}")
        if len(lines) > MAX_LINES:
            body += html_text("<p>Sweep over {}: the first {} of {} lines (study order).</p>",
                              lab, MAX_LINES, len(lines))
        body += rep.figure(fig, f"sweep_{k.replace('.', '_')}")
    if body:
        rep.section("sweeps", "Sweeps and scans", body)


def _heat_maps(rep: _Report, grid: list[Any], varied: list[str], metric: str) -> Markup:
    """PI (``metric``) over a 2-D parameter grid, one map per mode and operating point (the
    first four), the best grid point marked."""
    kx, ky = varied
    groups: dict[str, list[Any]] = {}
    for c in grid:
        a = c.attrs
        groups.setdefault(f"{a.get('mode')}, {a.get('speed_kph'):g} km/h, mu {a.get('mu'):g}",
                          []).append(c)
    body = Markup("")
    for k, (label, cs) in enumerate(list(groups.items())[:4]):
        xs = sorted({float(_overrides(c)[kx]) for c in cs})
        ys = sorted({float(_overrides(c)[ky]) for c in cs})
        z = np.full((len(ys), len(xs)), np.nan)
        for c in cs:
            o = _overrides(c)
            z[ys.index(float(o[ky])), xs.index(float(o[kx]))] = float(
                c.attrs.get(metric, float("nan")))
        fig, ax = _subplots(figsize=(7.0, 5.5))
        mesh = ax.pcolormesh(xs, ys, z, shading="nearest", cmap="viridis")
        name = "PI_acc" if metric.endswith("_acc") else "PI"
        fig.colorbar(mesh, ax=ax, label=f"{name} [(m/s²)²]")
        if np.isfinite(z).any():
            j, i = np.unravel_index(np.nanargmax(z), z.shape)
            ax.plot(xs[i], ys[j], "r*", ms=16, label=f"best: {z[j, i]:.2f}")
            ax.legend(fontsize=8)
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        ax.set_title(f"{name} over the grid: {label}")
        body += rep.figure(fig, f"heatmap_{k}")
    if len(groups) > 4:
        body += html_text("<p>Heat maps: the first 4 of {} (mode, operating point) groups.</p>",
                          len(groups))
    return body


def _provenance(attrs: dict[str, Any]) -> Markup:
    keys = [k for k in sorted(attrs) if k not in ("study_text", "study_resolved", "meta")]
    rows = Markup("").join(html_text("<tr><th>{}</th><td>{}</td></tr>", k, _fmt(attrs[k]))
                           for k in keys)
    text = attrs.get("study_text", "")
    return (html_text("<table>{}</table>", rows)
            + (html_text("<h3>Study file</h3><pre>{}</pre>", text) if text else Markup("")))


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
    rep = _Report(out)
    if kind == "solver_comparison":
        _comparison_report(rep, path)
        return rep.write(f"Solver comparison — {path.name}")
    from sbtv.store import open_results

    res = open_results(path)
    cases = list(res.cases.values())
    _study_report(rep, res, cases)
    return rep.write(f"sbtv report — {res.attrs.get('study_name', path.stem)}")


def _case_rows(cases: list[Any]) -> list[dict[str, Any]]:
    rows = []
    for c in cases:
        a = c.attrs
        vc = a.get("critical_speed", float("nan"))
        rows.append({"case": c.label, "kind": a.get("kind"), "mode": a.get("mode"),
                     "speed_kph": a.get("speed_kph"), "mu": a.get("mu"),
                     "PI": a.get("performance_index"), "PI_acc": a.get("performance_index_acc"),
                     "ay_max": a.get("ay_max"), "SI": a.get("steering_index"),
                     "SI_word": (steering_word(a.get("steering_index", float("nan")))
                                 if c.steering else "-"),
                     "v_crit_kph": vc * 3.6 if isinstance(vc, float) else vc,
                     "points": a.get("n_points"), "failed_points": a.get("n_failed"),
                     "unstable_points": _count(c.envelope, "stability", "unstable"),
                     "unstable_closed": _count(c.envelope, "stability_closed", "unstable"),
                     "status": a.get("status"), "case_id": c.case_id})
    return rows


def _count(table: dict[str, Any], column: str, value: str) -> Any:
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


_BUILTIN_ARCH = {
    "sbw": "the powertrain axle steered by wire, equal torques (thesis)",
    "sbtv": "the powertrain axle steered by its torque difference (thesis)",
    "combined": "the powertrain axle: rack actuator and torque difference (thesis 8.4)",
    "vehicle": "the vehicle file's [architecture]",
}


def _architecture_text(attrs: dict[str, Any]) -> str:
    """A case's architecture in words (as the case stored it, else a thesis mode's)."""
    text = str(attrs.get("architecture_text") or "")
    mode = str(attrs.get("mode"))
    return text or _BUILTIN_ARCH.get(mode, mode)


def _study_order(res: Any) -> list[str]:
    """Case ids in the order the study file declares them."""
    try:
        return [c["id"] for c in json.loads(res.attrs.get("study_resolved", "{}"))["cases"]]
    except (KeyError, TypeError, ValueError):
        return []


def _change(attrs: dict[str, Any], base: Any, key: str) -> float:
    """``attrs[key]`` against the base case's, in % (NaN without a base or a value)."""
    if base is None:
        return float("nan")
    b = float(base.attrs.get(key, float("nan")))
    return (float(attrs.get(key, float("nan"))) / b - 1) * 100 if b else float("nan")


def _wheelbase(attrs: dict[str, Any]) -> float | None:
    """The wheelbase (m) of a case's vehicle as the case stored it (None in older files)."""
    wb = attrs.get("wheelbase")
    return float(wb) if isinstance(wb, int | float) and np.isfinite(wb) else None


MAX_OVERLAYS = 6
"""Most operating points whose architectures are overlaid in the comparison."""


def _architecture_ranking(rep: _Report, cases: list[Any]) -> None:
    """The architectures (modes) of each operating point ranked by PI in one table, with
    their change against SbW (else the study's first architecture), SI, stability and
    status, and their envelopes overlaid (a section of a study with more than one mode);
    ``cases`` in study order."""
    cases = [c for c in cases if c.attrs.get("kind") == "grid"]
    modes = list(dict.fromkeys(str(c.attrs.get("mode")) for c in cases))
    if len(modes) < 2:
        return
    if "sbw" in modes:  # the thesis' reference: every other mode against SbW
        modes.remove("sbw")
        modes.insert(0, "sbw")
    groups: dict[str, list[Any]] = {}
    for c in cases:
        a = c.attrs
        key = (f"{a.get('speed_kph'):g} km/h, mu {a.get('mu'):g}, {a.get('slip_limits')}, "
               f"{a.get('overrides')}")
        groups.setdefault(key, []).append(c)
    rows = []
    for key, cs in groups.items():
        base = next((c for c in cs if c.attrs.get("mode") == modes[0]), None)
        ranked = sorted(cs, key=lambda c: -np.nan_to_num(
            float(c.attrs.get("performance_index", float("nan"))), nan=-np.inf))
        for rank, c in enumerate(ranked, 1):
            a = c.attrs
            si = float(a.get("steering_index", float("nan")))
            v = float(a.get("speed_kph", float("nan"))) / 3.6
            wb = _wheelbase(a)
            note = ""
            if wb is not None and np.isfinite(si) and abs(si + wb / v**2) < 2e-5:
                note = "rack centred: the yaw comes from torque vectoring (SI = -l/v²)"
            rows.append({
                "operating_point": key.split(", {")[0], "rank": rank,
                "architecture": a.get("mode"), "description": _architecture_text(a),
                "PI": a.get("performance_index"),
                "dPI_%": _change(a, base, "performance_index"),
                "PI_acc": a.get("performance_index_acc"),
                "dPI_acc_%": _change(a, base, "performance_index_acc"),
                "ay_max": a.get("ay_max"),
                "ay_max_ratio": (float(a.get("ay_max", float("nan")))
                                 / float(base.attrs.get("ay_max", float("nan"))))
                if base is not None else float("nan"),
                "SI": si, "SI_word": steering_word(si) if c.steering else "-",
                "v_crit_kph": float(a.get("critical_speed", float("nan"))) * 3.6,
                "SI_note": note,
                "unstable_points": _count(c.envelope, "stability", "unstable"),
                "unstable_closed": _count(c.envelope, "stability_closed", "unstable"),
                "points": a.get("n_points"), "status": a.get("status")})
    cols = ["operating_point", "rank", "architecture", "PI", "dPI_%", "PI_acc", "dPI_acc_%",
            "ay_max", "ay_max_ratio", "SI", "SI_word", "v_crit_kph", "SI_note",
            "unstable_points", "unstable_closed", "points", "status"]
    if not any(r["SI_note"] for r in rows):
        cols.remove("SI_note")
    described = {str(r["architecture"]): str(r["description"]) for r in rows}
    body = rep.table(rows, "architectures", cols, html_text(
        "Ranked by PI per operating point; dPI %, dPI_acc %, a_y,max ratio: against {} at the "
        "same point. PI, PI_acc in (m/s²)², a_y,max in m/s², SI in rad/(m/s²), v_crit in km/h "
        "(oversteer only). Unstable points: "
        "converged points with an eigenvalue of real part ≥ 1e-3 1/s, with every rack the "
        "torque difference steers free (ΔT held), the others held; _closed: with the "
        "stated ΔT loop on each free rack.", modes[0]))
    body += rep.table([{"architecture": k, "what it is": v} for k, v in described.items()],
                      "architectures_described", ["architecture", "what it is"],
                      "The modes and architectures")
    if len(groups) > MAX_OVERLAYS:
        body += html_text("<p>Overlays: the first {} of {} operating points (study order); "
                          "the table has them all.</p>", MAX_OVERLAYS, len(groups))
    for k, (key, cs) in enumerate(list(groups.items())[:MAX_OVERLAYS]):
        done = [c for c in cs if c.attrs.get("status") in ("ok", "partial", "warning")
                and c.envelope]
        if not done:
            continue
        shown = done[:8]
        if len(done) > 8:
            body += html_text("<p>{}: the first 8 of {} architectures.</p>", key, len(done))
        body += _overlay_figure(rep, shown, f"architectures_{k}",
                                f"Modes and architectures at {key.split(', {')[0]}")
    rep.section("comparison", f"Comparison: modes and architectures against {modes[0]}",
                body)


def _study_report(rep: _Report, res: Any, cases: list[Any]) -> None:
    order = {cid: k for k, cid in enumerate(_study_order(res))}
    cases = sorted(cases, key=lambda c: order.get(c.case_id, len(order)))  # study order
    _architecture_ranking(rep, cases)
    cols = ["case", "kind", "mode", "speed_kph", "mu", "PI", "PI_acc", "ay_max", "SI",
            "v_crit_kph", "points", "failed_points", "unstable_points", "unstable_closed",
            "status"]
    rep.section("cases", "Cases and ratings",
                rep.table(_case_rows(cases), "cases", cols,
                          "PI, PI_acc in (m/s²)², a_y,max in m/s², SI in rad/(m/s²); "
                          "unstable points: converged envelope points whose linearised "
                          "motion has an eigenvalue with real part ≥ 1e-3 1/s (SbW: rack "
                          "held; SbTV, combined: rack free with ΔT held; _closed: with the "
                          "stated ΔT loop on rack position)"))
    ok = [c for c in cases if c.attrs.get("status") == "ok" and c.envelope]
    _sweeps(rep, cases)
    # g-g envelopes: overlay by mode when few cases, otherwise one figure per mode
    body = html_text("<p class=\"key\">{}</p>", CRITERION_KEY)
    modes = list(dict.fromkeys(str(c.attrs.get("mode")) for c in ok))
    groups = {"all": ok} if len(ok) <= 8 else {
        m: [c for c in ok if c.attrs.get("mode") == m] for m in modes}
    for g, cs in groups.items():
        if len(cs) > MAX_LINES:
            cs = cs[:MAX_LINES]
            body += html_text("<p>{}: the first {} cases of {} in study order (the cases "
                              "table has them all; a sweep or scan is in its own section)."
                              "</p>", g, MAX_LINES,
                              len([c for c in ok if g == "all" or c.attrs.get("mode") == g]))
        body += _interactive_envelopes(rep, cs, f"ienvelope_{g}",
                                       f"Performance envelopes ({g}): hover a point")
        body += _envelope_figure(rep, cs, f"envelope_{g}", f"Performance envelopes ({g})")
    rep.section("envelopes", "g-g envelopes with border criteria", body or "none")
    st = [c for c in ok if c.steering]
    if st:
        rep.section("steering", "Steering characteristics",
                    _steering_figure(rep, st[:12], "steering"))
    if ok:
        sel = ok[:12]
        body = _xy_figure(rep, sel, "torque_difference", "ay", "torque_difference",
                          "a_y [m/s²]", "Δtrq (right − left) [N m]",
                          "Torque-difference demand (thesis fig. 7.2)")
        body += _xy_figure(rep, sel, "rack_position", "ax", "rack", "a_x [m/s²]",
                           "rack position [mm]", "Rack position over a_x (thesis fig. 7.4)",
                           yscale=1e3)
        rep.section("demand", "Torque-difference demand and rack position", body)
        withstab = [c for c in sel if "max_real_eigenvalue" in c.envelope]
        if withstab:
            body = _xy_figure(rep, withstab, "stability_max_real", "ax", "max_real_eigenvalue",
                              "a_x [m/s²]", "largest real part of the eigenvalues [1/s]",
                              "Point stability (> 0: unstable)")
            body += _xy_figure(rep, withstab, "rack_stiffness", "ax", "rack_stiffness",
                               "a_x [m/s²]", "rack self-centring stiffness dQ_u/du [kN/m]",
                               "Frozen rack stiffness: < 0 self-centres", yscale=1e-3)
            rep.section("stability", "Point stability and rack self-centring", body)
    for name, rows in res.sensitivity.items():
        if not rows:
            continue
        body = _sensitivity_pivot(rep, name, rows)
        cols = ["parameter", "unit", "mode", "metric", "base_value", "step", "value",
                "difference", "difference_percent", "elasticity", "method"]
        body += rep.table(rows, f"sensitivity_{name}", cols, f"All rows of {name}")
        colours = mode_colours(list(dict.fromkeys(str(r["mode"]) for r in rows)))
        for metric in dict.fromkeys(str(r["metric"]) for r in rows):
            body += _tornado(rep, rows, f"tornado_{name}_{metric}", metric, colours)
        rep.section(f"sens_{name}", f"Sensitivity: {name}", body)
    for name, rec in res.optimisation.items():
        rep.section(f"opt_{name}", f"Optimisation: {name}", _optimisation(rep, name, rec))
    fails = []
    for c in cases:
        if c.attrs.get("status") != "ok":
            fails.append({"case": c.label, "point": "(whole case)", "kind": "",
                          "ax_target": None, "status": "failed",
                          "message": str(c.attrs.get("error", ""))[-300:]})
        for part in ("envelope", "steering"):
            tab = getattr(c, part)
            if not tab:
                continue
            for k in np.flatnonzero(~np.asarray(tab["success"], bool)):
                fails.append({"case": c.label, "point": f"{part}[{k}]",
                              "kind": str(tab["kind"][k]), "ax_target": float(tab["ax_target"][k]),
                              "status": str(tab["status"][k]), "message": str(tab["message"][k])})
    rep.section("failures", f"Failed points and cases ({len(fails)})",
                rep.table(fails, "failures", ["case", "point", "kind", "ax_target", "status",
                                              "message"]) if fails else
                "Every point and case converged.")
    rep.section("provenance", "Provenance", _provenance(res.attrs))


def _comparison_report(rep: _Report, path: Path) -> None:

    rows, attrs = read_comparison(path)
    s = summary(rows)
    cols = ["solver", "regime", "points", "solved", "success_rate", "sgm_time", "median_time",
            "p90_time", "median_ratio_vs_ipopt", "median_iterations"]
    rep.section("summary", "Success rates and times",
                rep.table(s, "solver_summary", cols, "times in s; sgm = shifted geometric "
                          "mean (shift 1 ms)"))
    taus = np.logspace(0, 2, 60)
    body = Markup("")
    for regime in sorted({r["regime"] for r in rows}):
        prof = performance_profile(rows, regime, taus)
        fig, ax = _subplots(figsize=(6.5, 4.5))
        for solver, v in prof.items():
            ax.step(taus, v, where="post", label=solver)
        ax.set_xscale("log")
        ax.set_xlabel("τ (time / best time)")
        ax.set_ylabel("fraction of points solved within τ")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"Dolan–Moré performance profile ({regime})")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
        body += rep.figure(fig, f"profile_{regime}")
    rep.section("profiles", "Performance profiles", body)
    by_point: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        by_point.setdefault((r["point_id"], r["regime"]), []).append(r)
    dis = []
    for (pid, regime), rs in sorted(by_point.items()):
        if len({r["success"] for r in rs}) > 1 or not any(r["success"] for r in rs):
            for r in rs:
                if not r["success"]:
                    dis.append({"point": pid, "regime": regime, "solver": r["solver"],
                                "kind": r["kind"], "ax_target": r["ax_target"],
                                "reason": r["reason"]})
    rep.section("disagreements", f"Points where solvers disagree or fail ({len(dis)})",
                rep.table(dis, "solver_disagreements", ["point", "regime", "solver", "kind",
                                                        "ax_target", "reason"])
                if dis else "All solvers solved every point.")
    rep.section("provenance", "Provenance", _provenance(attrs))
