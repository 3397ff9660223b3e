"""The report's figures: g-g overlays (static and hoverable), steering characteristics,
scatter plots and tornados."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.ratings import steering_word
from sbtv.report.page import Report, html_text, subplots
from sbtv.style import MARKERS, mode_colours

METRIC_NAMES = {"pi": "PI", "pi_acc": "PI_acc", "ay_max": "a_y,max", "si": "SI"}
METRIC_UNITS = {"pi": "(m/s²)²", "pi_acc": "(m/s²)²", "ay_max": "m/s²", "si": "rad/(m/s²)"}


def overrides(c: Any) -> dict[str, Any]:
    ov = c.attrs.get("overrides") or "{}"
    return json.loads(ov) if isinstance(ov, str) else dict(ov)


def interactive_envelopes(rep: Report, cases: list[Any], name: str, title: str) -> Markup:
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


def criterion_markers(cases: list[Any]) -> dict[str, str]:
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
        ov = overrides(c)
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


def envelope_figure(rep: Report, cases: list[Any], name: str, title: str) -> Markup:
    """g-g overlay of a few cases (study order, the first thick: the base), every point
    marked by its border criterion, unstable and failed points marked; short labels."""
    fig, ax = subplots(figsize=(7.5, 5.5))
    markers = criterion_markers(cases)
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


def overlay_figure(rep: Report, cases: list[Any], name: str, title: str) -> Markup:
    """Envelopes of a few cases as lines labelled by their mode (architecture) and PI, the
    unstable points marked, the legend inside (a comparison, not a point-by-point view:
    the border criteria are in the per-mode figures)."""
    fig, ax = subplots(figsize=(7.5, 5.5))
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


def steering_figure(rep: Report, cases: list[Any], name: str) -> Markup:
    fig, ax = subplots(figsize=(7.5, 5))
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


def xy_figure(rep: Report, cases: list[Any], name: str, x: str, y: str, xl: str, yl: str,
               title: str, yscale: float = 1.0) -> Markup:
    fig, ax = subplots(figsize=(7.5, 5))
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


def tornado(rep: Report, rows: list[dict[str, Any]], name: str, metric: str,
             colours: dict[str, str]) -> Markup:
    """Elasticities of one metric per parameter, a bar per mode in the modes' colours."""
    sel = [r for r in rows if r["metric"] == metric and np.isfinite(r["elasticity"])]
    if not sel:
        return html_text("<p>{}: no finite elasticity (see the table's notes).</p>", metric)
    modes = list(dict.fromkeys(str(r["mode"]) for r in sel))
    params = sorted({r["parameter"] for r in sel},
                    key=lambda p: -max(abs(r["elasticity"]) for r in sel if r["parameter"] == p))
    fig, ax = subplots(figsize=(7.5, 0.45 * len(params) + 1.5))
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
    ax.set_title(f"Sensitivity of {METRIC_NAMES.get(metric, metric)}")
    ax.legend(fontsize=8)
    return rep.figure(fig, name)
