"""The report of a solver-comparison file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.report.page import Report, provenance, subplots
from sbtv.store.comparison import performance_profile, read_comparison, summary


def comparison_report(rep: Report, path: Path) -> None:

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
        fig, ax = subplots(figsize=(6.5, 4.5))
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
    rep.section("provenance", "Provenance", provenance(attrs))
