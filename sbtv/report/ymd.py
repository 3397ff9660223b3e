"""The report's yaw-moment diagrams (sbtv.problem.ymd), read from the cases' ``ymd`` tables.

Per case and diagram kind: the diagram itself, N / (m g l) against a_y / g (Milliken's
normalisation) as iso-beta lines (solid) and iso-steer lines (dashed), the trim points
(N = 0) and the limit marked, hoverable and as a static figure; a point that did not
converge is a gap in its lines (never bridged); beside it, for architectures with
individually driven axles, the control authority: the largest and smallest N the torque
differences command at each beta, with the range of the diagram's own N. A table holds the
limit a_y and the derivatives of every case.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.report.page import Report, html_text, subplots
from sbtv.style import PALETTE

KIND_TITLES = {"constant_speed": "constant speed", "constant_radius": "constant radius"}
YMD_NOTE = ("Yaw-moment diagrams (Milliken moment method; docs/ymd.md): each point is a QSS "
            "condition of the full model at an imposed body slip β and steering input "
            "(road-wheel angle δ, or the front torque difference ΔT for SbTV) with the "
            "yaw balance left free; N is the yaw moment about the CoG (ISO: > 0 turns the "
            "nose left), normalised by m g l. Solid lines: constant β; dashed: constant "
            "steering input; a gap is a point that did not converge (listed below). "
            "Trim: N = 0; the limit: the trim point of largest a_y. dN/dβ > 0: directionally "
            "stable (the moment turns the nose towards the velocity).")


def diagrams_of(case: Any) -> list[str]:
    """The diagram kinds a case's ``ymd`` table holds (study order)."""
    y = case.ymd
    return list(dict.fromkeys(str(k) for k in y["diagram"])) if y else []


def _sel(y: dict[str, Any], kind: str, point: str) -> np.ndarray:
    return np.flatnonzero((np.asarray(y["diagram"]) == kind) & (np.asarray(y["point"]) == point))


def _steer_text(steer_input: str, v: float) -> str:
    return f"ΔT {v:.0f} N m" if steer_input == "torque_difference" else \
        f"δ {math.degrees(v):.2f}°"


def grid_lines(case: Any, kind: str) -> dict[str, Any]:
    """The diagram's grid as matrices (n_beta x n_steer, NaN where a point did not converge):
    ``n`` = N / (m g l), ``ay`` = a_y / g, with the axes' values and the normaliser."""
    y = case.ymd
    idx = _sel(y, kind, "grid")
    nb, ns = int(np.max(y["i_beta"][idx])) + 1, int(np.max(y["i_steer"][idx])) + 1
    norm = float(case.attrs.get(f"ymd_{kind}_normaliser", float("nan")))
    g = float(case.attrs.get("gravity", 9.81))
    n = np.full((nb, ns), np.nan)
    ay = np.full((nb, ns), np.nan)
    beta = np.full(nb, np.nan)
    steer = np.full(ns, np.nan)
    for k in idx:
        i, j = int(y["i_beta"][k]), int(y["i_steer"][k])
        beta[i], steer[j] = y["beta"][k], y["steer"][k]
        if bool(y["success"][k]):
            n[i, j] = y["yaw_moment"][k] / norm
            ay[i, j] = y["ay"][k] / g
    return {"n": n, "ay": ay, "beta": beta, "steer": steer, "norm": norm, "g": g,
            "steer_input": str(y["steer_input"][idx[0]]), "index": idx}


def _tips(case: Any, k: int, norm: float, g: float) -> list[str]:
    y = case.ymd
    si = str(y["steer_input"][k])
    out = [str(case.label), f"{y['point'][k]}: β {math.degrees(y['beta'][k]):.2f}°, "
           f"{_steer_text(si, float(y['steer'][k]))}"]
    if bool(y["success"][k]):
        out += [f"N {y['yaw_moment'][k]:.0f} N m ({y['yaw_moment'][k] / norm:.4f} m g l)",
                f"a_y {y['ay'][k]:.3f} m/s² ({y['ay'][k] / g:.3f} g)",
                f"v {y['speed'][k] * 3.6:.1f} km/h, r {y['yaw_rate'][k]:.3f} rad/s"]
    else:
        out.append(f"did not converge: {y['status'][k]}")
    return out


def interactive_diagram(rep: Report, case: Any, kind: str, name: str) -> Markup:
    """The hoverable diagram: one trace per beta and per steering input (gaps where a point
    did not converge), the trims and the limit."""
    gl = grid_lines(case, kind)
    y, idx = case.ymd, gl["index"]
    at = {(int(y["i_beta"][k]), int(y["i_steer"][k])): int(k) for k in idx}
    traces = []
    nb, ns = gl["n"].shape
    for i in range(nb):
        ks = [at[i, j] for j in range(ns)]
        traces.append({"name": f"β {math.degrees(gl['beta'][i]):.1f}°",
                       "colour": PALETTE[i % len(PALETTE)], "dash": "solid",
                       "x": list(gl["ay"][i]), "y": list(gl["n"][i]),
                       "tips": [_tips(case, k, gl["norm"], gl["g"]) for k in ks]})
    for j in range(ns):
        ks = [at[i, j] for i in range(nb)]
        traces.append({"name": _steer_text(gl["steer_input"], float(gl["steer"][j])),
                       "colour": "#555555", "dash": "dash",
                       "x": list(gl["ay"][:, j]), "y": list(gl["n"][:, j]),
                       "tips": [_tips(case, k, gl["norm"], gl["g"]) for k in ks]})
    for point, colour in (("trim", "#000000"), ("limit", "#d62728")):
        ks = [int(k) for k in _sel(y, kind, point) if bool(y["success"][k])]
        if ks:
            traces.append({"name": point, "colour": colour, "dash": "dot",
                           "x": [float(y["ay"][k]) / gl["g"] for k in ks],
                           "y": [float(y["yaw_moment"][k]) / gl["norm"] for k in ks],
                           "tips": [_tips(case, k, gl["norm"], gl["g"]) for k in ks]})
    return rep.interactive(traces, {
        "title": f"{case.label}: yaw-moment diagram, {KIND_TITLES.get(kind, kind)} "
                 "(hover a point)", "xlabel": "a_y / g [-]", "ylabel": "N / (m g l) [-]"},
        name)


def diagram_figure(rep: Report, case: Any, kind: str, name: str) -> Markup:
    """The static diagram (and, where computed, the control authority beside it)."""
    gl = grid_lines(case, kind)
    y = case.ymd
    auth = [_sel(y, kind, p) for p in ("authority_max", "authority_min")]
    two = all(a.size for a in auth)
    fig, axes = subplots(1, 2 if two else 1, figsize=(13.0 if two else 8.0, 5.5))
    ax = axes[0] if two else axes
    nb, ns = gl["n"].shape
    for i in range(nb):  # NaN breaks a matplotlib line: a gap, never bridged
        ax.plot(gl["ay"][i], gl["n"][i], "-", color=PALETTE[i % len(PALETTE)], lw=1.4,
                label=f"β {math.degrees(gl['beta'][i]):.1f}°")
    for j in range(ns):
        ax.plot(gl["ay"][:, j], gl["n"][:, j], "--", color="#555555", lw=0.8)
    ax.plot([], [], "--", color="#555555", lw=0.8, label="constant " + (
        "ΔT" if gl["steer_input"] == "torque_difference" else "δ"))
    bad = ~np.isfinite(gl["n"])
    if bad.any():
        ax.plot([], [], "x", color="red", label=f"{int(bad.sum())} point(s) not converged")
    for point, mk, colour in (("trim", "o", "black"), ("limit", "*", "#d62728")):
        ks = [int(k) for k in _sel(y, point=point, kind=kind) if bool(y["success"][k])]
        if ks:
            ax.plot([y["ay"][k] / gl["g"] for k in ks],
                    [y["yaw_moment"][k] / gl["norm"] for k in ks], mk, color=colour,
                    ms=9 if point == "limit" else 5, ls="none", label=point)
    ax.axhline(0.0, color="grey", lw=0.6)
    ax.set_xlabel("a_y / g [-]")
    ax.set_ylabel("N / (m g l) [-]")
    ax.set_title(f"{case.label}: {KIND_TITLES.get(kind, kind)}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    if two:
        ax2 = axes[1]
        for a, label, colour in ((auth[0], "largest N over ΔT", "#2ca02c"),
                                 (auth[1], "smallest N over ΔT", "#9467bd")):
            b = np.degrees(np.asarray(y["beta"])[a])
            n = np.where(np.asarray(y["success"])[a], np.asarray(y["yaw_moment"])[a],
                         np.nan) / gl["norm"]
            order = np.argsort(b)
            ax2.plot(b[order], n[order], "o-", color=colour, label=label)
        rows = np.isfinite(gl["n"]).any(axis=1)  # a beta whose every point failed: a gap
        lo, hi = np.full(rows.size, np.nan), np.full(rows.size, np.nan)
        lo[rows], hi[rows] = np.nanmin(gl["n"][rows], axis=1), np.nanmax(gl["n"][rows], axis=1)
        ax2.fill_between(np.degrees(gl["beta"]), lo, hi, where=rows, color="grey", alpha=0.25,
                         label="the diagram's N over its steering inputs")
        ax2.set_xlabel("β [deg]")
        ax2.set_ylabel("N / (m g l) [-]")
        ax2.set_title("Control authority of the torque differences")
        ax2.grid(True, alpha=0.3)
        ax2.legend(fontsize=7)
    return rep.figure(fig, name)


def derivative_rows(cases: list[Any]) -> list[dict[str, Any]]:
    """One row per case and diagram: the limit a_y, the derivatives at straight running and
    at the limit, Milliken's N_beta, N_r, N_steer, and the failed grid points."""
    rows = []
    for c in cases:
        for kind in diagrams_of(c):
            a, pre = c.attrs, f"ymd_{kind}_"
            si = grid_lines(c, kind)["steer_input"]
            unit = "N m/N m" if si == "torque_difference" else "N m/rad"
            rows.append({
                "case": c.label, "diagram": KIND_TITLES.get(kind, kind),
                "steer_input": "ΔT" if si == "torque_difference" else "δ",
                "limit_ay": a.get(pre + "limit_ay"),
                "dN_dbeta_straight": a.get(pre + "dN_dbeta_straight"),
                "dN_dsteer_straight": a.get(pre + "dN_dsteer_straight"),
                "dN_dbeta_limit": a.get(pre + "dN_dbeta_limit"),
                "dN_dsteer_limit": a.get(pre + "dN_dsteer_limit"),
                "N_beta": a.get(pre + "N_beta"), "N_r": a.get(pre + "N_r"),
                "N_steer": a.get(pre + "N_steer"), "steer_unit": unit,
                "failed": f"{a.get(pre + 'n_failed', 0)} of {a.get(pre + 'n_grid', 0)}",
                "note": a.get(pre + "reasons") or None})
    return rows


def failed_points(cases: list[Any]) -> list[dict[str, Any]]:
    """Every diagram point that did not converge (a gap in its figure)."""
    out = []
    for c in cases:
        y = c.ymd
        if not y:
            continue
        for k in np.flatnonzero(~np.asarray(y["success"], bool)):
            out.append({"case": c.label, "point": f"ymd[{int(k)}]",
                        "kind": f"{y['diagram'][k]} {y['point'][k]}",
                        "ax_target": None, "status": str(y["status"][k]),
                        "message": str(y["message"][k])[-300:]})
    return out


MAX_DIAGRAMS = 16
"""Cases whose diagrams the report draws (the derivative table has every case)."""


def ymd_section(rep: Report, cases: list[Any]) -> None:
    """The report's section of yaw-moment diagrams (nothing when no case has one)."""
    with_ymd = [c for c in cases if c.ymd]
    if not with_ymd:
        return
    body = html_text("<p>{}</p>", YMD_NOTE)
    cols = ["case", "diagram", "steer_input", "limit_ay", "dN_dbeta_straight",
            "dN_dsteer_straight", "dN_dbeta_limit", "dN_dsteer_limit", "N_beta", "N_r",
            "N_steer", "steer_unit", "failed", "note"]
    body += rep.table(derivative_rows(with_ymd), "ymd_derivatives", cols,
                      "dN/dβ and dN/d(steer): along the diagram's grid lines (the other "
                      "input held, the yaw rate following the lateral balance), at straight "
                      "running and at the limit; N_beta, N_r, N_steer: Milliken's "
                      "derivatives at straight running (the others held, the lateral "
                      "balance open). Steering unit: rad of road-wheel angle, or N m of "
                      "torque difference.")
    for c in with_ymd[:MAX_DIAGRAMS]:
        for kind in diagrams_of(c):
            name = f"ymd_{c.case_id[:12]}_{kind}"
            body += interactive_diagram(rep, c, kind, "i" + name)
            body += diagram_figure(rep, c, kind, name)
    if len(with_ymd) > MAX_DIAGRAMS:
        body += html_text("<p>The first {} of {} cases with diagrams are drawn; the table "
                          "has them all.</p>", MAX_DIAGRAMS, len(with_ymd))
    rep.section("ymd", "Yaw-moment diagrams", body)
