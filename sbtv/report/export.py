"""Exports of a results file: envelope points as CSV / JSON, and a g-g-v table.

``ggv-csv`` writes one row per speed with the columns ``v_mps, ax_max_mps2, ay_max_mps2``
(the layout racing-line optimisers such as TUM's global trajectory optimisation read):
the largest acceleration a_x,max and the largest lateral acceleration a_y,max of the
converged envelope of one mode (and friction level) at that speed.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from sbtv.errors import ConfigError

FORMATS = ("csv", "json", "ggv-csv")


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, float | np.floating):
        return None if not math.isfinite(float(v)) else float(v)
    if isinstance(v, np.integer | np.bool_):
        return v.item()
    return v


def export(path: str | Path, fmt: str, out: str | Path | None = None, mode: str | None = None,
           mu: float | None = None) -> Path:
    """Export ``path`` in format ``fmt`` to ``out`` (default next to the file)."""
    from sbtv.store import open_results

    if fmt not in FORMATS:
        raise ConfigError("<command line>", "--format", f"one of {list(FORMATS)}", fmt)
    res = open_results(path)
    path = Path(path)
    suffix = {"csv": ".csv", "json": ".json", "ggv-csv": ".ggv.csv"}[fmt]
    out = Path(out) if out else path.with_suffix(suffix)
    ok = [c for c in res.cases.values() if c.attrs.get("status") == "ok" and c.envelope]
    if fmt == "csv":
        with open(out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["case_id", "label", "mode", "speed_kph", "mu", "ax_mps2", "ay_mps2",
                        "success", "status", "kind", "border"])
            for c in res.cases.values():
                e = c.envelope
                for k in range(len(e.get("ax", []))):
                    w.writerow([c.case_id, c.label, c.attrs.get("mode"), c.attrs.get("speed_kph"),
                                c.attrs.get("mu"), repr(float(e["ax"][k])),
                                repr(float(e["ay"][k])), bool(e["success"][k]), e["status"][k],
                                e["kind"][k], e["border"][k]])
    elif fmt == "json":
        cases: list[dict[str, Any]] = []
        doc = {"attrs": {k: _jsonable(v) for k, v in res.attrs.items()}, "cases": cases}
        for c in res.cases.values():
            cases.append({
                "case_id": c.case_id, "attrs": {k: _jsonable(v) for k, v in c.attrs.items()},
                "envelope": {k: _jsonable(v) for k, v in c.envelope.items()
                             if np.ndim(v) == 1}})
        out.write_text(json.dumps(doc, indent=1))
    else:
        modes = sorted({c.attrs["mode"] for c in ok})
        mode = mode or (modes[0] if modes else None)
        sel = [c for c in ok if c.attrs["mode"] == mode]
        mus = sorted({c.attrs["mu"] for c in sel})
        if mu is None and len(mus) > 1:
            raise ConfigError("<command line>", "--mu", f"one of {mus} (the file has several "
                              "friction levels)")
        mu = mu if mu is not None else (mus[0] if mus else None)
        sel = [c for c in sel if c.attrs["mu"] == mu]
        by_speed: dict[float, Any] = {}
        for c in sel:  # one case per speed: the base vehicle (no grid overrides) first
            v = float(c.attrs["speed_kph"]) / 3.6
            if v not in by_speed or c.attrs.get("kind") == "grid" and c.attrs.get(
                    "overrides") in ("{}", None):
                by_speed[v] = c
        with open(out, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["v_mps", "ax_max_mps2", "ay_max_mps2"])
            for v in sorted(by_speed):
                a = by_speed[v].attrs
                w.writerow([repr(v), repr(float(a["ax_max"])), repr(float(a["ay_max"]))])
    return out
