"""How the report's tables show a column: a header a person reads (name and unit) and the
rounding the number deserves. The CSV files keep the machine names and every digit.

Rounding is to what the model can claim, not to what the solver returns: PI and PI_acc to
0.1 (m/s²)² (the envelope's discretisation error is <= 0.2 %, about 0.1 on a PI of 60:
README, benchmarks/envelope.py), accelerations to 0.01 m/s², SI to 0.0001 rad/(m/s²) (the
neutral band is 0.0005), changes to 0.1 %, speeds to 1 km/h, torque to 1 N m. A value that
could not be computed shows as ``-`` (as the command line prints it), never ``nan``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

COLUMNS: dict[str, tuple[str, str]] = {
    "case": ("case", ""), "kind": ("kind", ""), "mode": ("mode", ""),
    "operating_point": ("operating point", ""), "rank": ("rank", "d"),
    "architecture": ("architecture", ""),
    "speed_kph": ("speed [km/h]", ".0f"), "mu": ("μ [-]", ".2g"),
    "PI": ("PI [(m/s²)²]", ".1f"), "PI_acc": ("PI_acc [(m/s²)²]", ".1f"),
    "PI_friction": ("PI, friction bracket [(m/s²)²]", ""),
    "PI_acc_friction": ("PI_acc, friction bracket [(m/s²)²]", ""),
    "dPI_%": ("ΔPI [%]", "+.1f"), "dPI_acc_%": ("ΔPI_acc [%]", "+.1f"),
    "ay_max": ("a_y,max [m/s²]", ".2f"), "ay_max_ratio": ("a_y,max ratio [-]", ".3f"),
    "SI": ("SI [rad/(m/s²)]", "+.4f"), "SI_word": ("steering", ""),
    "SI_note": ("SI note", ""), "v_crit_kph": ("v_crit [km/h]", ".0f"),
    "v_crit_eigen": ("v_crit, eigenvalues [km/h]", ""),
    "points": ("points", "d"), "failed_points": ("failed points", "d"),
    "unstable_points": ("unstable (ΔT held)", "d"),
    "unstable_closed": ("unstable (closed loop)", "d"), "status": ("status", ""),
    "gate": ("stability gate", ""), "multistart": ("multi-start improved", ""),
    "parameter": ("parameter", ""), "unit": ("unit", ""), "metric": ("rating", ""),
    "base_value": ("base value", ".4g"), "step": ("step", ".3g"), "value": ("value", ".4g"),
    "difference": ("difference", ".3g"), "difference_percent": ("difference [%]", "+.2f"),
    "elasticity": ("elasticity [-]", "+.3f"), "derivative": ("derivative", ".3g"),
    "method": ("method", ""), "point": ("point", ""), "ax_target": ("a_x target [m/s²]", ".2f"),
    "message": ("message", ""),
    # yaw-moment diagrams (sbtv.report.ymd): moments to 100 N m per unit (a few per cent of
    # the slopes, which the single-track check holds to 3 %), a_y to 0.01 m/s^2
    "diagram": ("diagram", ""), "steer_input": ("steering input", ""),
    "limit_ay": ("limit a_y [m/s²]", ".2f"),
    "dN_dbeta_straight": ("dN/dβ, straight [N m/rad]", ".3g"),
    "dN_dsteer_straight": ("dN/d(steer), straight [N m per unit]", ".3g"),
    "dN_dbeta_limit": ("dN/dβ, limit [N m/rad]", ".3g"),
    "dN_dsteer_limit": ("dN/d(steer), limit [N m per unit]", ".3g"),
    "N_beta": ("N_β [N m/rad]", ".3g"), "N_r": ("N_r [N m s/rad]", ".3g"),
    "N_steer": ("N_steer [N m per unit]", ".3g"), "steer_unit": ("steering unit", ""),
    "failed": ("failed grid points", ""), "note": ("note", ""),
}
"""Column key -> (header, format spec for numbers; "" leaves the value as text)."""
NOTE_COLUMNS = frozenset({"SI_note", "message", "note"})
"""Columns whose text becomes a numbered footnote under the table (the cell shows its
number), so one long note does not wrap a row over many lines."""
_METRICS = {"pi": ("PI", "(m/s²)²"), "pi_acc": ("PI_acc", "(m/s²)²"),
            "ay_max": ("a_y,max", "m/s²"), "si": ("SI", "rad/(m/s²)")}


def header(key: str) -> str:
    """The header of column ``key`` (the sensitivity pivot's ``e_<metric>`` and
    ``d_<metric>`` columns name their rating and unit)."""
    if key in COLUMNS:
        return COLUMNS[key][0]
    kind, _, metric = key.partition("_")
    if kind in ("e", "d") and metric in _METRICS:
        name, unit = _METRICS[metric]
        return f"elasticity of {name} [-]" if kind == "e" else f"∂{name}/∂p [{unit} per unit]"
    return key.replace("_", " ")


def cell(key: str, value: Any) -> str:
    """``value`` of column ``key`` as the table shows it."""
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, int | float | np.integer | np.floating):
        v = float(value)
        if not math.isfinite(v):
            return "-"
        spec = COLUMNS.get(key, ("", ""))[1]
        if key.startswith("e_"):
            spec = "+.3f"
        elif not spec:
            spec = ".4g"
        if spec == "d":
            return f"{int(round(v))}"
        text = f"{v:{spec}}"
        return "0.0" if text in ("-0.0", "+0.0") and spec.endswith(".1f") else text
    text = str(value)
    return "-" if text in ("nan", "NaN") else text
