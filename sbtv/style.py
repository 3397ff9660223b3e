"""Figure conventions shared by the quick-look plots and the report (bottom layer)."""

from __future__ import annotations

MARKERS = ["o", "^", "s", "D", "v", "<", ">", "p", "*", "X", "h", "d", "P", "8"]
"""Markers handed out to border-criterion combinations in order of appearance (thesis
figs. 5.6, 7.1, 8.5 mark each point by its criterion)."""


def criterion_key(border: list[str]) -> str:
    """One label for a point's set of active criteria (the most specific first)."""
    return "+".join(border) if border else "none"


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
