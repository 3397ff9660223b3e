"""The report's own hoverable figure: lines with point markers drawn as SVG by a few lines of
JavaScript, each point's tooltip on hover. 6 kB on the page instead of plotly.js's 4.8 MB
(``sbtv report --plotly`` keeps plotly), so a report stays small and can be sent as one
file.

A figure is a ``<div class="hplot">`` holding its data as JSON in a
``<script type="application/json">`` element: ``{"title", "xlabel", "ylabel", "traces":
[{"name", "colour", "dash", "x": [...], "y": [...], "tips": [[line, ...], ...]}]}``. Every
string reaches the page as text (``textContent``), never as markup, so nothing in a user's
label can inject HTML; the JSON holds no ``<``, ``>`` or ``&`` (escaped as ``\u003c`` ...),
so it cannot close its script element.
"""

from __future__ import annotations

import json
import math
from typing import Any

DASHES = {"solid": "", "dash": "6,4", "dot": "2,3", "dashdot": "6,3,2,3"}
"""SVG stroke-dasharray per line style name."""

SCRIPT = r"""
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var DASH = __DASHES__;
  function el(tag, attrs, parent) {
    var e = document.createElementNS(NS, tag);
    for (var k in attrs) { e.setAttribute(k, attrs[k]); }
    if (parent) { parent.appendChild(e); }
    return e;
  }
  function text(parent, x, y, s, attrs) {
    var t = el("text", Object.assign({x: x, y: y}, attrs || {}), parent);
    t.textContent = s;
    return t;
  }
  function ticks(lo, hi) {
    var span = hi - lo, raw = span / 6, mag = Math.pow(10, Math.floor(Math.log10(raw)));
    var step = [1, 2, 2.5, 5, 10].map(function (f) { return f * mag; })
      .find(function (s) { return span / s <= 7; });
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) {
      out.push(Math.abs(v) < 1e-12 * span ? 0 : v);
    }
    return out;
  }
  function draw(div) {
    var fig = JSON.parse(div.querySelector("script[type='application/json']").textContent);
    var W = 960, H = 540, L = 60, R = 250, T = 34, B = 48, pw = W - L - R, ph = H - T - B;
    var xs = [], ys = [];
    fig.traces.forEach(function (t) {
      t.x.forEach(function (v, i) {
        if (v !== null && t.y[i] !== null) { xs.push(v); ys.push(t.y[i]); }
      });
    });
    if (!xs.length) { return; }
    var x0 = Math.min.apply(null, xs), x1 = Math.max.apply(null, xs);
    var y0 = Math.min.apply(null, ys), y1 = Math.max.apply(null, ys);
    var px = 0.04 * ((x1 - x0) || 1), py = 0.05 * ((y1 - y0) || 1);
    x0 -= px; x1 += px; y0 -= py; y1 += py;
    function sx(v) { return L + (v - x0) / (x1 - x0) * pw; }
    function sy(v) { return T + (y1 - v) / (y1 - y0) * ph; }
    var svg = el("svg", {viewBox: "0 0 " + W + " " + H, width: "100%",
                         "font-family": "sans-serif", "font-size": 12}, div);
    ticks(x0, x1).forEach(function (v) {
      el("line", {x1: sx(v), x2: sx(v), y1: T, y2: T + ph, stroke: "#e3e3e3"}, svg);
      text(svg, sx(v), T + ph + 16, String(+v.toPrecision(6)), {"text-anchor": "middle"});
    });
    ticks(y0, y1).forEach(function (v) {
      el("line", {x1: L, x2: L + pw, y1: sy(v), y2: sy(v), stroke: "#e3e3e3"}, svg);
      text(svg, L - 6, sy(v) + 4, String(+v.toPrecision(6)), {"text-anchor": "end"});
    });
    el("rect", {x: L, y: T, width: pw, height: ph, fill: "none", stroke: "#888"}, svg);
    text(svg, L + pw / 2, H - 10, fig.xlabel, {"text-anchor": "middle"});
    text(svg, 16, T + ph / 2, fig.ylabel,
         {"text-anchor": "middle", transform: "rotate(-90 16 " + (T + ph / 2) + ")"});
    text(svg, L + pw / 2, 20, fig.title, {"text-anchor": "middle", "font-size": 14});
    var tip = document.createElement("div");
    tip.className = "tip";
    tip.style.display = "none";
    div.appendChild(tip);
    fig.traces.forEach(function (t, k) {
      var pts = [];
      function line() {  // a missing point (null) ends a segment: a gap, never bridged
        if (pts.length) {
          el("polyline", {points: pts.join(" "), fill: "none", stroke: t.colour,
                          "stroke-width": 1.6, "stroke-dasharray": DASH[t.dash] || ""}, svg);
        }
        pts = [];
      }
      t.x.forEach(function (v, i) {
        if (v !== null && t.y[i] !== null) { pts.push(sx(v) + "," + sy(t.y[i])); }
        else { line(); }
      });
      line();
      t.x.forEach(function (v, i) {
        if (v === null || t.y[i] === null) { return; }
        var c = el("circle", {cx: sx(v), cy: sy(t.y[i]), r: 3.5, fill: t.colour,
                              "data-trace": k, "data-point": i}, svg);
        c.addEventListener("mouseover", function (ev) {
          tip.textContent = "";
          (t.tips[i] || []).forEach(function (line) {
            var d = document.createElement("div");
            d.textContent = line;
            tip.appendChild(d);
          });
          var box = div.getBoundingClientRect();
          tip.style.left = (ev.clientX - box.left + 12) + "px";
          tip.style.top = (ev.clientY - box.top + 12) + "px";
          tip.style.display = "block";
          c.setAttribute("r", 6);
        });
        c.addEventListener("mouseout", function () {
          tip.style.display = "none";
          c.setAttribute("r", 3.5);
        });
      });
      var ly = T + 14 + 18 * k;
      el("line", {x1: L + pw + 12, x2: L + pw + 40, y1: ly, y2: ly, stroke: t.colour,
                  "stroke-width": 2, "stroke-dasharray": DASH[t.dash] || ""}, svg);
      text(svg, L + pw + 46, ly + 4, t.name.length > 30 ? t.name.slice(0, 29) + "…" : t.name,
           {"font-size": 11});
    });
    div.dataset.drawn = "1";
  }
  function all() { document.querySelectorAll(".hplot").forEach(draw); }
  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", all);
  } else { all(); }
})();
""".replace("__DASHES__", json.dumps(DASHES))
"""The plotter, inlined once per page that has a hoverable figure."""

STYLE = (".hplot { position: relative; width: 100%; max-width: 960px; } "
         ".hplot .tip { position: absolute; background: #fffff4; border: 1px solid #999; "
         "padding: 4px 6px; font-size: 12px; pointer-events: none; white-space: nowrap; "
         "box-shadow: 1px 1px 3px #aaa; }")
"""The figure's CSS (the page's style element)."""


def _number(v: Any) -> float | None:
    f = float(v)
    return f if math.isfinite(f) else None


def figure_json(traces: list[dict[str, Any]], layout: dict[str, Any]) -> str:
    """The JSON of one figure (see the module docstring), safe inside a script element:
    non-finite numbers become gaps (null) and ``</`` cannot close the element."""
    doc = {"title": str(layout.get("title", "")), "xlabel": str(layout.get("xlabel", "")),
           "ylabel": str(layout.get("ylabel", "")),
           "traces": [{"name": str(t["name"]), "colour": str(t["colour"]),
                       "dash": str(t.get("dash", "solid")),
                       "x": [_number(v) for v in t["x"]], "y": [_number(v) for v in t["y"]],
                       "tips": [[str(s) for s in tip] for tip in t.get("tips", [])]}
                      for t in traces]}
    # no <, > or & on the page at all: the script element cannot be closed, and nothing
    # in it reads as markup to any later parser (JSON.parse turns them back)
    return (json.dumps(doc, allow_nan=False).replace("<", "\\u003c").replace(">", "\\u003e")
            .replace("&", "\\u0026"))
