"""The report's sweeps: 1-D line plots and 2-D heat maps of the ratings."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.report.figures import overrides
from sbtv.report.page import Report, html_text, subplots

SWEEP_METRICS = (("performance_index", "PI [(m/s²)²]"),
                  ("performance_index_acc", "PI_acc [(m/s²)²]"),
                  ("ay_max", "a_y,max [m/s²]"), ("steering_index", "SI [rad/(m/s²)]"))
MAX_LINES = 8
"""Most lines of one sweep figure (more are left out, with a note)."""


def sweeps(rep: Report, cases: list[Any]) -> None:
    """1-D sweeps (a grid parameter, the speed or mu with >= 3 values) as line plots of PI,
    PI_acc, a_y,max and SI, one line per combination of the other inputs; a 2-D grid as a
    heat map of PI (or PI_acc) per mode and operating point with its optimum marked."""
    grid = [c for c in cases if c.attrs.get("kind") == "grid"]
    if len(grid) < 3:
        return
    ovs = [overrides(c) for c in grid]
    keys = sorted({k for o in ovs for k in o})
    varied = [k for k in keys if len({json.dumps(o.get(k)) for o in ovs}) > 1]
    # a case without a varied input (a sensitivity's base case at the study's own vehicle,
    # beside a [grid]) is not on the sweep: it used to fail the report with a KeyError
    grid = [c for c in grid if all(k in overrides(c) for k in varied)]
    if len(grid) < 3:
        return
    axes = [(k, f"{k}") for k in varied]
    for k, lab in (("speed_kph", "speed [km/h]"), ("mu", "mu [-]")):
        if len({c.attrs.get(k) for c in grid}) >= 3:
            axes.append((k, lab))
    body = Markup("")
    main = "performance_index_acc" if any(c.attrs.get("accelerating_only") for c in grid) \
        else "performance_index"
    if len(varied) == 2:
        body += heat_maps(rep, grid, varied, main)
    for k, lab in axes if len(varied) != 2 else axes[2:]:
        def x_of(c: Any, k: str = k) -> float:
            return float(overrides(c)[k]) if k in varied else float(c.attrs.get(k))

        def rest(c: Any, k: str = k) -> str:
            other = {**overrides(c), "mode": c.attrs.get("mode"),
                     "speed_kph": c.attrs.get("speed_kph"), "mu": c.attrs.get("mu"),
                     "slip": c.attrs.get("slip_limits")}
            other.pop(k, None)
            return ", ".join(f"{n}={v:g}" if isinstance(v, float) else f"{n}={v}"
                             for n, v in other.items() if n not in varied or n == k)
        lines: dict[str, list[Any]] = {}
        for c in grid:
            lines.setdefault(rest(c), []).append(c)
        shown = list(lines.items())[:MAX_LINES]
        fig, axs = subplots(2, 2, figsize=(11, 7.5))
        for ax, (metric, ylab) in zip(axs.ravel(), SWEEP_METRICS, strict=True):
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


def heat_maps(rep: Report, grid: list[Any], varied: list[str], metric: str) -> Markup:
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
        xs = sorted({float(overrides(c)[kx]) for c in cs})
        ys = sorted({float(overrides(c)[ky]) for c in cs})
        z = np.full((len(ys), len(xs)), np.nan)
        for c in cs:
            o = overrides(c)
            z[ys.index(float(o[ky])), xs.index(float(o[kx]))] = float(
                c.attrs.get(metric, float("nan")))
        fig, ax = subplots(figsize=(7.0, 5.5))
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
