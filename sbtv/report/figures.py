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
from sbtv.style import (
    CRITERION_FAMILIES,
    LINE_STYLES,
    MARKERS,
    PALETTE,
    criterion_family,
    mode_colours,
)

METRIC_NAMES = {"pi": "PI", "pi_acc": "PI_acc", "ay_max": "a_y,max", "si": "SI"}
METRIC_UNITS = {"pi": "(m/s²)²", "pi_acc": "(m/s²)²", "ay_max": "m/s²", "si": "rad/(m/s²)"}


def overrides(c: Any) -> dict[str, Any]:
    ov = c.attrs.get("overrides") or "{}"
    return json.loads(ov) if isinstance(ov, str) else dict(ov)


def interactive_envelopes(rep: Report, cases: list[Any], name: str, title: str) -> Markup:
    """The envelopes as hoverable lines: case, point, kind, a_x, a_y, border criterion,
    torque difference, rack position and stability of every converged point."""
    traces = []
    dash = {"-": "solid", "--": "dash", ":": "dot", "-.": "dashdot"}
    for c, (colour, style), short in zip(cases, case_styles(cases), short_labels(cases),
                                         strict=True):
        e = c.envelope
        ok = np.flatnonzero(np.asarray(e["success"], bool))
        ok = ok[np.argsort(np.asarray(e["ax"])[ok])]
        rack = c.column("envelope", "state", "rack")[ok] * 1e3 if "envelope.state" in \
            c.columns else np.full(ok.size, np.nan)
        stab = np.asarray(e["stability"], dtype=object)[ok] if "stability" in e else \
            np.array(["-"] * ok.size, dtype=object)
        tips = [[str(c.label), f"point {int(k)} ({e['kind'][k]})",
                 f"a_x {e['ax'][k]:.3f}, a_y {e['ay'][k]:.3f} m/s²",
                 f"criterion {e['border'][k] or 'none'}",
                 f"ΔT {e['torque_difference'][k]:.1f} N m, rack {r:.2f} mm",
                 f"stability {st}"] for k, r, st in zip(ok, rack, stab, strict=True)]
        pi = float(c.attrs.get("performance_index", float("nan")))
        traces.append({"name": f"{short}: PI {pi:.1f}" if math.isfinite(pi) else short,
                       "colour": colour, "dash": dash[style],
                       "x": [float(v) for v in np.asarray(e["ax"])[ok]],
                       "y": [float(v) for v in np.asarray(e["ay"])[ok]], "tips": tips})
    return rep.interactive(traces, {"title": title, "xlabel": "a_x [m/s²]",
                                    "ylabel": "a_y [m/s²]"}, name)


def criterion_markers(cases: list[Any]) -> dict[str, str]:
    """A marker per criterion family (:func:`~sbtv.style.criterion_family`) of the points of
    ``cases``, in order of appearance."""
    keys: dict[str, str] = {}
    for c in cases:
        for b in c.envelope.get("border", []):
            keys.setdefault(criterion_family(b or "none"), MARKERS[len(keys) % len(MARKERS)])
    return keys


def family_text(family: str) -> str:
    """A criterion family's key in words, e.g. ``s_x+drive: longitudinal slip + motor``."""
    names = dict(CRITERION_FAMILIES)
    return f"{family}: " + " + ".join(names.get(k, k) for k in family.split("+")) \
        if family != "none" else "none: no limit active"


def case_parts(cases: list[Any]) -> tuple[list[dict[str, str]], list[str]]:
    """Each case's inputs as short texts (mode, speed, mu, slip limits, overrides), and the
    keys that vary between ``cases`` in the order they first appear (at least ``mode``)."""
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
    return ps, varied


def short_labels(cases: list[Any]) -> list[str]:
    """Labels naming only what differs between ``cases`` (mode, speed, mu, slip limits, the
    grid parameters that vary), in study order; the full labels are in the cases table."""
    ps, varied = case_parts(cases)
    return [", ".join(p[k] for k in varied if k in p) for p in ps]


def case_styles(cases: list[Any]) -> list[tuple[str, str]]:
    """(colour, line style) per case: a colour per case (the modes' own colours when every
    case is another mode, else :data:`~sbtv.style.PALETTE`'s 20 in order) and a line style
    per value of the second input that varies (speed, mu, a parameter), so no two lines of
    one figure look alike and a variant can be told from its base."""
    ps, varied = case_parts(cases)
    modes = [p["mode"] for p in ps]
    if len(set(modes)) == len(modes):
        by_mode = mode_colours(modes)
        colours = [by_mode[m] for m in modes]
    else:
        colours = [PALETTE[k % len(PALETTE)] for k in range(len(cases))]
    second = [k for k in varied if k != "mode"]
    key = second[0] if second and "mode" in varied else (second[1] if len(second) > 1
                                                         else None)
    values = list(dict.fromkeys(p.get(key, "") for p in ps)) if key else [""]
    styles = [LINE_STYLES[values.index(p.get(key, "")) % len(LINE_STYLES)] if key else "-"
              for p in ps]
    return list(zip(colours, styles, strict=True))


CRITERIA_UP_TO = 4
"""Most cases in one static g-g figure whose points are marked by criterion (beyond, the
lines alone; the interactive figure shows every point's criterion on hover)."""


def envelope_figure(rep: Report, cases: list[Any], name: str, title: str) -> Markup:
    """g-g overlay of a few cases (study order, the first thick: the base), every point
    marked by its criterion family, unstable and failed points marked; short labels, the
    legend beside the axes."""
    fig, ax = subplots(figsize=(9.5, 5.5))
    markers = criterion_markers(cases)
    seen: set[str] = set()
    labels = short_labels(cases)
    styles = case_styles(cases)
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
        colour, style = styles[n]
        ax.plot(e["ax"][ok][order], e["ay"][ok][order], style, color=colour,
                lw=2.6 if n == 0 and len(cases) > 1 else 1.4, label=lab)
        for x, y, b in zip(e["ax"][ok], e["ay"][ok], np.asarray(e["border"])[ok], strict=True):
            if len(cases) > CRITERIA_UP_TO:
                break  # many lines: the criteria are in the hover figure and per mode
            key = criterion_family(b or "none")
            ax.plot(x, y, markers[key], color=colour, mfc="none", ms=6)
        if "stability" in e:
            unstable = ok & (np.asarray(e["stability"], dtype=object) == "unstable")
            if unstable.any():
                ax.plot(e["ax"][unstable], e["ay"][unstable], "^", color="crimson", ms=10,
                        mfc="crimson", alpha=0.55,
                        label="unstable point" if "unstable" not in seen else None)
                seen.add("unstable")
        bad = ~ok
        if bad.any():
            xt = np.where(np.isfinite(e["ax_target"][bad]), e["ax_target"][bad], e["ax"][bad])
            ax.plot(xt, np.zeros(bad.sum()), "x", color="red", ms=9,
                    label="failed point" if "failed" not in seen else None)
            seen.add("failed")
    if len(cases) <= CRITERIA_UP_TO:  # one grey legend entry per family
        for key, mk in markers.items():
            ax.plot([], [], mk, color="grey", mfc="none", ms=6, label=family_text(key))
    return _finish(rep, fig, ax, name, title, "a_x [m/s²]", "a_y [m/s²]")


def _finish(rep: Report, fig: Any, ax: Any, name: str, title: str, xlabel: str,
            ylabel: str, fontsize: int = 7) -> Markup:
    """Labels, title, grid and the legend beside the axes; the figure written."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=fontsize, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0)
    return rep.figure(fig, name)


def overlay_figure(rep: Report, cases: list[Any], name: str, title: str) -> Markup:
    """Envelopes of a few cases as lines labelled by their mode (architecture) and PI, the
    unstable points marked, the legend beside the axes (a comparison, not a point-by-point
    view: the border criteria are in the per-mode figures)."""
    fig, ax = subplots(figsize=(9.5, 5.5))
    seen = False
    styles = case_styles(cases)
    labels = short_labels(cases)
    for c, (colour, style), lab in zip(cases, styles, labels, strict=True):
        e = c.envelope
        ok = np.asarray(e["success"], bool)
        order = np.argsort(e["ax"][ok])
        a = c.attrs
        ax.plot(e["ax"][ok][order], e["ay"][ok][order], style, lw=1.6, color=colour,
                label=f"{lab}: PI {a.get('performance_index', float('nan')):.1f}")
        if "stability" in e:
            bad = ok & (np.asarray(e["stability"], dtype=object) == "unstable")
            if bad.any():
                ax.plot(e["ax"][bad], e["ay"][bad], "^", color=colour, ms=8, mfc="none",
                        mew=1.3)
                seen = True
    if seen:  # one grey legend entry for the markers of every colour
        ax.plot([], [], "^", color="grey", ms=8, mfc="none", mew=1.3,
                label="unstable point\n(free racks, ΔT held;\nheld racks held)")
    return _finish(rep, fig, ax, name, title, "a_x [m/s²]", "a_y [m/s²]", fontsize=8)


def steering_figure(rep: Report, cases: list[Any], name: str) -> Markup:
    """alpha_f - alpha_r over a_y per case with its SI fit (dashed), the legend below."""
    fig, ax = subplots(figsize=(8.5, 5.5))
    labels = short_labels(cases)
    for c, (colour, style), short in zip(cases, case_styles(cases), labels, strict=True):
        s = c.steering
        ok = np.asarray(s["success"], bool)
        a = c.attrs
        si = a.get("steering_index", float("nan"))
        vc = a.get("critical_speed", float("nan"))
        lab = f"{short}: SI={si:.4g} rad/(m/s²) ({steering_word(si)})"
        if isinstance(vc, float) and math.isfinite(vc):
            lab += f", v_crit={vc * 3.6:.0f} km/h"
        ax.plot(s["ay"][ok], np.degrees(s["slip_angle_difference"][ok]), "o" + style, ms=3,
                color=colour, label=lab)
        lo, hi = a.get("fit_ay_min", float("nan")), a.get("fit_ay_max", float("nan"))
        if all(isinstance(v, float) and math.isfinite(v) for v in (lo, hi, si)):
            xs = np.linspace(lo, hi, 5)
            ax.plot(xs, np.degrees(a.get("fit_intercept", 0.0) + si * xs), "--", lw=2.5,
                    color=colour, alpha=0.45)
    ax.set_xlabel("a_y [m/s²]")
    ax.set_ylabel("α_f − α_r [deg]")
    ax.set_title("Steering characteristic (dashed: SI fit over its range)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=1)
    return rep.figure(fig, name)


def _values(case: Any, name: str) -> np.ndarray:
    """An envelope column by name: its own, a state's or a model output's."""
    e = case.envelope
    if name in e:
        return np.asarray(e[name])
    part = "state" if name in case.columns.get("envelope.state", []) else "outputs"
    return np.asarray(case.column("envelope", part, name))


def has_outputs(case: Any, *names: str) -> bool:
    """Whether the case's envelope stored every model output ``names`` (older files lack
    newer outputs)."""
    have = case.columns.get("envelope.outputs", [])
    return all(n in have for n in names)


def xy_figure(rep: Report, cases: list[Any], name: str, x: str, y: str, xl: str, yl: str,
              title: str, yscale: float = 1.0, split_braking: bool = False) -> Markup:
    """``y`` over ``x`` of every converged envelope point, a colour per case, the legend
    beside the axes; ``split_braking``: accelerating points (a_x >= 0) filled circles and
    braking ones open triangles, so a hysteresis between the two shows."""
    fig, ax = subplots(figsize=(9.5, 5))
    for c, (colour, _), lab in zip(cases, case_styles(cases), short_labels(cases),
                                   strict=True):
        e = c.envelope
        ok = np.asarray(e["success"], bool)
        xs, ys = _values(c, x)[ok], _values(c, y)[ok] * yscale
        if not split_braking:
            ax.plot(xs, ys, "o", ms=4, color=colour, label=lab)
            continue
        acc = np.asarray(e["ax"])[ok] >= 0
        ax.plot(xs[acc], ys[acc], "o", ms=5, color=colour, label=f"{lab}: accelerating")
        ax.plot(xs[~acc], ys[~acc], "^", ms=6, color=colour, mfc="none",
                label=f"{lab}: braking")
    return _finish(rep, fig, ax, name, title, xl, yl)


def tornado(rep: Report, rows: list[dict[str, Any]], name: str, metric: str,
            colours: dict[str, str], xlabel: str | None = None, title: str | None = None
            ) -> Markup:
    """Elasticities of one metric per parameter, a bar per mode in the modes' colours (or,
    with ``xlabel`` and ``title``, whatever the rows' ``elasticity`` holds: an uncertainty
    analysis' index)."""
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
    ax.set_xlabel(xlabel or f"elasticity of {metric}: (d{metric}/{metric}) / (dp/p)")
    ax.set_title(title or f"Sensitivity of {METRIC_NAMES.get(metric, metric)}")
    ax.legend(fontsize=8)
    return rep.figure(fig, name)
