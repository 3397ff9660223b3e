"""The report's sensitivity section: the parameter x metric pivot."""

from __future__ import annotations

from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.report.figures import METRIC_UNITS
from sbtv.report.page import Report, html_text


def sensitivity_pivot(rep: Report, name: str, rows: list[dict[str, Any]]) -> Markup:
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
    units = "; ".join(f"d_{m} in {METRIC_UNITS.get(m, '')} per parameter unit"
                      for m in metrics)
    negative = sorted({str(r["metric"]) for r in rows
                       if np.isfinite(r.get("value", np.nan)) and r.get("value", 0) < 0})
    sign = (" An elasticity is (∂f/f)/(∂p/p), so for a rating that is negative here ({}: "
            "SbTV's SI oversteers) a positive elasticity means the rating grows in magnitude "
            "(more oversteer), a negative one that it moves towards zero." if negative
            else "")
    return rep.table(out, f"sensitivity_{name}_pivot", cols, html_text(
        "Parameter × rating, sorted by the largest |elasticity|: the elasticity is the % "
        "change of the rating per % of the parameter; ∂/∂p in the rating's unit per unit of "
        "the parameter ({})." + sign, units, ", ".join(negative)))
