"""Solver-comparison files: rows keyed by (point, solver, regime), their summary and the
derived views a report draws (success rates, shifted geometric means, Dolan-More profiles).

The rows are made by :mod:`sbtv.study.compare`; this module only stores and reads them, so
the report depends on the store alone.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from sbtv import __version__
from sbtv.store.hdf5 import check_results_file, package_versions
from sbtv.store.tables import read_table, to_python, write_table

SHIFT = 1e-3
"""Shift of the shifted geometric mean of solve time (s), as in qpbenchmark (10 ms there
for QPs; 1 ms suits QSS points solved in ~10 ms)."""
KIND = "solver_comparison"
"""The ``kind`` attribute of a comparison file."""


def shifted_geometric_mean(times: np.ndarray, shift: float = SHIFT) -> float:
    """exp(mean(log(t + shift))) - shift (qpbenchmark's headline time figure)."""
    t = np.asarray(times, float)
    t = t[np.isfinite(t)]
    if t.size == 0:
        return float("nan")
    return float(np.exp(np.mean(np.log(t + shift))) - shift)


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per solver and regime: success rate, shifted geometric mean time, median/p90 time,
    median iterations, and the ratio of median time against IPOPT in the same regime."""
    out = []
    keys = sorted({(r["solver"], r["regime"]) for r in rows})
    med_ref = {}
    for solver, regime in keys:
        sel = [r for r in rows if r["solver"] == solver and r["regime"] == regime]
        t = np.array([r["time"] for r in sel], float)
        ok = np.array([r["success"] for r in sel])
        rec = {"solver": solver, "regime": regime, "points": len(sel),
               "solved": int(ok.sum()), "success_rate": float(ok.mean()) if sel else np.nan,
               "sgm_time": shifted_geometric_mean(t), "median_time": float(np.nanmedian(t)),
               "p90_time": float(np.nanpercentile(t, 90)),
               "median_iterations": float(np.median([r["iterations"] for r in sel]))}
        out.append(rec)
        if solver == "ipopt":
            med_ref[regime] = rec["median_time"]
    for rec in out:
        ref = med_ref.get(rec["regime"])
        rec["median_ratio_vs_ipopt"] = rec["median_time"] / ref if ref else np.nan
    return out


def performance_profile(rows: list[dict[str, Any]], regime: str, taus: np.ndarray
                        ) -> dict[str, np.ndarray]:
    """Dolan-More profile: fraction of points a solver solves within tau x the best time."""
    pts = sorted({r["point_id"] for r in rows if r["regime"] == regime})
    solvers = sorted({r["solver"] for r in rows})
    t: dict[str, dict[str, float]] = {s: {} for s in solvers}
    for r in rows:
        if r["regime"] == regime:
            t[r["solver"]][r["point_id"]] = r["time"] if r["success"] else np.inf
    best = {p: min(t[s].get(p, np.inf) for s in solvers) for p in pts}
    prof = {}
    for s in solvers:
        ratios = np.array([t[s].get(p, np.inf) / best[p] if np.isfinite(best[p]) else np.inf
                           for p in pts])
        prof[s] = np.array([np.mean(ratios <= tau) for tau in taus])
    return prof


def write_comparison(path: str | Path, rows: list[dict[str, Any]], meta: dict[str, Any],
                     criteria: dict[str, Any]) -> None:
    """Write the rows, their :func:`summary` and the success ``criteria`` (e.g. the KKT
    and objective tolerances the rows were classified with) to HDF5, atomically (a
    temporary file renamed over ``path``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w", libver=("v110", "latest")) as f:  # checksummed metadata
        f.attrs["kind"] = KIND
        f.attrs["sbtv_version"] = __version__
        f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat()
        f.attrs["meta"] = json.dumps(meta, sort_keys=True)
        for k, v in criteria.items():
            f.attrs[k] = v
        for k, v in package_versions().items():
            f.attrs[f"version_{k}"] = v
        write_table(f.create_group("comparison"), {k: [r[k] for r in rows] for k in rows[0]})
        s = summary(rows)
        write_table(f.create_group("summary"), {k: [r[k] for r in s] for k in s[0]})
    os.replace(tmp, path)


def read_comparison(path: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Rows and attributes of a comparison file."""
    with h5py.File(check_results_file(path), "r") as f:
        tab, _ = read_table(f["comparison"])
        attrs = {k: to_python(v) for k, v in f.attrs.items()}
    n = len(tab["point_id"])
    return [{k: to_python(v[i]) for k, v in tab.items()} for i in range(n)], attrs
