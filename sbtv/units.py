"""Unit conversions at the edges (study files, CLI, plots). Inside sbtv everything is SI."""

from __future__ import annotations

import math
import re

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


INPUT_UNITS: dict[str, tuple[str, float]] = {
    "mm": ("m", 1e-3), "cm": ("m", 1e-2), "m": ("m", 1.0),
    "deg": ("rad", DEG), "rad": ("rad", 1.0),
    "deg/mm": ("rad/m", DEG * 1000.0), "rad/m": ("rad/m", 1.0),
    "N": ("N", 1.0), "kN": ("N", 1e3), "Nm": ("N m", 1.0), "N m": ("N m", 1.0),
    "kNm": ("N m", 1e3), "W": ("W", 1.0), "kW": ("W", 1e3), "kg": ("kg", 1.0),
    "N/m": ("N/m", 1.0), "N/mm": ("N/m", 1e3), "kN/m": ("N/m", 1e3),
    "Ns/m": ("N s/m", 1.0), "N s/m": ("N s/m", 1.0), "kgm^2": ("kg m^2", 1.0),
    "kg m^2": ("kg m^2", 1.0), "m/s^2": ("m/s^2", 1.0), "%": ("-", 0.01),
    "m/s": ("m/s", 1.0), "kph": ("m/s", KPH), "km/h": ("m/s", KPH),
}
"""Units a command-line value may carry (``--set front.spacer_width=35mm``): the SI unit
each converts to and its factor."""


def parse_quantity(text: str, si_unit: str) -> float:
    """``text`` (a number, optionally followed by a unit of :data:`INPUT_UNITS`, e.g.
    ``35mm``, ``7 deg``) in the SI unit ``si_unit``; raises ValueError naming the units that
    fit."""
    # ASCII digits only: float() takes "٣" (an Arabic-Indic three) as 3
    m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*", text,
                     flags=re.ASCII)
    if m is None:
        raise ValueError(f"a number, optionally with a unit ({', '.join(units_for(si_unit))})")
    number, unit = float(m.group(1)), m.group(2)
    if not unit or unit == si_unit:
        return number
    if unit not in INPUT_UNITS or INPUT_UNITS[unit][0] != si_unit:
        raise ValueError(f"a value in {si_unit} (units: {', '.join(units_for(si_unit))})")
    return number * INPUT_UNITS[unit][1]


def units_for(si_unit: str) -> list[str]:
    """The input units that convert to ``si_unit`` (the SI unit first)."""
    return [si_unit, *[u for u, (s, _) in INPUT_UNITS.items() if s == si_unit and u != si_unit]]


def display(value: float, unit: str) -> tuple[float, str]:
    """A value in a friendlier unit for humans (angles in deg, small lengths in mm)."""
    if unit == "rad":
        return value / DEG, "deg"
    if unit == "rad/m":
        return value / DEG / 1000.0, "deg/mm"
    if unit == "m" and abs(value) < 0.2:
        return value * 1000.0, "mm"
    return value, unit


def speed_kph(text: str) -> float:
    """A command-line speed in km/h: a plain number is km/h (the CLI's unit), one with a
    unit (``50kph``, ``50km/h``, ``13.9m/s``) is converted; raises ValueError."""
    return mps_to_kph(parse_quantity(text, "m/s")) if re.search(r"[a-zA-Z/]", text) \
        else float(text)


def plural(n: int, word: str, many: str | None = None) -> str:
    """``"1 case"``, ``"3 cases"``."""
    return f"{n} {word if n == 1 else (many or word + 's')}"
