"""Figure conventions shared by the quick-look plots and the report (bottom layer)."""

from __future__ import annotations

MARKERS = ["o", "^", "s", "D", "v", "<", ">", "p", "*", "X", "h", "d", "P", "8"]
"""Markers handed out to border-criterion combinations in order of appearance (thesis
figs. 5.6, 7.1, 8.5 mark each point by its criterion)."""


def criterion_key(border: list[str]) -> str:
    """One label for a point's set of active criteria (the most specific first)."""
    return "+".join(border) if border else "none"
