"""The report of a study results file: its sections in order."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from markupsafe import Markup

from sbtv.ratings import steering_word
from sbtv.report.architectures import architecture_ranking
from sbtv.report.columns import cell
from sbtv.report.figures import (
    envelope_figure,
    has_outputs,
    interactive_envelopes,
    steering_figure,
    tornado,
    xy_figure,
)
from sbtv.report.optimisation import optimisation
from sbtv.report.page import Report, count_points, html_text, provenance
from sbtv.report.sensitivity import sensitivity_pivot
from sbtv.report.sweeps import MAX_LINES, sweeps
from sbtv.report.ymd import failed_points as ymd_failed_points
from sbtv.report.ymd import ymd_section
from sbtv.style import CRITERION_KEY, mode_colours


def case_rows(cases: list[Any]) -> list[dict[str, Any]]:
    rows = []
    for c in cases:
        a = c.attrs
        vc = a.get("critical_speed", float("nan"))
        rows.append({"case": c.label, "kind": a.get("kind"), "mode": a.get("mode"),
                     "speed_kph": a.get("speed_kph"), "mu": a.get("mu"),
                     "PI": a.get("performance_index"), "PI_acc": a.get("performance_index_acc"),
                     "ay_max": a.get("ay_max"), "SI": a.get("steering_index"),
                     "SI_word": (steering_word(a.get("steering_index", float("nan")))
                                 if c.steering else "-"),
                     "v_crit_kph": vc * 3.6 if isinstance(vc, float) else vc,
                     "v_crit_eigen": v_crit_eigen_text(a),
                     "points": a.get("n_points"), "failed_points": a.get("n_failed"),
                     "unstable_points": count_points(c.envelope, "stability", "unstable"),
                     "unstable_closed": count_points(c.envelope, "stability_closed", "unstable"),
                     "status": a.get("status"), "case_id": c.case_id,
                     "multistart": (f"{int(a['multistart_improved'])} of "
                                    f"{int(a['multistart_checked'])}"
                                    if "multistart_checked" in a else None),
                     "PI_friction": friction_bracket_text(a, "performance_index"),
                     "PI_acc_friction": friction_bracket_text(a, "performance_index_acc")})
    return rows


KC_NOTE = ("The loaded wheels' steering-axis geometry at every converged point, against the "
           "road (the model outputs kingpin_offset1..4, mech_trail1..4, caster1..4, "
           "kpi1..4, scrub_radius1..4, wheel_travel1..4, and against the body "
           "roll_centre1..4, anti_brake1..4, anti_drive1..4, spring_ratio1..4; "
           "sbtv/model/kc.py defines them). "
           "With kinematics = \"hardpoints\" the axis is the linkage's instantaneous "
           "screw axis and migrates with travel and steer; with the kingpin model it is "
           "fixed to the upright. `sbtv kinematics` prints the axle's table against wheel "
           "and rack travel.")

V_CRIT_AGREE = 0.1
"""Relative difference up to which SI's v_crit and the eigenvalues' (rack held) agree."""


def v_crit_eigen_text(attrs: Any) -> str | None:
    """The eigenvalue critical speeds (rack held; free racks with ΔT held) in km/h and
    whether SI's v_crit agrees with them (within :data:`V_CRIT_AGREE` of the held one);
    None when the case has none (no steering characteristic, or an older file)."""
    if "critical_speed_eigen_held" not in attrs:
        return None

    def one(loop: str) -> str:
        v = attrs.get(f"critical_speed_eigen_{loop}", float("nan"))
        why = str(attrs.get(f"critical_speed_eigen_{loop}_reason", ""))
        if isinstance(v, float) and np.isfinite(v):
            return f"{v * 3.6:.0f}"
        if why.startswith("unstable already"):  # e.g. a free rack's shimmy
            return "≤ " + why.rsplit(", ", 1)[-1].replace(" km/h", "")
        return "none" if why.startswith("stable") else "-"

    held, free = one("held"), one("open")
    text = f"{held} held" + (f", {free} free" if free != "-" else "")
    vc = attrs.get("critical_speed", float("nan"))
    vh = attrs.get("critical_speed_eigen_held", float("nan"))
    if isinstance(vc, float) and np.isfinite(vc):
        agree = isinstance(vh, float) and np.isfinite(vh) and abs(vc / vh - 1) <= V_CRIT_AGREE
        text += "; SI's agrees" if agree else "; SI's disagrees"
    elif isinstance(vh, float) and np.isfinite(vh):
        text += "; SI has none"
    return text


def friction_bracket_text(attrs: Any, key: str) -> str | None:
    """``lo to hi`` of a rating's rack-friction bracket (``[envelope] friction_bracket``:
    friction opposing and assisting), each edge followed by its envelope's failed-point
    count when it had any; None when the case has no bracket."""
    edges = []
    for edge in ("opposing", "assisting"):
        v = attrs.get(f"{key}_friction_{edge}")
        if v is None:
            return None
        text = cell("PI", v)
        failed = attrs.get(f"failed_points_friction_{edge}", 0.0)
        if np.isfinite(failed) and failed > 0:
            text += f" ({int(failed)} failed)"
        edges.append(text)
    return " to ".join(edges)


def study_order(res: Any) -> list[str]:
    """Case ids in the order the study file declares them."""
    try:
        return [c["id"] for c in json.loads(res.attrs.get("study_resolved", "{}"))["cases"]]
    except (KeyError, TypeError, ValueError):
        return []


MAIN_INDEX = {"first-order": "variance_share", "dgsm": "bound_ST", "sobol": "ST",
              "morris": "mu_star"}
"""The index each method's bar chart shows."""


def uncertainty_section(rep: Report, name: str, rec: dict[str, Any]) -> Any:
    """An [[uncertainty]] analysis: the verdicts, the ratings with their bands, the indices
    (table and bars per metric) and the comparisons."""
    plan = rec["plan"]
    method = plan["method"]
    laws = "; ".join(f"{p}: {law['dist']} [{law['low']:.4g}, {law['high']:.4g}]"
                     for p, law in zip(plan["parameters"], plan["laws"], strict=True))
    body = html_text("<p>{} over {} parameter(s), {} (seed {}): {}</p>", method,
                     len(plan["parameters"]), f"{plan['samples']} samples" if method !=
                     "first-order" else "exact gradients of one envelope per case",
                     plan["seed"], laws)
    verdicts = [r["verdict"] for r in rec.get("comparisons", [])]
    if verdicts:
        body += html_text("<ul>{}</ul>", Markup("".join(
            html_text("<li>{}</li>", v) for v in verdicts)))
    body += rep.table(rec.get("ratings", []), f"uncertainty_{name}_ratings",
                      ["mode", "speed_kph", "mu", "metric", "value", "mean", "sd", "p5",
                       "p50", "p95", "n"],
                      "Ratings with their uncertainty: value (nominal, first-order only), "
                      "mean and standard deviation, 5/50/95 % of the samples, the samples "
                      "computed (a failed sample is left out and not counted).")
    idx = rec.get("indices", [])
    if idx:
        body += rep.table(idx, f"uncertainty_{name}_indices",
                          ["mode", "speed_kph", "metric", "parameter", "index", "value", "conf",
                           "gradient"],
                          "Indices per parameter: variance_share (first-order: (g_i sd_i)^2 "
                          "/ sd^2), nu and bound_ST (DGSM: E[(df/dtheta)^2] and its bound of "
                          "the total Sobol index), S1 and ST (Sobol, 95 % bootstrap "
                          "interval), mu_star and sigma (Morris, per unit of probability).")
        main = MAIN_INDEX.get(method)
        rows = [{**r, "elasticity": r["value"]} for r in idx if r["index"] == main]
        colours = mode_colours(list(dict.fromkeys(str(r["mode"]) for r in rows)))
        label = {"variance_share": "share of the variance, first order ((g_i sd_i)² / sd²)",
                 "bound_ST": "DGSM bound of the total Sobol index (C_i ν_i / D)",
                 "ST": "total Sobol index S_T", "mu_star": "Morris μ* (per unit of "
                 "probability)"}.get(str(main), str(main))
        for metric in dict.fromkeys(str(r["metric"]) for r in rows):
            body += tornado(rep, rows, f"uncertainty_{name}_{metric}", metric, colours,
                            xlabel=label, title=f"{method}: {metric} ({name})")
    comp = rec.get("comparisons", [])
    if comp:
        body += rep.table(comp, f"uncertainty_{name}_comparisons",
                          ["a", "b", "speed_kph", "mu", "metric", "p_greater", "n", "verdict"],
                          "Comparisons: P(A > B) over the samples both computed (the same "
                          "vehicles for every mode); robust at >= 95 % either way.")
    return body


def study_report(rep: Report, res: Any, cases: list[Any]) -> None:
    order = {cid: k for k, cid in enumerate(study_order(res))}
    cases = sorted(cases, key=lambda c: order.get(c.case_id, len(order)))  # study order
    architecture_ranking(rep, cases)
    cols = ["case", "kind", "mode", "speed_kph", "mu", "PI", "PI_acc", "ay_max", "SI",
            "v_crit_kph", "points", "failed_points", "unstable_points", "unstable_closed",
            "status"]
    rows = case_rows(cases)
    note = ""
    if any(r["v_crit_eigen"] is not None for r in rows):
        cols.insert(cols.index("v_crit_kph") + 1, "v_crit_eigen")
        note += (" v_crit, eigenvalues: the lowest speed at which the straight-running "
                 "point's linearised motion turns unstable, with every rack held (the steer "
                 "fixed, as SI's v_crit = sqrt(l/-SI) assumes) and with the racks the "
                 "torque difference steers free (ΔT held); none: stable at every speed "
                 "the car runs straight; 'SI's disagrees': SI's v_crit is more than 10 % "
                 "off the held one, so it is not this model's stability limit "
                 "(docs/stability.md).")
    if any(r["multistart"] not in (None, "0 of 0") for r in rows):
        cols.insert(cols.index("failed_points") + 1, "multistart")
        note += (" Multi-start: points solved again from their neighbours and the mirrored "
                 "rack where the neighbours disagreed (a dent below their chord, a rack "
                 "of the other sign), improved of checked.")
    if any(r["PI_friction"] is not None for r in rows):
        cols[6:6] = ["PI_friction", "PI_acc_friction"]
        note += (" Friction bracket: the rating with the rack's static friction band "
                "opposing the steer into the turn, to it assisting at the optimiser's "
                "choice; PI and PI_acc are the nominal, with no friction (docs/stability.md).")
    rep.section("cases", "Cases and ratings",
                rep.table(rows, "cases", cols,
                          "Unstable: converged envelope points whose linearised motion "
                          "has an eigenvalue with real part ≥ 1e-3 1/s (SbW: rack held; "
                          "SbTV, combined: rack free, ΔT held; closed loop: the stated ΔT "
                          "loop on rack position). SI is negative when oversteering; "
                          "v_crit only for oversteer. -: not computed." + note))
    ok = [c for c in cases if c.attrs.get("status") == "ok" and c.envelope]
    sweeps(rep, cases)
    # g-g envelopes: overlay by mode when few cases, otherwise one figure per mode
    body = html_text("<p class=\"key\">{}</p>", CRITERION_KEY)
    modes = list(dict.fromkeys(str(c.attrs.get("mode")) for c in ok))
    groups = {"all": ok} if len(ok) <= 8 else {
        m: [c for c in ok if c.attrs.get("mode") == m] for m in modes}
    for g, cs in groups.items():
        if len(cs) > MAX_LINES:
            cs = cs[:MAX_LINES]
            body += html_text("<p>{}: the first {} cases of {} in study order (the cases "
                              "table has them all; a sweep or scan is in its own section)."
                              "</p>", g, MAX_LINES,
                              len([c for c in ok if g == "all" or c.attrs.get("mode") == g]))
        body += interactive_envelopes(rep, cs, f"ienvelope_{g}",
                                       f"Performance envelopes ({g}): hover a point")
        body += envelope_figure(rep, cs, f"envelope_{g}", f"Performance envelopes ({g})")
    rep.section("envelopes", "g-g envelopes with border criteria", body or "none")
    st = [c for c in ok if c.steering]
    if st:
        rep.section("steering", "Steering characteristics",
                    steering_figure(rep, st[:12], "steering"))
    if ok:
        sel = ok[:12]
        body = xy_figure(rep, sel, "torque_difference", "ay", "torque_difference",
                          "a_y [m/s²]", "Δtrq (right − left) [N m]",
                          "Torque-difference demand (thesis fig. 7.2)", split_braking=True)
        body += xy_figure(rep, sel, "rack_position", "ax", "rack", "a_x [m/s²]",
                           "rack position [mm]", "Rack position over a_x (thesis fig. 7.4)",
                           yscale=1e3)
        rep.section("demand", "Torque-difference demand and rack position", body)
        withstab = [c for c in sel if "max_real_eigenvalue" in c.envelope]
        if withstab:
            body = xy_figure(rep, withstab, "stability_max_real", "ax", "max_real_eigenvalue",
                              "a_x [m/s²]", "largest real part of the eigenvalues [1/s]",
                              "Point stability (> 0: unstable)")
            body += xy_figure(rep, withstab, "rack_stiffness", "ax", "rack_stiffness",
                               "a_x [m/s²]", "rack self-centring stiffness dQ_u/du [kN/m]",
                               "Frozen rack stiffness: < 0 self-centres", yscale=1e-3)
            rep.section("stability", "Point stability and rack self-centring", body)
        kc = [c for c in sel if has_outputs(c, "kingpin_offset1", "mech_trail1", "caster1")]
        if kc:
            body = html_text("<p>{}</p>", KC_NOTE)
            for wheel, side in ((1, "front left"), (2, "front right")):
                body += xy_figure(rep, kc, f"kc_kingpin_offset{wheel}", "ay",
                                  f"kingpin_offset{wheel}", "a_y [m/s²]",
                                  "kingpin offset [mm]",
                                  f"Kingpin offset at wheel-centre height, {side}", yscale=1e3)
                body += xy_figure(rep, kc, f"kc_mech_trail{wheel}", "ay",
                                  f"mech_trail{wheel}", "a_y [m/s²]",
                                  "mechanical trail [mm]", f"Mechanical trail, {side}",
                                  yscale=1e3)
            rep.section("kinematics", "Steering-axis geometry at the envelope points", body)
    ymd_section(rep, cases)
    for name, rows in res.sensitivity.items():
        if not rows:
            continue
        body = sensitivity_pivot(rep, name, rows)
        cols = ["parameter", "unit", "mode", "metric", "base_value", "step", "value",
                "difference", "difference_percent", "elasticity", "method"]
        body += rep.table(rows, f"sensitivity_{name}", cols, f"All rows of {name}")
        colours = mode_colours(list(dict.fromkeys(str(r["mode"]) for r in rows)))
        for metric in dict.fromkeys(str(r["metric"]) for r in rows):
            body += tornado(rep, rows, f"tornado_{name}_{metric}", metric, colours)
        rep.section(f"sens_{name}", f"Sensitivity: {name}", body)
    for name, rec in res.uncertainty.items():
        rep.section(f"unc_{name}", f"Uncertainty: {name}", uncertainty_section(rep, name, rec))
    for name, rec in res.optimisation.items():
        rep.section(f"opt_{name}", f"Optimisation: {name}", optimisation(rep, name, rec))
    fails = []
    for c in cases:
        if c.attrs.get("status") != "ok":
            fails.append({"case": c.label, "point": "(whole case)", "kind": "",
                          "ax_target": None, "status": "failed",
                          "message": str(c.attrs.get("error", ""))[-300:]})
        for part in ("envelope", "steering"):
            tab = getattr(c, part)
            if not tab:
                continue
            for k in np.flatnonzero(~np.asarray(tab["success"], bool)):
                fails.append({"case": c.label, "point": f"{part}[{k}]",
                              "kind": str(tab["kind"][k]), "ax_target": float(tab["ax_target"][k]),
                              "status": str(tab["status"][k]), "message": str(tab["message"][k])})
    fails += ymd_failed_points(cases)
    rep.section("failures", f"Failed points and cases ({len(fails)})",
                rep.table(fails, "failures", ["case", "point", "kind", "ax_target", "status",
                                              "message"]) if fails else
                "Every point and case converged.")
    rep.section("provenance", "Provenance", provenance(res.attrs))
