"""Exports of a results file: envelope points as CSV / JSON, g-g-v files that racing-line
tools load as they are, and the yaw-moment diagrams' points as CSV (``ymd-csv``,
:data:`YMD_COLUMNS`).

``ggv-csv`` — TUM's ``global_racetrajectory_optimization`` (through
``trajectory_planning_helpers.import_veh_dyn_info``: ``np.loadtxt(fh, comments='#',
delimiter=",")``, three columns, then ``calc_vel_profile``). Two files:

* ``<out>`` (``v_mps, ax_max_mps2, ay_max_mps2``), the **tyre** limits: that tool uses
  ``ax_max`` for braking as well as for accelerating (capped by the machines' file on the
  accelerating side) and adds the drag deceleration F_D/m itself. So
  ``ax_max = |a_x,min| - F_D/m`` (the braking limit with the drag that helped it removed)
  and ``ay_max`` is the envelope's a_y where the tyres carry no net longitudinal force,
  a_x = -F_D/m (linear between the two converged envelope points around it; the tool's
  combined-slip model takes ay_max at zero tyre a_x);
* ``<stem>.ax_max_machines.csv`` (``v_mps, ax_max_machines_mps2``), the **drive** limit
  without drag: ``a_x,max + F_D/m`` (the motors' torque and power, and the driven tyres'
  traction or slip limits where they bind first; rolling resistance stays in as a loss).

Both carry a ``#`` header (vehicle, mode, mu, slip limits, frame, sbtv version, date, the
semantics above), which the tool's ``comments='#'`` skips. Rows are the study's speeds,
ascending; the tool interpolates (``np.interp``, constant outside).

``ggv-polar`` — TUM's ``online_3D_racing_line_planning`` (``src/ggManager.py``): a folder per
frame (``vehicle_frame``, ``velocity_frame``) with ``v_list.npy`` (m/s), ``g_list.npy``
(apparent gravity g~ = g + a_z, m/s^2: the cases' ``gravity``), ``alpha_list.npy``
(rad, :data:`ALPHA_POINTS` equidistant in [-pi, pi], alpha = atan2(a_x, a_y)),
``rho.npy`` (V x g x alpha:
the envelope's radius, total accelerations as the planner uses them, drag and rolling
resistance included, the left-hand envelope mirrored to a_y < 0), and the diamond the
planner uses by default, per (V, g): ``gg_exponent``, ``ax_min`` (< 0), ``ax_max``,
``ay_max`` (``.npy``, V x g), fitted here inside the envelope (:func:`fit_diamond`; the
fit's inscribed check and area ratio are in ``sbtv_ggv.json``). The velocity frame uses
each point's own a_t = v' and a_n = r v (``a_tangential``, ``a_normal``; the vehicle frame
rotated by the point's side slip).

Selection (both g-g-v formats): the cases of one mode and one mu, one per speed (and
gravity); several modes or friction levels need ``mode`` / ``mu``; several variants at a
speed (grid points, slip presets, envelope settings) need ``case`` (a label pattern); a
selection that matches nothing, a failed or partial envelope, or a solver-comparison file
is an error (:class:`sbtv.errors.ConfigError`), never a header-only file.
"""

from __future__ import annotations

import csv
import datetime as _dt
import fnmatch
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sbtv.errors import ConfigError

FORMATS = ("csv", "json", "ggv-csv", "ggv-polar", "ymd-csv")
ALPHA_POINTS = 721
"""Polar angles of ``ggv-polar`` in [-pi, pi] (0.5 deg apart; the planner's own generator
uses 250 and reads any number from ``alpha_list.npy``): sbtv's envelopes have kinks where a
limit switches, and at 250 angles the chord across the sharpest of them (SbTV's braking-side
a_y peak at 150 km/h) fell 2.3 % inside the envelope's own point."""
USABLE = ("ok", "warning")
"""Case statuses whose envelope is complete (``warning``: only the SI was not determined)."""


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, float | np.floating):
        return None if not math.isfinite(float(v)) else float(v)
    if isinstance(v, np.integer | np.bool_):
        return v.item()
    return v


def _converged_only(envelope: dict[str, Any]) -> dict[str, Any]:
    """The envelope table with every number of a point that did not converge NaN (its
    ``success`` and ``status`` beside it): an infeasible iterate is no a_x, a_y of the
    vehicle and must not read as one in an export."""
    if "success" not in envelope:
        return envelope
    bad = ~np.asarray(envelope["success"], bool)
    if not bad.any():
        return envelope
    out = dict(envelope)
    for k, v in envelope.items():
        a = np.asarray(v)
        if k != "success" and a.dtype.kind == "f" and a.shape[:1] == bad.shape:
            a = a.copy()
            a[bad] = np.nan
            out[k] = a
    return out


def _machines_path(out: Path) -> Path:
    """The ggv-csv's second file, beside ``out``."""
    return out.with_name(out.name.replace(".ggv.csv", "") + ".ax_max_machines.csv") \
        if out.name.endswith(".ggv.csv") else out.with_name(out.stem + "_ax_max_machines.csv")


def _check_targets(src: Path, fmt: str, out: Path, overwrite: bool) -> None:
    """Refuse, before any work, to write an export over its input, over any HDF5 file (a
    results file: never, ``--overwrite`` or not), or over an existing file or a non-empty
    folder without ``overwrite``."""
    import h5py

    targets = [out, _machines_path(out)] if fmt == "ggv-csv" else [out]
    for t in targets:
        if t.exists() and t.resolve() == src.resolve():
            raise ConfigError(str(t), "--out", "a file other than the results file it exports")
        if t.is_file() and h5py.is_hdf5(t):
            raise ConfigError(str(t), "--out", "a new file (this is an HDF5 file, perhaps a "
                              "results file, which an export never replaces)")
        if fmt == "ggv-polar":
            if t.exists() and not t.is_dir():
                raise ConfigError(str(t), "--out", "a folder for the ggv-polar export (this "
                                  "is a file)")
            if t.is_dir() and any(t.iterdir()) and not overwrite:
                raise ConfigError(str(t), "--out", "a new or empty folder (it holds files: "
                                  "--overwrite replaces the export in it)")
        elif t.is_dir():
            raise ConfigError(str(t), "--out", "a file path (this is a folder)")
        elif t.exists() and not overwrite:
            raise ConfigError(str(t), "--out", "a new file (it exists: --overwrite replaces "
                              "it)")


def _replace_with(out: Path, write: Any) -> None:
    """Call ``write(tmp)`` on a temporary name beside ``out`` and rename it over ``out``: a
    file is either the old one or the whole new one, never half written."""
    import os

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)


def export(path: str | Path, fmt: str, out: str | Path | None = None, mode: str | None = None,
           mu: float | None = None, case: str | None = None, overwrite: bool = False) -> Path:
    """Export ``path`` in format ``fmt`` to ``out`` (default next to the file); ``mode``,
    ``mu`` and ``case`` (a label pattern, ``fnmatch``) select the g-g-v's cases. Returns the
    file (``ggv-polar``: the folder) written.

    An existing output is replaced only with ``overwrite``, and never when it is the input
    or an HDF5 file; every file is written under a temporary name and renamed."""
    from sbtv.store import open_results
    from sbtv.store.hdf5 import check_results_file

    if fmt not in FORMATS:
        raise ConfigError("<command line>", "--format", f"one of {list(FORMATS)}", fmt)
    import h5py

    from sbtv.store.hdf5 import parts_dir

    path = Path(path)
    if not (parts_dir(path) / "header.h5").is_file():  # else an interrupted run: its parts
        path = check_results_file(path)
        with h5py.File(path, "r") as f:
            if f.attrs.get("kind", "study") == "solver_comparison":
                raise ConfigError(str(path), "<file>", "a study's results file (this is a "
                                  "solver comparison: `sbtv report` shows it)")
    res = open_results(path)
    suffix = {"csv": ".csv", "json": ".json", "ggv-csv": ".ggv.csv", "ggv-polar": ".ggv",
              "ymd-csv": ".ymd.csv"}[fmt]
    out = Path(out) if out else path.with_suffix(suffix)
    _check_targets(path, fmt, out, overwrite)
    if fmt in ("ggv-csv", "ggv-polar"):
        sel = select_ggv_cases(res, str(path), mode, mu, case)
        if fmt == "ggv-csv":
            return write_ggv_csv(sel, res, path, out)
        return write_ggv_polar(sel, res, path, out)
    if fmt == "ymd-csv":
        return write_ymd_csv(res, path, out)
    if fmt == "csv":
        def write_csv(tmp: Path) -> None:
            with open(tmp, "w", newline="") as f:
                w = csv.writer(f)
                w.writerow(["case_id", "label", "mode", "speed_kph", "mu", "ax_mps2",
                            "ay_mps2", "success", "status", "kind", "border"])
                for c in res.cases.values():
                    e = _converged_only(c.envelope)
                    for k in range(len(e.get("ax", []))):
                        w.writerow([c.case_id, c.label, c.attrs.get("mode"),
                                    c.attrs.get("speed_kph"), c.attrs.get("mu"),
                                    repr(float(e["ax"][k])), repr(float(e["ay"][k])),
                                    bool(e["success"][k]), e["status"][k], e["kind"][k],
                                    e["border"][k]])

        _replace_with(out, write_csv)
    else:
        cases: list[dict[str, Any]] = []
        doc = {"attrs": {k: _jsonable(v) for k, v in res.attrs.items()}, "cases": cases}
        for c in res.cases.values():
            cases.append({
                "case_id": c.case_id, "attrs": {k: _jsonable(v) for k, v in c.attrs.items()},
                "envelope": {k: _jsonable(v) for k, v in _converged_only(c.envelope).items()
                             if np.ndim(v) == 1}})
        _replace_with(out, lambda tmp: tmp.write_text(json.dumps(doc, indent=1)))
    return out


YMD_COLUMNS = ("case_id", "label", "mode", "speed_kph", "mu", "diagram", "point", "i_beta",
               "i_steer", "beta_deg", "steer_input", "steer", "steer_unit", "success",
               "status", "yaw_moment_nm", "yaw_moment_norm", "ay_mps2", "ay_g",
               "lateral_force_n", "road_wheel_angle_deg", "speed_point_kph", "yaw_rate_radps",
               "dT_front_nm", "dT_rear_nm", "message")
"""The columns of ``ymd-csv``: one row per diagram point, failed ones included (their values
``nan``, their status and message kept: a gap, never filled); ``yaw_moment_norm`` is
N / (m g l) and ``ay_g`` a_y / g, Milliken's axes; ``steer`` is in deg (road-wheel angle)
or N m (torque difference) as ``steer_unit`` says; ``i_beta`` / ``i_steer`` place a grid
point in its diagram (-1 for trim, limit, straight-running and authority points)."""


def write_ymd_csv(res: Any, path: Path, out: Path) -> Path:
    """Every yaw-moment-diagram point of the results file as CSV (:data:`YMD_COLUMNS`);
    refused when the file holds none."""
    cases = [c for c in res.cases.values() if c.ymd]
    if not cases:
        raise ConfigError(str(path), "<file>", "a results file with yaw-moment diagrams (a "
                          "study with a [ymd] table)")

    def num(v: Any) -> str:
        return repr(float(v))

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(YMD_COLUMNS)
            for c in cases:
                y, a = c.ymd, c.attrs
                g = float(a.get("gravity", 9.81))
                for k in range(len(y["point"])):
                    kind = str(y["diagram"][k])
                    norm = float(a.get(f"ymd_{kind}_normaliser", math.nan))
                    tv = str(y["steer_input"][k]) == "torque_difference"
                    steer = float(y["steer"][k])
                    n = float(y["yaw_moment"][k])
                    w.writerow([c.case_id, c.label, a.get("mode"), a.get("speed_kph"),
                                a.get("mu"), kind, y["point"][k], int(y["i_beta"][k]),
                                int(y["i_steer"][k]), num(math.degrees(y["beta"][k])),
                                y["steer_input"][k], num(steer if tv else math.degrees(steer)),
                                "N m" if tv else "deg", bool(y["success"][k]), y["status"][k],
                                num(n), num(n / norm), num(y["ay"][k]), num(y["ay"][k] / g),
                                num(y["lateral_force"][k]),
                                num(math.degrees(y["road_wheel_angle"][k])),
                                num(y["speed"][k] * 3.6), num(y["yaw_rate"][k]),
                                num(y["dT_front"][k]), num(y["dT_rear"][k]), y["message"][k]])

    _replace_with(out, write)
    return out


# ------------------------------------------------------------------------------ selection
_VARIANT_KEYS = ("overrides", "slip_limits", "envelope", "solver", "accelerating_only", "kind",
                 "architecture", "vehicle")


def select_ggv_cases(res: Any, src: str, mode: str | None, mu: float | None,
                     case: str | None) -> list[Any]:
    """The cases of one g-g-v (see module docstring), sorted by speed and gravity."""
    cases = [c for c in res.cases.values() if c.envelope]
    if case is not None:
        cases = [c for c in cases if fnmatch.fnmatchcase(c.label, case)]
        if not cases:
            raise ConfigError(src, "--case", "a pattern matching case labels (e.g. "
                              f"{_examples(res)})", case)
    modes = sorted({str(c.attrs.get("mode")) for c in cases})
    if mode is None:
        if len(modes) != 1:
            raise ConfigError(src, "--mode", f"one of {modes} (the file has several modes)"
                              if modes else "a file with computed envelopes")
        mode = modes[0]
    if mode not in modes:
        raise ConfigError(src, "--mode", f"one of {modes}", mode)
    cases = [c for c in cases if c.attrs.get("mode") == mode]
    mus = sorted({float(c.attrs.get("mu")) for c in cases})
    if mu is None:
        if len(mus) != 1:
            raise ConfigError(src, "--mu", f"one of {mus} (the file has several friction "
                              "levels)")
        mu = mus[0]
    if not any(math.isclose(mu, m) for m in mus):
        raise ConfigError(src, "--mu", f"one of {mus} (mode {mode})", mu)
    cases = [c for c in cases if math.isclose(float(c.attrs["mu"]), mu)]
    groups: dict[tuple[float, float], list[Any]] = {}
    for c in cases:
        groups.setdefault((float(c.attrs["speed_kph"]), _gravity(c)), []).append(c)
    for key, cs in groups.items():
        variants = {json.dumps({k: str(c.attrs.get(k)) for k in _VARIANT_KEYS}, sort_keys=True)
                    for c in cs}
        if len(variants) > 1:
            raise ConfigError(src, "--case", "a label pattern choosing one variant (at "
                              f"{key[0]:g} km/h there are {len(cs)}: "
                              f"{', '.join(sorted(c.label for c in cs)[:6])})")
    chosen = [groups[k][0] for k in sorted(groups)]
    bad = [c for c in chosen if c.attrs.get("status") not in USABLE]
    if bad:
        raise ConfigError(src, "<cases>", "complete envelopes (a g-g-v is not made of failed "
                          "or partial ones)", ", ".join(f"{c.label}: {c.attrs.get('status')}"
                                                        for c in bad))
    return chosen


def _examples(res: Any) -> str:
    labels = sorted(c.label for c in res.cases.values())[:3]
    return ", ".join(repr(x) for x in labels)


def _gravity(case: Any) -> float:
    g = case.attrs.get("gravity")
    return float(g) if isinstance(g, int | float) else float("nan")


def _drag(case: Any) -> float:
    d = case.attrs.get("drag_deceleration")
    if not isinstance(d, int | float) or not math.isfinite(d):
        raise ConfigError(str(case.label), "drag_deceleration", "a results file written by "
                          "sbtv >= the g-g-v export (re-run the study: the drag per case is "
                          "needed to remove it)")
    return float(d)


def _header(res: Any, path: Path, cases: list[Any], what: list[str]) -> list[str]:
    from sbtv import __version__

    a = cases[0].attrs
    env = a.get("envelope", "{}")
    frame = json.loads(env).get("frame", "vehicle") if isinstance(env, str) else "vehicle"
    return [f"sbtv {__version__} g-g-v export, {_dt.datetime.now(_dt.UTC).isoformat()}",
            f"results: {path.name} (study {res.attrs.get('study_name', '?')})",
            f"vehicle: {a.get('vehicle')}; overrides: {a.get('overrides')}",
            f"mode: {a.get('mode')}; mu: {a.get('mu')}; slip limits: {a.get('slip_limits')}; "
            f"envelope frame: {frame}",
            *what]


def _converged(case: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a_x, a_y and the case's own point order of the converged envelope points, by a_x."""
    e = case.envelope
    ok = np.asarray(e["success"], bool)
    ax, ay = np.asarray(e["ax"], float)[ok], np.asarray(e["ay"], float)[ok]
    order = np.argsort(ax)
    return ax[order], ay[order], np.flatnonzero(ok)[order]


def ay_at(case: Any, ax_target: float) -> float:
    """The envelope's a_y at ``ax_target`` (m/s^2): linear between the two converged points
    around it (a point of the curve, not an extrapolation: outside the a_x range is an
    error)."""
    ax, ay, _ = _converged(case)
    if not ax[0] <= ax_target <= ax[-1]:
        raise ConfigError(case.label, "envelope", f"an envelope covering a_x = {ax_target:g}",
                          (float(ax[0]), float(ax[-1])))
    # the upper branch: at one a_x the curve has one a_y except at the steep ends
    return float(np.interp(ax_target, ax, ay))


# ------------------------------------------------------------------------------ ggv-csv
def _write_commented_csv(path: Path, head: list[str], columns: list[str],
                         rows: Sequence[tuple[float, ...]]) -> None:
    """A CSV whose header lines, column names included, are ``#`` comments (what
    ``np.loadtxt(comments='#', delimiter=',')`` skips), the numbers at full precision."""
    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as f:
            for line in [*head, ",".join(columns)]:
                f.write(f"# {line}\n")
            for r in rows:
                f.write(",".join(repr(float(x)) for x in r) + "\n")

    _replace_with(path, write)



def write_ggv_csv(cases: list[Any], res: Any, path: Path, out: Path) -> Path:
    """The two files of TUM's global racing-line tool (module docstring); returns ``out``."""
    if len({_gravity(c) for c in cases}) > 1:
        raise ConfigError(str(path), "gravity", "one gravity (ggv-csv is a g-g-v at g; "
                          "ggv-polar exports the g~ dimension)")
    rows, machines = [], []
    for c in cases:
        a = c.attrs
        v = float(a["speed_kph"]) / 3.6
        d = _drag(c)
        ax_min, ax_max = float(a["ax_min"]), float(a["ax_max"])
        rows.append((v, -ax_min - d, ay_at(c, -d)))
        machines.append((v, ax_max + d))
    head = _header(res, path, cases, [
        "ax_max_mps2: tyre limit = |a_x,min| - F_D/m (braking, drag removed: the consumer "
        "uses it for braking and accelerating and adds drag itself)",
        "ay_max_mps2: the envelope's a_y at a_x = -F_D/m (no net longitudinal tyre force), "
        "linear between converged envelope points",
        "drive limit: see the ax_max_machines file next to this one"])
    _write_commented_csv(out, head, ["v_mps", "ax_max_mps2", "ay_max_mps2"], rows)
    mpath = _machines_path(out)
    head = _header(res, path, cases, [
        "ax_max_machines_mps2: drive limit without drag = a_x,max + F_D/m (motors' torque and "
        "power, or the driven tyres' traction/slip limits where they bind first; rolling "
        "resistance included)"])
    _write_commented_csv(mpath, head, ["v_mps", "ax_max_machines_mps2"], machines)
    return out


# ------------------------------------------------------------------------------ ggv-polar
def polar_radius(ax: np.ndarray, ay: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """The envelope's radius at polar angles ``alpha`` = atan2(a_x, a_y) (rad): the
    left-hand points (a_y >= 0) mirrored to a_y < 0, the curve's (a_x, a_y) interpolated
    linearly in the angle (periodic), rho = |(a_x, a_y)|."""
    axm = np.concatenate([ax, ax[::-1]])
    aym = np.concatenate([ay, -ay[::-1]])
    ang = np.arctan2(axm, aym)
    order = np.argsort(ang)
    ang, axm, aym = ang[order], axm[order], aym[order]
    keep = np.concatenate([[True], np.diff(ang) > 1e-12])
    ang, axm, aym = ang[keep], axm[keep], aym[keep]
    x = np.interp(alpha, ang, axm, period=2 * np.pi)
    y = np.interp(alpha, ang, aym, period=2 * np.pi)
    return np.hypot(x, y)


def diamond_radius(alpha: np.ndarray, p: float, ax_min: float, ax_max: float, ay_max: float
                   ) -> np.ndarray:
    """Radius of the planner's diamond at ``alpha``: |a_x| <= |a_x,min| (1 - (|a_y| /
    a_y,max)^p)^(1/p), a_x <= a_x,max, |a_y| <= a_y,max (``point_mass_model.py``)."""
    t = np.abs(np.tan(np.clip(np.abs(alpha), 0.0, np.pi / 2 - 1e-9)))
    am = abs(ax_min)
    ay = (am**p / (t**p + (am / ay_max) ** p)) ** (1.0 / p)  # on the superellipse
    rho = np.hypot(ay * t, ay)
    up = alpha > 0
    rho[up] = np.minimum(rho[up], ax_max / np.sin(alpha[up]))
    rho[np.abs(alpha) > np.pi / 2] = np.nan  # the planner's diamond lives in a_y >= 0 halves
    return rho


FIT_ANGLES = 601
"""Angles in [-pi/2, pi/2] the diamond is fitted (and checked) on, besides the envelope's own
points (where the envelope bends): a superset of the tests' 301, so inscribed there too
(3001 angles gave area ratios within 0.002 at five times the cost; the parameters themselves
may move more, e.g. a_y,max by 0.26 m/s^2 between nearly equal-area diamonds)."""


def fit_envelope_diamond(ax: np.ndarray, ay: np.ndarray) -> dict[str, Any]:
    """:func:`fit_diamond` of an envelope's points (left-hand, a_y >= 0), evaluated at
    :data:`FIT_ANGLES` angles and at the points' own angles."""
    a = np.union1d(np.linspace(-np.pi / 2, np.pi / 2, FIT_ANGLES), np.arctan2(ax, ay))
    return fit_diamond(a, polar_radius(ax, ay, a))


def fit_diamond(alpha: np.ndarray, rho: np.ndarray) -> dict[str, Any]:
    """The diamond (:func:`diamond_radius`) of largest area inside the envelope's polar
    radius ``rho(alpha)`` (a_y >= 0 half; ``alpha`` ascending).

    A ray-star-shaped envelope lies outside the diamond along every angle iff each of its
    points (x, y) = rho (sin alpha, cos alpha) has (|x| / |a_x,min|)^p + (y / a_y,max)^p
    >= 1 or, on the accelerating side, x >= a_x,max. So for an exponent p and a lateral
    limit a_y,max (grids: p in [1, 2] by 0.04, a_y,max in [0.3, 1] of rho(0) by 0.01) the
    largest inscribed |a_x,min| is the smallest |x| / (1 - (y / a_y,max)^p)^(1/p) over the
    braking points with y < a_y,max (and at most rho(-pi/2)), and the largest a_x,max the
    smallest x of the accelerating points still inside that superellipse (at most
    rho(pi/2)); the pair with the largest area wins. Returns the parameters,
    ``area_ratio`` (diamond area over the envelope's) and ``max_excess`` (largest
    rho_diamond - rho at ``alpha``, m/s^2: <= 0 inscribed, up to rounding); all NaN with a
    ``reason`` when no diamond fits (never a diamond outside the envelope)."""
    half = (alpha >= -np.pi / 2) & (alpha <= np.pi / 2)
    a, r = alpha[half], rho[half]
    x, y = r * np.sin(a), r * np.cos(a)
    r_brake, r_lat = float(np.interp(-np.pi / 2, a, r)), float(np.interp(0.0, a, r))
    r_acc = float(np.interp(np.pi / 2, a, r))
    area_env = 0.5 * np.trapezoid(r**2, a)
    brake, acc = a <= 0, a > 0
    t = np.abs(np.tan(np.clip(np.abs(a), 0.0, np.pi / 2 - 1e-9)))
    sin_a = np.sin(a)
    fs = np.linspace(0.3, 1.0, 71)[:, None]  # a_y,max as a fraction of rho(0): one row each
    best: dict[str, float] = {}
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for p in np.linspace(1.0, 2.0, 26):
            b = fs * r_lat
            q = np.clip(y / b, 0.0, None) ** p
            inner = brake & (q < 1.0)
            lim = np.where(inner, np.abs(x) / (1.0 - q) ** (1.0 / p), np.inf)
            am = np.minimum(r_brake, lim.min(axis=1, keepdims=True))
            inside = acc & ((np.abs(x) / am) ** p + q < 1.0)
            ax_max = np.minimum(r_acc, np.where(inside, x, np.inf).min(axis=1, keepdims=True))
            ay_d = (am**p / (t**p + (am / b) ** p)) ** (1.0 / p)
            rd = np.hypot(ay_d * t, ay_d)
            rd = np.where(acc, np.minimum(rd, np.maximum(ax_max, 1e-9) / np.where(
                acc, sin_a, 1.0)), rd)
            area = 0.5 * np.trapezoid(rd**2, a, axis=1)
            area[~(am[:, 0] > 0)] = -np.inf
            k = int(np.argmax(area))
            if not best or area[k] > best["area"]:
                best = {"gg_exponent": float(p), "ax_min": -float(am[k, 0]),
                        "ax_max": float(ax_max[k, 0]), "ay_max": float(b[k, 0]),
                        "area": float(area[k]), "area_ratio": float(area[k] / area_env),
                        "max_excess": float(np.max(rd[k] - r))}
    if not np.isfinite(best["area"]):  # no diamond fits inside (a degenerate envelope)
        nan = float("nan")
        return {"gg_exponent": nan, "ax_min": nan, "ax_max": nan, "ay_max": nan,
                "area_ratio": nan, "max_excess": nan,
                "reason": "no diamond with a braking limit > 0 fits inside the envelope"}
    best.pop("area")
    return best


def _frame_points(case: Any, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """The converged points' accelerations in ``frame`` (vehicle: the outputs a_x, a_y;
    velocity: a_t, a_n, or in files without them the vehicle frame's rotated by the
    point's side slip beta: a_t = cos b a_x + sin b a_y, a_n = -sin b a_x + cos b a_y)."""
    ok = np.asarray(case.envelope["success"], bool)
    ax = case.column("envelope", "outputs", "ax")[ok]
    ay = case.column("envelope", "outputs", "ay")[ok]
    if frame == "vehicle":
        return ax, ay
    if "a_tangential" in case.columns.get("envelope.outputs", []):
        return (case.column("envelope", "outputs", "a_tangential")[ok],
                case.column("envelope", "outputs", "a_normal")[ok])
    b = case.column("envelope", "state", "sideslip")[ok]
    return np.cos(b) * ax + np.sin(b) * ay, -np.sin(b) * ax + np.cos(b) * ay


def write_ggv_polar(cases: list[Any], res: Any, path: Path, out: Path) -> Path:
    """The folders of TUM's online planner (module docstring); returns ``out``."""
    speeds = sorted({float(c.attrs["speed_kph"]) / 3.6 for c in cases})
    gs = sorted({_gravity(c) for c in cases})
    if any(not math.isfinite(g) for g in gs):
        raise ConfigError(str(path), "gravity", "a results file written by sbtv >= the g-g-v "
                          "export (re-run the study)")
    grid = {(float(c.attrs["speed_kph"]) / 3.6, _gravity(c)): c for c in cases}
    missing = [(v, g) for v in speeds for g in gs if (v, g) not in grid]
    if missing:
        raise ConfigError(str(path), "<cases>", "a full speed x gravity grid (missing "
                          f"{', '.join(f'{v * 3.6:g} km/h at g {g:g}' for v, g in missing[:4])})")
    alpha = np.linspace(-np.pi, np.pi, ALPHA_POINTS)
    fits: dict[str, list[list[dict[str, Any]]]] = {}
    for frame in ("vehicle", "velocity"):
        rho = np.zeros((len(speeds), len(gs), alpha.size))
        dia = np.zeros((4, len(speeds), len(gs)))
        fits[frame] = []
        for i, v in enumerate(speeds):
            row = []
            for j, g in enumerate(gs):
                x, y = _frame_points(grid[(v, g)], frame)
                rho[i, j] = polar_radius(x, y, alpha)
                fit = fit_envelope_diamond(x, y)
                dia[:, i, j] = [fit["gg_exponent"], fit["ax_min"], fit["ax_max"], fit["ay_max"]]
                row.append({"speed_mps": v, "g_tilde": g, **fit})
            fits[frame].append(row)
        d = out / f"{frame}_frame"
        d.mkdir(parents=True, exist_ok=True)
        arrays = {"v_list": np.array(speeds), "g_list": np.array(gs), "alpha_list": alpha,
                  "rho": rho, **{name: dia[k] for k, name in enumerate(
                      ("gg_exponent", "ax_min", "ax_max", "ay_max"))}}
        for name, arr in arrays.items():
            _replace_with(d / f"{name}.npy", lambda tmp, arr=arr: _save_npy(tmp, arr))
    meta = {"header": _header(res, path, cases, [
        "rho: total accelerations (drag and rolling resistance included), the left-hand "
        "envelope mirrored to a_y < 0; alpha = atan2(a_x, a_y)",
        "velocity frame: each point's a_t = v', a_n = r v",
        "diamond: fitted inside the envelope (sbtv.report.export.fit_diamond)"]),
        "cases": [c.label for c in cases], "diamond_fit": fits}
    _replace_with(out / "sbtv_ggv.json", lambda tmp: tmp.write_text(json.dumps(meta, indent=1)))
    return out


def _save_npy(path: Path, arr: np.ndarray) -> None:
    """``np.save`` to exactly ``path`` (given a name, it would append ``.npy``)."""
    with open(path, "wb") as f:
        np.save(f, arr)
