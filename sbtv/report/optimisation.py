"""The report's optimisation section: the result table and the history."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.ratings import bound_note
from sbtv.report.figures import METRIC_NAMES, METRIC_UNITS
from sbtv.report.page import Report, html_text, subplots


def optimisation(rep: Report, name: str, rec: dict[str, Any]) -> Markup:
    """The result as a table (method, optimum per parameter with unit and bounds,
    objective before and after, evaluations, time) and the history, labelled."""
    a = rec["attrs"]
    spec = json.loads(a["spec"])
    obj = METRIC_NAMES.get(spec.get("objective"), spec.get("objective"))
    unit = METRIC_UNITS.get(spec.get("objective"), "")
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
        v = opt.get(p)
        note = bound_note(v, lo, hi) if isinstance(v, int | float) else ""
        rows.append({"item": f"{p} (bounds [{lo:g}, {hi:g}] SI){note}",
                     "value": v if v is not None else "-"})
    body = rep.table(rows, f"optimisation_{name}_result", ["item", "value"],
                     html_text("Optimisation {}: maximise {}", name, obj))
    if h:
        fig, ax = subplots(1, 2, figsize=(10, 4))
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
