"""The rating vocabulary shared by every layer: the steering word and the critical speed.

Kept at the bottom of the layer stack (with :mod:`sbtv.errors` and :mod:`sbtv.units`) so
the problem layer that computes a steering index, the store that records its word and the
report that prints it use one definition (thesis eqs. 4.6, 4.7 and 4.11).
"""

from __future__ import annotations

import math

NEUTRAL_SI = 1e-4
"""Half-width of the neutral band of SI, rad/(m/s^2) (0.056 deg/g). The thesis gives no
threshold; this is an engineering estimate: an order of magnitude below the smallest
understeer gradients of road cars (about 1 deg/g = 1.7e-3 rad/(m/s^2), Gillespie,
*Fundamentals of Vehicle Dynamics*, ch. 6), and for an oversteering SI at its edge
eq. (4.11) gives v_crit = 171 m/s (616 km/h) at a 2.93 m wheelbase, far above any road
car's top speed, so a v_crit inside the band would only be a number from noise."""


def steering_word(si: float) -> str:
    """Understeer / neutral / oversteer / not determined for a steering index (eqs. 4.6,
    4.7, with the neutral band :data:`NEUTRAL_SI`): the one source of these words for the
    CLI, the HDF5 attributes and the report."""
    if not math.isfinite(si):
        return "not determined"
    if abs(si) <= NEUTRAL_SI:
        return "neutral"
    return "understeer" if si > 0 else "oversteer"


def critical_speed_text(si: float, wheelbase: float) -> str:
    """v_crit for people: "123.4 km/h", "none (understeer)", "none (neutral)" or
    "not determined"."""
    word = steering_word(si)
    if word == "oversteer":
        return f"{critical_speed(si, wheelbase) * 3.6:.1f} km/h"
    return "not determined" if word == "not determined" else f"none ({word})"


def critical_speed(si: float, wheelbase: float) -> float:
    """Eq. (4.11): sqrt(l / -SI) (m/s) for an oversteering SI (below -NEUTRAL_SI); NaN for
    understeer, neutral or an undetermined SI (there is no critical speed to give)."""
    if steering_word(si) != "oversteer":
        return float("nan")
    return float(math.sqrt(wheelbase / -si))


def bound_note(value: float, lo: float, hi: float) -> str:
    """`` AT ITS LOWER BOUND`` (or upper) when an optimum sits on its bound (within 1e-6 of
    the range): the optimiser was stopped by the range, not by the physics, so the true
    optimum may lie outside it."""
    tol = 1e-6 * max(abs(hi - lo), 1e-12)
    if abs(value - lo) <= tol:
        return "  AT ITS LOWER BOUND: the range, not the physics, stopped it"
    if abs(value - hi) <= tol:
        return "  AT ITS UPPER BOUND: the range, not the physics, stopped it"
    return ""
