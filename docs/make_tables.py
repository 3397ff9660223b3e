"""Print the tables of docs/reproduction.md, stability.md and kinematics.md from results.

Run:  python docs/make_tables.py [--rerun] [--only NAME ...]

Computes a study first when its results file is missing (or with ``--rerun``), then prints
each table as Markdown, read from the results file alone (never from a fresh computation),
so a doc's figure is the stored rating of the study named next to it. The prose around the
tables is written by hand against what this prints.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
STUDIES = {
    "initial_vehicle": "studies/thesis/initial_vehicle.toml",
    "torque_power": "studies/thesis/torque_power.toml",
    "friction": "studies/thesis/friction.toml",
    "track_width": "studies/thesis/track_width.toml",
    "steering_geometry_scan": "studies/thesis/steering_geometry_scan.toml",
    "anti_roll_bar_scan": "studies/thesis/anti_roll_bar_scan.toml",
    "combined": "studies/thesis/combined.toml",
    "steering_geometry_optimisation": "studies/thesis/steering_geometry_optimisation.toml",
    "steering_geometry_optimisation_self_centring":
        "studies/thesis/steering_geometry_optimisation_self_centring.toml",
    "steering_geometry_optimisation_self_centring_per_point":
        "studies/thesis/steering_geometry_optimisation_self_centring_per_point.toml",
    "anti_roll_bar_optimisation": "studies/thesis/anti_roll_bar_optimisation.toml",
    "anti_roll_bar_optimisation_self_centring":
        "studies/thesis/anti_roll_bar_optimisation_self_centring.toml",
    "kingpin_offset": "studies/kingpin_offset.toml",
    "stability": "studies/stability.toml",
    "architectures_velocity": "studies/architectures_velocity.toml",
    "architectures": "studies/architectures.toml",
    "architectures_as_built": "studies/architectures_as_built.toml",
    "sensitivity": "studies/sensitivity.toml",
    "uncertainty": "studies/uncertainty.toml",
    "hardpoints_track_width": "studies/hardpoints/track_width.toml",
    "hardpoints_steering_geometry_scan": "studies/hardpoints/steering_geometry_scan.toml",
    "hardpoints_steering_geometry_optimisation":
        "studies/hardpoints/steering_geometry_optimisation.toml",
}
"""Table name -> the study that computes it (its results go to results/<study name>.h5)."""


def _results(name: str, rerun: bool) -> Any:
    from sbtv.store.hdf5 import open_results
    from sbtv.study import load_study

    study = ROOT / STUDIES[name]
    out = ROOT / "results" / f"{load_study(study).name}.h5"
    if rerun or not out.is_file():
        subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(study), "--out", str(out),
                        "--overwrite", "--quiet"], cwd=ROOT, check=True)
    return open_results(out)


def _f(v: Any, spec: str) -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else \
        format(v, spec)


def _table(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def _ordered(res: Any) -> list[Any]:
    from sbtv.report.study import study_order

    order = {cid: k for k, cid in enumerate(study_order(res))}
    return sorted(res.cases.values(), key=lambda c: order.get(c.case_id, len(order)))


def _bracket(a: dict[str, Any], key: str) -> str:
    lo, hi = (a.get(f"{key}_friction_{e}") for e in ("opposing", "assisting"))
    if lo is None:
        return "–"
    fails = [int(a.get(f"failed_points_friction_{e}", 0)) for e in ("opposing", "assisting")]
    tail = f" ({fails[0]} failed)" if fails[0] else ""
    return f"{_f(lo, '.2f')}{tail} … {_f(hi, '.2f')}"


def _v_crit(a: dict[str, Any]) -> str:
    v = a.get("critical_speed", float("nan"))
    return _f(v * 3.6 if isinstance(v, float) else v, ".0f")


def ratings(res: Any) -> str:
    """Mode, speed, mu, PI, PI_acc, a_y,max, SI, v_crit and the friction bracket."""
    rows = []
    for c in _ordered(res):
        a = c.attrs
        rows.append([str(a["mode"]), _f(a["speed_kph"], ".0f"), _f(a["mu"], ".2g"),
                     _f(a["performance_index"], ".2f"), _f(a["performance_index_acc"], ".2f"),
                     _f(a["ay_max"], ".3f"), _f(a.get("steering_index"), "+.5f"), _v_crit(a),
                     _bracket(a, "performance_index"), str(a["status"])])
    return _table(["mode", "km/h", "μ", "PI", "PI_acc", "a_y,max", "SI [rad/(m/s²)]",
                   "v_crit [km/h]", "PI, friction bracket", "status"], rows)


def grid(res: Any, metric: str = "performance_index_acc") -> str:
    """A two-parameter grid scan as a matrix of ``metric`` (first parameter down)."""
    g = res.grid
    p1, p2 = g["parameters"][:2]
    cases = {cid: res.cases[cid] for cid in g["case_ids"] if cid in res.cases}
    vals = g["values"]
    rows_v = sorted({float(v[0]) for v in vals})
    cols_v = sorted({float(v[1]) for v in vals})
    cell = {}
    for v, cid in zip(vals, g["case_ids"], strict=True):
        c = cases.get(cid)
        text = "lost" if c is None else _f(c.attrs.get(metric), ".2f")
        if c is not None and c.attrs["status"] != "ok":
            text += f" ({c.attrs['status']})"
        cell[(float(v[0]), float(v[1]))] = text
    return _table([f"{p1} \\ {p2}", *(f"{x:g}" for x in cols_v)],
                  [[f"{r:g}", *(cell.get((r, x), "–") for x in cols_v)] for r in rows_v])


def optimisation(res: Any) -> str:
    """Each optimisation's start, optimum and parameters."""
    rows = []
    for name, rec in res.optimisation.items():
        a = rec["attrs"]
        hist = rec.get("history", {})
        n = len(hist.get("value", []))
        opt = json.loads(a.get("optimum", "{}"))
        rows.append([name, _f(a.get("initial_value"), ".3f"), _f(a.get("value"), ".3f"),
                     ", ".join(f"{k} = {v:.4g}" for k, v in opt.items()), str(n),
                     str(a.get("success"))])
    return _table(["optimisation", "start", "optimum", "parameters", "evaluations",
                   "success"], rows)


def stability(res: Any) -> str:
    """Per case: unstable points (first loop, closed loop), the frozen rack stiffness
    range and the least yaw margin."""
    import numpy as np

    rows = []
    for c in _ordered(res):
        e, a = c.envelope, c.attrs
        ok = np.asarray(e["success"], bool)
        k = np.asarray(e["rack_stiffness"], float)[ok] / 1e3
        ym = np.asarray(e["yaw_margin"], float)[ok]
        unstable = sum(1 for s in np.asarray(e["stability"])[ok] if s == "unstable")
        closed = [s for s in np.asarray(e["stability_closed"])[ok] if s != "not computed"]
        rows.append([str(a["mode"]), _f(a["speed_kph"], ".0f"),
                     f"{unstable} of {int(ok.sum())}",
                     f"{sum(1 for s in closed if s == 'unstable')}" if closed else "–",
                     f"{np.nanmin(k):+.0f} … {np.nanmax(k):+.0f}" if k.size else "–",
                     _f(float(np.nanmin(ym)) if ym.size else float("nan"), ".2f")])
    return _table(["mode", "km/h", "unstable (open / held)", "unstable (closed)",
                   "∂Q_u/∂u [kN/m]", "least yaw margin [1/s]"], rows)


def optimum_points(res: Any) -> str:
    """Every case of an optimisation study (its start and optima): PI_acc, the points whose
    frozen rack stiffness is >= 0 (the rack steers itself in) and the unstable points."""
    import numpy as np

    rows = []
    for c in _ordered(res):
        e = c.envelope
        ok = np.asarray(e["success"], bool)
        k = np.asarray(e["rack_stiffness"], float)[ok]
        st = np.asarray(e["stability"])[ok]
        cl = np.asarray(e["stability_closed"])[ok]
        rows.append([c.label, _f(c.attrs["performance_index_acc"], ".3f"),
                     f"{int((k >= 0).sum())} of {int(ok.sum())} ({np.nanmax(k) / 1e3:+.0f})",
                     f"{int((st == 'unstable').sum())} / {int((cl == 'unstable').sum())}"])
    return _table(["case", "PI_acc", "points with ∂Q_u/∂u ≥ 0 (max kN/m)",
                   "unstable open / closed"], rows)


def _with_points(table: Callable[[Any], str]) -> Callable[[Any], str]:
    def both(res: Any) -> str:
        return table(res) + "\n\n" + optimum_points(res)
    return both


def ranking(res: Any) -> str:
    """The report's architecture ranking (gated on stability, then by PI)."""
    from sbtv.report.architectures import ranking_rows

    out = ranking_rows(_ordered(res))
    if out is None:
        return "(fewer than two architectures)"
    rows = []
    for r in out[2]:
        rows.append([str(r["operating_point"]), str(r["rank"]), str(r["architecture"]),
                     _f(r["PI"], ".1f"), _f(r["dPI_%"], "+.1f"), _f(r["PI_acc"], ".1f"),
                     _f(r["dPI_acc_%"], "+.1f"), _f(r["ay_max"], ".2f"),
                     f"{_f(r['SI'], '+.4f')} {r['SI_word']}",
                     "δ = 0 (TV yaw)" if r["SI_note"] else "",
                     f"{r['unstable_points']} / {r['unstable_closed']} of {r['points']}",
                     "–" if r["gate"] == "not gated" else "**gated**"])
    return _table(["point", "rank", "architecture", "PI", "ΔPI %", "PI_acc", "ΔPI_acc %",
                   "a_y,max", "SI", "SI note", "unstable (ΔT held / closed)", "gate"], rows)


def kingpin(res: Any) -> str:
    """Ratings over the kingpin offset."""
    rows = []
    for c in sorted(_ordered(res), key=lambda c: (str(c.attrs["mode"]), json.loads(
            c.attrs["overrides"]).get("front.kingpin.kingpin_offset", 0.0))):
        a = c.attrs
        r_a = json.loads(a["overrides"]).get("front.kingpin.kingpin_offset")
        rows.append([str(a["mode"]), _f(1e3 * r_a, ".0f"), _f(a["performance_index"], ".2f"),
                     _f(a["performance_index_acc"], ".2f"), _f(a["ay_max"], ".3f"),
                     _f(a.get("steering_index"), "+.5f"), _v_crit(a)])
    return _table(["mode", "kingpin offset [mm]", "PI", "PI_acc", "a_y,max", "SI", "v_crit"],
                  rows)


def sensitivity(res: Any) -> str:
    """Elasticities per parameter, mode and metric."""
    rows = res.sensitivity.get("design_table", [])
    cols = sorted({(str(r["mode"]), str(r["metric"])) for r in rows})
    el: dict[tuple[str, str, str], float] = {
        (str(r["parameter"]), str(r["mode"]), str(r["metric"])): r["elasticity"] for r in rows}
    params = list(dict.fromkeys(str(r["parameter"]) for r in rows))
    return _table(["parameter", *(f"{m} {k}" for m, k in cols)],
                  [[p, *(_f(el.get((p, m, k)), "+.3f") for m, k in cols)] for p in params])


def uncertainty(res: Any) -> str:
    """Each rating nominal, first-order and Monte Carlo (docs/uncertainty.md), then every
    analysis' verdicts."""
    unc = res.uncertainty
    fo = {(r["mode"], r["metric"]): r for r in unc["first_order"]["ratings"]}
    mc = {(r["mode"], r["metric"]): r for r in unc["monte_carlo"]["ratings"]}
    rows = [[f"{m} {k}", _f(fo[(m, k)]["value"], ".5g"),
             f"{_f(fo[(m, k)]['mean'], '.5g')} ± {_f(fo[(m, k)]['sd'], '.3g')}",
             f"{_f(mc[(m, k)]['mean'], '.5g')} ± {_f(mc[(m, k)]['sd'], '.3g')}",
             f"{_f(mc[(m, k)]['p5'], '.4g')} – {_f(mc[(m, k)]['p95'], '.4g')}"]
            for (m, k) in fo]
    out = _table(["rating", "nominal", "first-order mean ± sd",
                  f"Monte Carlo mean ± sd ({next(iter(mc.values()))['n']})", "5–95 %"], rows)
    for name, rec in unc.items():
        out += f"\n\n{name}: " + "; ".join(r["verdict"] for r in rec["comparisons"])
    return out


TABLES: dict[str, Callable[[Any], str]] = {
    "initial_vehicle": ratings, "torque_power": ratings, "friction": ratings,
    "track_width": ratings, "steering_geometry_scan": grid, "anti_roll_bar_scan": grid,
    "combined": ratings, "steering_geometry_optimisation": _with_points(optimisation),
    "steering_geometry_optimisation_self_centring": _with_points(optimisation),
    "steering_geometry_optimisation_self_centring_per_point": _with_points(optimisation),
    "anti_roll_bar_optimisation": _with_points(optimisation),
    "anti_roll_bar_optimisation_self_centring": _with_points(optimisation),
    "kingpin_offset": kingpin, "stability": stability, "sensitivity": sensitivity,
    "architectures_velocity": ranking, "architectures": ranking,
    "architectures_as_built": ranking, "uncertainty": uncertainty,
    "hardpoints_track_width": ratings, "hardpoints_steering_geometry_scan": grid,
    "hardpoints_steering_geometry_optimisation": _with_points(optimisation),
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rerun", action="store_true", help="recompute every study first")
    ap.add_argument("--only", nargs="*", choices=list(TABLES), help="these tables only")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    for name in args.only or list(TABLES):
        res = _results(name, args.rerun)
        sys.stdout.write(f"\n## {name} ({STUDIES[name]})\n\n{TABLES[name](res)}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
