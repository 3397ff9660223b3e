"""Unit conversions at the edges (study files, CLI, plots). Inside sbtv everything is SI."""

from __future__ import annotations

import math

KPH = 1.0 / 3.6
"""One km/h in m/s."""
DEG = math.pi / 180.0
"""One degree in rad."""
G0 = 9.80665
"""Standard gravity (m/s^2), only for displaying accelerations in g."""


def kph_to_mps(v_kph: float) -> float:
    """Speed in km/h -> m/s."""
    return v_kph * KPH


def mps_to_kph(v_mps: float) -> float:
    """Speed in m/s -> km/h."""
    return v_mps / KPH


def display(value: float, unit: str) -> tuple[float, str]:
    """A value in a friendlier unit for humans (angles in deg, small lengths in mm)."""
    if unit == "rad":
        return value / DEG, "deg"
    if unit == "rad/m":
        return value / DEG / 1000.0, "deg/mm"
    if unit == "m" and abs(value) < 0.2:
        return value * 1000.0, "mm"
    return value, unit
