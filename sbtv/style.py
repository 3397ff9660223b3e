"""Figure conventions shared by the quick-look plots and the report (bottom layer)."""

from __future__ import annotations

MARKERS = ["o", "^", "s", "D", "v", "<", ">", "p", "*", "X", "h", "d", "P", "8"]
"""Markers handed out to border-criterion combinations in order of appearance (thesis
figs. 5.6, 7.1, 8.5 mark each point by its criterion)."""


def criterion_key(border: list[str]) -> str:
    """One label for a point's set of active criteria (the most specific first)."""
    return "+".join(border) if border else "none"


CRITERION_FAMILIES = (("s_x", "longitudinal slip"), ("s_y", "lateral slip"),
                      ("drive", "motor torque or power"), ("rack", "rack travel or force"),
                      ("brake", "brake-by-wire torque"))
"""The few families a figure's markers stand for (the codes of each point are in the hover
figure, the tables and the CLI): a g-g figure with 13-30 marker shapes, one per
combination of wheels and limits, could not be read."""


def criterion_family(border: list[str] | str) -> str:
    """The families of a point's criteria (a list of codes, or their ``+``-joined key), in
    the order of :data:`CRITERION_FAMILIES`, e.g. ``s_x+drive``; ``none`` without any."""
    codes = border.split("+") if isinstance(border, str) else list(border)
    found = set()
    for c in codes:
        if c.startswith("s_x"):
            found.add("s_x")
        elif c.startswith("s_y"):
            found.add("s_y")
        elif c in ("T", "P") or c.startswith(("T_", "P_")):
            found.add("drive")
        elif c.startswith(("rack", "F_rack")):
            found.add("rack")
        elif c.startswith("B"):
            found.add("brake")
        elif c and c != "none":
            found.add(c)
    order = [k for k, _ in CRITERION_FAMILIES]
    keys = sorted(found, key=lambda k: (order.index(k) if k in order else len(order), k))
    return "+".join(keys) or "none"


LINE_STYLES = ["-", "--", ":", "-."]
"""Line styles handed out to the values of a figure's second varying input."""
PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf", "#393b79", "#e6550d", "#31a354", "#843c39",
           "#7b4173", "#3182bd", "#fd8d3c", "#74c476", "#636363", "#ce6dbd"]
"""20 distinct colours for a figure's cases (matplotlib's 10-colour cycle repeated, so two
cases of one figure could share a colour)."""


CRITERION_KEY = (
    "Border criteria (what limits a point): s_x1 … s_x4 and s_y1 … s_y4 the longitudinal and "
    "lateral slip limit of wheel i (1 front left, 2 front right, 3 rear left, 4 rear right; "
    "drivability preset, or the guard above the tyre's peak with `off`); T a motor's torque "
    "(or regeneration torque) limit; P a motor's power limit; rack the rack's travel; F_rack "
    "the rack force available (static friction, plus the actuator in SbW and combined); "
    "rack_rear, F_rack_rear the same of a steered rear axle; B a brake-by-wire torque at its "
    "limit; none: no limit active (the tyres' own peaks bound the point).")
"""The key to the border-criterion codes, for every g-g plot and the CLI."""

MODE_COLOURS = {"sbw": "#1f77b4", "sbtv": "#ff7f0e", "combined": "#2ca02c"}
"""A mode's colour in every figure (others take the next of :data:`CYCLE` in study order)."""
CYCLE = ["#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf"]


def mode_colours(modes: list[str]) -> dict[str, str]:
    """Colours for ``modes`` (study order): the thesis modes' fixed ones, then the cycle."""
    out, k = {}, 0
    for m in modes:
        if m in MODE_COLOURS:
            out[m] = MODE_COLOURS[m]
        else:
            out[m] = CYCLE[k % len(CYCLE)]
            k += 1
    return out
