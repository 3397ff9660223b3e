"""Study files (TOML): validation before any computation, and expansion into cases.

A study::

    [study]
    name = "quickstart"
    description = "SbW vs SbTV at 50 km/h"

    [vehicle]
    name = "x5_e70_sbtv"              # or path = "my_vehicle.toml" (relative to the study)
    overrides = { "front.spacer_width" = 0.0 }

    [cases]
    modes = ["sbw", "sbtv"]           # or architectures = ["sbw", {name = "awd", ...}]
    speeds_kph = [50.0]
    mu = [1.0]
    slip_limits = ["drivable"]
    solver = "ipopt"
    steering = true                   # steering characteristic per case
    steering_points = 10
    accelerating_only = false

    [envelope]                        # optional: EnvelopeSettings fields
    n_initial = 11

    [grid]                            # optional parameter grid
    combine = "product"               # or "zip"
    [grid.parameters]
    "front.spacer_width" = [0.0, 0.05]
    "front.wheel_x_offset" = { start = -0.03, stop = 0.03, num = 3 }

    [[sensitivity]]                   # optional, repeatable
    name = "steering_geometry"
    parameters = ["front.kingpin.caster_trail", "front.kingpin.kingpin_offset"]
    relative_step = 0.05              # or absolute_step = 0.001 (finite differences)
    method = "finite-difference"      # or "exact": envelope theorem, no extra solves

Every table is declared (:mod:`sbtv.study.fields`: each field's type, range, default and
doc in one place) and checked by one generic validator, so every error names the file,
the key and what was expected, before any work starts. Parsing (:func:`parse_spec`, the
file to a :class:`StudySpec` of typed tables) is separate from expansion
(:func:`expand`, a spec to its cases).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sbtv import __version__
from sbtv.conventions import (
    DEFAULT_VEHICLE,
    FRAMES,
    MODES,
    MU_RANGE,
    NAME_RULE,
    RACK_FRICTION,
    REQUIREMENTS,
    SPEED_RANGE_KPH,
    in_range,
    is_name,
)
from sbtv.errors import ConfigError
from sbtv.model.architecture import INSTALLED, VEHICLE_ARCHITECTURE, Architecture, from_table
from sbtv.model.distributions import Distribution, distribution
from sbtv.model.params import Vehicle, leaf_spec, load_vehicle, vehicle_digest
from sbtv.problem.qss import SLIP_PRESETS
from sbtv.problem.ymd import KINDS as YMD_KINDS
from sbtv.problem.ymd import YMD_SLIP
from sbtv.solvers import available_solvers
from sbtv.study.fields import (
    check_keys,
    check_value,
    choice,
    flag,
    integer,
    names,
    number,
    numbers,
    parse_table,
    table,
    text,
)
from sbtv.study.optimise import METHODS, OBJECTIVES, OptimisationSpec
from sbtv.study.settings import CASE_ENVELOPE_KEYS as CASE_ENVELOPE_KEYS
from sbtv.study.settings import envelope_settings as envelope_settings
from sbtv.study.uncertainty import DEFAULT_SAMPLES as UNC_DEFAULT_SAMPLES
from sbtv.study.uncertainty import METHODS as UNC_METHODS
from sbtv.study.uncertainty import to_values, unit_samples

MAX_CASES_WITHOUT_CONFIRM = 200
"""Above this many cases ``sbtv run`` asks for ``--yes``."""
MAX_CASES = 100_000
"""Most cases one study may expand to: past this the expansion alone (the cases' inputs in
memory, one part file each) stops being a study and becomes a job for several studies."""
METRICS = ("pi", "pi_acc", "si", "ay_max")
"""Ratings a finite-difference sensitivity analysis can differentiate."""
ROAD_FRICTION = "mu"
"""A sensitivity parameter that is the road friction of the case, not a vehicle parameter."""
EXACT_METRICS = ("pi", "pi_acc", "si", "ay_max")
"""Ratings with an exact (envelope-theorem) derivative, see sbtv.problem.sensitivity."""
SENSITIVITY_METHODS = ("finite-difference", "exact")
"""How a sensitivity analysis differentiates: perturbed cases or the exact derivative."""
DEFAULT_EXACT_STEP = 0.05
"""Relative step recorded for an exact sensitivity (unused by the method; it fills the
table's step column)."""
MAX_RELATIVE_STEP = 0.5
"""Largest relative finite-difference step."""
TOP_TABLES = ("study", "vehicle", "cases", "envelope", "grid", "sensitivity", "optimisation",
              "uncertainty", "ymd")


@dataclass
class StudyTable:
    """``[study]``."""

    name: str = text(None, "the study's name (the default results file is "
                     "results/<name>.h5)", expected=NAME_RULE, check=is_name)
    description: str = text("", "free text shown in the report")


@dataclass
class VehicleTable:
    """``[vehicle]``: exactly one of ``name`` and ``path``."""

    name: str | None = text(None, "a bundled vehicle (sbtv vehicle list)")
    path: str | None = text(None, "a vehicle TOML file, relative to the study file")
    overrides: dict[str, Any] = table({}, "dotted parameter path -> value (SI units)",
                                      "a table of dotted parameter paths")


@dataclass
class CasesTable:
    """``[cases]``: the operating points every grid point is computed at (their product)."""

    modes: list[str] = names(["sbw", "sbtv"], "steering modes", "mode names", MODES,
                             plural="modes")
    speeds_kph: list[float] = numbers([50.0], "vehicle speeds", "speeds in km/h",
                                      *SPEED_RANGE_KPH, unit="km/h",
                                      range_text="speeds in [{:g}, {:g}] km/h".format(
                                          *SPEED_RANGE_KPH))
    mu: list[float] = numbers([1.0], "road friction coefficients", "friction coefficients",
                              *MU_RANGE, range_text="friction coefficients in "
                              "[{:g}, {:g}]".format(*MU_RANGE))
    slip_limits: list[str] = names(["drivable"], "drivability slip-limit presets",
                                   "slip-limit preset names", tuple(SLIP_PRESETS),
                                   plural="presets")
    solver: str = choice("ipopt", "NLP solver (sbtv solvers list)", available_solvers)
    steering: bool = flag(True, "compute the steering characteristic (SI, v_crit) per case")
    steering_points: int = integer(10, "points of the steering characteristic", 4, 100)
    accelerating_only: bool = flag(False, "only the a_x >= 0 side (thesis ch. 8)")
    installed: str = choice("as_built", "motor sizing of each architecture: as_built (each "
                            "motor group's own data) or equal (every motor scaled so that "
                            "the installed torque and power equal the powertrain pair's)",
                            INSTALLED)


@dataclass
class EnvelopeTable:
    """``[envelope]``: overrides of :class:`sbtv.problem.envelope.EnvelopeSettings` (only the
    keys given enter the cases)."""

    n_initial: int | None = integer(None, "equidistant a_x points", 1)
    max_points: int | None = integer(None, "most envelope points", 1)
    refine_tol: float | None = number(None, "refinement score threshold (-)")
    min_spacing: float | None = number(None, "smallest split distance", unit="m/s^2")
    stability: bool | None = flag(None, "linearised stability of every point (default on)")
    require: str | None = choice(None, "what a point must be besides feasible: none, "
                                 "self_centring (dQ_u/du <= -margin in SbTV and combined) or "
                                 "stable (unstable points rejected)", REQUIREMENTS)
    self_centring_margin: float | None = number(None, "margin k of require = "
                                                "'self_centring'", 0.0, unit="N/m")
    frame: str | None = choice(None, "frame of a_x, a_y: vehicle (along/across the "
                               "chassis, default) or velocity (along/across the path)", FRAMES)
    rack_friction: str | None = choice(None, "the rack's static friction band: none (the "
                                       "nominal rating, default), opposing (it resists "
                                       "the steer into the turn) or assisting (any force "
                                       "in the band)", RACK_FRICTION)
    fallback_solver: str | None = choice(None, "a second solver for a point the first "
                                         "failed (default auto: sqp-daqp after IPOPT, "
                                         "IPOPT after any other; none: no second try)",
                                         lambda: ["none", "auto", *available_solvers()])
    friction_bracket: bool | None = flag(None, "also solve each case with the rack friction "
                                         "opposing and assisting, and report its ratings' "
                                         "bracket (three envelopes a case)")

    def given(self) -> dict[str, Any]:
        """The settings the file set."""
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass
class GridTable:
    """``[grid]``: vehicle parameter values; ``parameters`` maps a dotted path to a list of
    values or ``{start, stop, num}`` (inclusive)."""

    combine: str = choice("product", "'product' (every combination) or 'zip' (in step)",
                          ("product", "zip"))
    parameters: dict[str, Any] = table(None, "parameter -> values",
                                       "a non-empty table of parameter -> values")


@dataclass
class SensitivityTable:
    """``[[sensitivity]]``."""

    name: str | None = text(None, "the analysis' name (default sensitivity<k>)",
                            expected=NAME_RULE, check=is_name)
    parameters: list[str] = names(None, "vehicle parameter paths, or mu",
                                  "parameter paths", scalar_ok=False)
    relative_step: float | None = number(None, "finite-difference step relative to the "
                                         "value", expected="a positive number")
    absolute_step: float | None = number(None, "finite-difference step (SI units)",
                                         expected="a positive number")
    method: str = choice("finite-difference", "how to differentiate", SENSITIVITY_METHODS)
    modes: list[str] | None = names(None, "modes or architecture names (default: the cases')",
                                    "mode or architecture names", plural="names")
    metrics: list[str] | None = names(None, "ratings to differentiate", "metric names")


@dataclass
class UncertaintyTable:
    """``[[uncertainty]]``: which estimates vary, by which method (sbtv/study/uncertainty.py)."""

    name: str | None = text(None, "the analysis' name (default uncertainty<k>)",
                            expected=NAME_RULE, check=is_name)
    method: str = choice("first-order", "how to propagate the uncertainty", UNC_METHODS)
    parameters: list[str] | None = names(None, "vehicle parameters whose declared law "
                                         "(the vehicle file's uncertainty) varies",
                                         "parameter paths", scalar_ok=False)
    laws: dict[str, Any] = table({}, "parameter -> law {dist, low, high, ...} (SI): adds a "
                                 "parameter or replaces its declared law",
                                 "a table of parameter -> {dist, low, high, ...}")
    samples: int | None = integer(None, "samples N (default by method: dgsm 32, sobol 64, "
                                  "morris 10 trajectories, monte-carlo 200)", 2, 100000)
    seed: int = integer(0, "seed of the samples and of the bootstrap", 0)
    modes: list[str] | None = names(None, "modes or architecture names (default: the cases')",
                                    "mode or architecture names", plural="names")
    metrics: list[str] | None = names(None, "ratings", "metric names")


@dataclass
class OptimisationTable:
    """``[[optimisation]]`` (operating point defaults: the first of the cases')."""

    name: str | None = text(None, "the optimisation's name (default optimisation<k>)",
                            expected=NAME_RULE, check=is_name)
    objective: str = choice("pi_acc", "what to maximise", OBJECTIVES)
    method: str = choice("slsqp", "optimiser", METHODS)
    mode: str | None = text(None, "steering mode or architecture name (default: the cases' "
                            "first)")
    speed_kph: float | None = number(None, "speed", *SPEED_RANGE_KPH, unit="km/h")
    mu: float | None = number(None, "road friction", *MU_RANGE)
    slip_limits: str | None = choice(None, "slip-limit preset", tuple(SLIP_PRESETS))
    accelerating_only: bool | None = flag(None, "only a_x >= 0 (default: objective pi_acc)")
    max_iterations: int = integer(30, "optimiser iterations", 0)
    seed: int = integer(0, "seed of the stochastic methods", 0)
    parameters: dict[str, Any] = table(None, "parameter -> [lo, hi]",
                                       "a table of parameter = [lo, hi]")
    constraints: list[Any] = field(default_factory=list, metadata={
        "doc": "{metric, equals|min|max} tables", "unit": "",
        "rule": None})


def _grid_field(default: dict[str, float], doc: str, unit: str) -> Any:
    """A grid axis: a list of numbers or {start, stop, num} (checked by the caller)."""
    return field(default_factory=lambda: dict(default),
                 metadata={"doc": doc, "unit": unit, "rule": None})


@dataclass
class YMDTable:
    """``[ymd]``: a yaw-moment diagram (sbtv.problem.ymd) per case, beside its envelope."""

    kinds: list[str] = names(["constant_speed"], "diagram kinds: constant_speed (at the "
                             "case speed), constant_radius (on radius_m)", "diagram kinds",
                             YMD_KINDS, plural="kinds")
    beta_deg: Any = _grid_field({"start": -8.0, "stop": 8.0, "num": 9},
                                "body slip angles of the grid", "deg")
    steer_deg: Any = _grid_field({"start": -4.0, "stop": 4.0, "num": 9},
                                 "road-wheel angles of the grid (architectures whose front "
                                 "rack has an actuator)", "deg")
    torque_difference: Any = _grid_field({"start": -1500.0, "stop": 1500.0, "num": 9},
                                         "front wheel-torque differences of the grid "
                                         "(architectures steered by torque vectoring)", "N m")
    radius_m: float = number(50.0, "path radius of the constant-radius diagram", 1.0,
                             unit="m")
    radius_steer_deg: Any = _grid_field({}, "road-wheel angles of the constant-radius grid "
                                        "(default: steer_deg; a left-hand radius R needs "
                                        "about the Ackermann angle l/R and more)", "deg")
    radius_torque_difference: Any = _grid_field({}, "torque differences of the "
                                                "constant-radius grid (default: "
                                                "torque_difference)", "N m")
    ax: float = number(0.0, "imposed longitudinal acceleration", -20.0, 20.0, unit="m/s^2")
    frame: str = choice("velocity", "frame of ax: velocity (a_t, steady speed at 0) or "
                        "vehicle (along the chassis)", ("velocity", "vehicle"))
    slip_limits: str = choice("none", "slip limits of the diagram points (none: the tyres' "
                              "whole range)", YMD_SLIP)
    authority: bool = flag(True, "the control-authority points (largest and smallest yaw "
                           "moment over the torque differences at each beta)")


@dataclass
class Case:
    """One resolved computation: a vehicle with overrides at one operating point."""

    case_id: str
    label: str
    kind: str
    """``grid`` (an ordinary case) or ``sensitivity`` (a perturbed one)."""
    inputs: dict[str, Any]
    """Everything the result depends on (JSON-serialisable)."""

    @property
    def mode(self) -> str:
        """Steering mode."""
        return self.inputs["mode"]


@dataclass
class SensitivitySpec:
    """A sensitivity analysis: which parameters, step, metrics, method, modes."""

    name: str
    parameters: list[str]
    relative_step: float | None
    absolute_step: float | None
    method: str
    modes: list[str]
    metrics: list[str]


@dataclass
class UncertaintySpec:
    """An uncertainty analysis: its laws by parameter, method, samples, modes, metrics."""

    name: str
    method: str
    laws: dict[str, Distribution]
    samples: int
    seed: int
    modes: list[str]
    metrics: list[str]


@dataclass
class StudySpec:
    """A parsed, validated study file before expansion into cases."""

    src: str
    text: str
    raw: dict[str, Any]
    study: StudyTable
    vehicle_ref: str
    vehicle: Vehicle
    overrides: dict[str, Any]
    cases: CasesTable
    envelope: dict[str, Any]
    grid_combine: str
    grid_axes: dict[str, list[float]]
    sensitivities: list[SensitivitySpec]
    optimisations: list[OptimisationSpec]
    architectures: dict[str, dict[str, str]] = field(default_factory=dict)
    """The study's own architectures (``[cases] architectures`` tables) by name, as tables
    (:meth:`sbtv.model.architecture.Architecture.as_dict`)."""
    uncertainties: list[UncertaintySpec] = field(default_factory=list)
    ymd: dict[str, Any] | None = None
    """The ``[ymd]`` table resolved (grid axes as value lists, SI-free units as in the
    file), None without one: it enters every case's inputs (and so its identity)."""


@dataclass
class Study:
    """A validated study and its expanded cases."""

    name: str
    description: str
    path: str
    text: str
    raw: dict[str, Any]
    vehicle: Vehicle
    cases: list[Case]
    sensitivities: list[SensitivitySpec] = field(default_factory=list)
    sensitivity_cases: dict[str, dict[str, Any]] = field(default_factory=dict)
    """name -> {"metrics", "method", "entries": [{mode, op, parameter, base, minus, plus,
    step, ...}]}"""
    optimisations: list[OptimisationSpec] = field(default_factory=list)
    """OptimisationSpec of every [[optimisation]] (run after the cases)."""
    base_overrides: dict[str, Any] = field(default_factory=dict)
    vehicle_ref: str = DEFAULT_VEHICLE
    uncertainty_cases: dict[str, dict[str, Any]] = field(default_factory=dict)
    """name -> {"method", "metrics", "parameters", "laws", "seed", "entries": [{mode, op,
    "cases": sample case ids, "u": unit-cube samples, "x": values, "base", "theta0"}]}"""

    def resolved_json(self) -> str:
        """The resolved study (cases and their inputs) as JSON."""
        out = {"name": self.name, "description": self.description,
               "cases": [{"id": c.case_id, "label": c.label, "kind": c.kind,
                          "inputs": c.inputs} for c in self.cases],
               "sensitivity": self.sensitivity_cases}
        if self.uncertainty_cases:
            out["uncertainty"] = self.uncertainty_cases
        return json.dumps(out, sort_keys=True)


def _err(src: str, key: str, expected: str, got: Any = None) -> ConfigError:
    return ConfigError(src, key, expected, got)


def _grid_values(src: str, key: str, spec: Any) -> list[float]:
    """Grid values: a list of numbers or {start, stop, num} (inclusive)."""
    if isinstance(spec, dict):
        check_keys(src, spec, ("start", "stop", "num"), key + ".")
        for k in ("start", "stop", "num"):
            if k not in spec:
                raise _err(src, f"{key}.{k}", "a value (the key is missing)")
        bound = number(None, "", expected="a number").metadata["rule"]
        start = check_value(src, f"{key}.start", spec["start"], bound)
        stop = check_value(src, f"{key}.stop", spec["stop"], bound)
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise _err(src, f"{key}.num", "an integer >= 1", num)
        if num > MAX_CASES:  # refused here, before 1e8 values are made (4.8 GB, 49 s)
            raise _err(src, f"{key}.num", f"at most {MAX_CASES} values (a study has at most "
                       f"{MAX_CASES} cases)", num)
        return [float(v) for v in np.linspace(start, stop, num)]
    rule = numbers(None, "", "numbers").metadata["rule"]
    return check_value(src, key, spec, rule)


def _unique_labels(cases: dict[str, Case], varied_of: dict[str, dict[str, float]]) -> None:
    """Give cases that share a label (values equal to 6 digits: a grid of 0.01 and
    0.0100000000001, which no --case pattern could tell apart) labels with 17 digits, and,
    should they still be equal, their id's first 8 digits."""
    by_label: dict[str, list[Case]] = {}
    for c in cases.values():
        by_label.setdefault(c.label, []).append(c)
    for group in by_label.values():
        if len(group) < 2:
            continue
        for c in group:
            c.label = _label(c.inputs, varied_of[c.case_id], digits=17)
        if len({c.label for c in group}) < len(group):
            for c in group:
                c.label = f"{c.label}_{c.case_id[:8]}"


def case_id(inputs: dict[str, Any]) -> str:
    """Stable id: a hash of the resolved inputs (sorted JSON)."""
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _label(inputs: dict[str, Any], varied: dict[str, float], digits: int = 6) -> str:
    """A case's label: mode, speed, mu, slip limits unless drivable, the varied inputs; the
    numbers to ``digits`` significant digits (more where two cases would share a label)."""
    def num(v: float) -> str:
        return f"{v:.{digits}g}"

    parts = [inputs["mode"], f"{num(inputs['speed_kph'])}kph", f"mu{num(inputs['mu'])}"]
    if inputs["slip_limits"] != "drivable":
        parts.append(str(inputs["slip_limits"]))
    # an operating-point input varied by a sensitivity (mu, the speed) is in the label
    # already: sbw_50kph_mu0.95, not sbw_50kph_mu0.95_mu=0.95
    parts += [f"{k}={num(v)}" for k, v in varied.items() if k not in ("mu", "speed_kph")]
    return "_".join(parts)


def load_spec(path: str | Path) -> StudySpec:
    """Read and validate a study file, without expanding it into cases."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise _err(src, "<file>", "an existing study TOML file")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _err(src, "<file>", f"a UTF-8 text file (byte {exc.start} is not UTF-8)"
                   ) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _err(src, "<file>", f"valid TOML ({exc})") from None
    return parse_spec(raw, src, text, base_dir=path.parent)


def load_study(path: str | Path) -> Study:
    """Read, validate and expand a study file (no computation)."""
    return expand(load_spec(path))


def parse_study(raw: dict[str, Any], src: str = "<study>", text: str = "",
                base_dir: Path | None = None) -> Study:
    """Validate a study mapping and expand it into cases."""
    return expand(parse_spec(raw, src, text, base_dir))


def count_cases(spec: StudySpec) -> int:
    """An upper bound on the number of cases of ``spec``, computed without expanding it
    (grid points x operating points, plus two perturbed cases per finite-difference
    parameter and operating point; equal cases are merged by :func:`expand`)."""
    ct = spec.cases
    ops = len(ct.speeds_kph) * len(ct.mu) * len(ct.slip_limits)
    axes = [len(v) for v in spec.grid_axes.values()]
    points = 1
    if axes:
        points = axes[0] if spec.grid_combine == "zip" else math.prod(axes)
    n = points * len(ct.modes) * ops
    for s in spec.sensitivities:
        per = 1 if s.method == "exact" else 1 + 2 * len(s.parameters)
        n += len(s.modes) * ops * per
    return n


def parse_spec(raw: dict[str, Any], src: str = "<study>", text: str = "",
               base_dir: Path | None = None) -> StudySpec:
    """Validate a study mapping table by table (no cases yet: see :func:`expand`)."""
    check_keys(src, raw, TOP_TABLES, "")
    if raw.get("study") is None:
        raise _err(src, "study", "a [study] table with a name")
    study = parse_table(src, "study.", raw["study"], StudyTable)
    if study.name is None:
        raise _err(src, "study.name", NAME_RULE)

    vt = parse_table(src, "vehicle.", raw.get("vehicle", {"name": DEFAULT_VEHICLE}),
                     VehicleTable)
    if (vt.name is None) == (vt.path is None):
        raise _err(src, "vehicle", "exactly one of vehicle.name or vehicle.path")
    if vt.path is not None:
        vpath = Path(vt.path)
        if base_dir is not None and not vpath.is_absolute():
            vpath = base_dir / vpath
        # absolute: a path relative to the client's working directory failed every case on
        # Dask workers started elsewhere, and a --resume from another folder
        vehicle_ref = str(vpath.resolve())
    else:
        vehicle_ref = str(vt.name)
    try:
        vehicle = load_vehicle(vehicle_ref)
        vehicle.with_overrides(vt.overrides, source=f"{src} [vehicle.overrides]")
    except ConfigError as exc:
        raise _err(src, "vehicle", f"a valid vehicle ({exc})") from None

    if raw.get("cases") is None:
        raise _err(src, "cases", "a [cases] table (modes, speeds_kph, ...)")
    raw_cases = raw["cases"]
    archs: dict[str, dict[str, str]] = {}
    if isinstance(raw_cases, dict) and "architectures" in raw_cases:
        raw_cases = dict(raw_cases)
        arch_names, archs = _parse_architectures(src, raw_cases.pop("architectures"), vehicle)
        if "modes" in raw_cases:
            raise _err(src, "cases.modes", "either modes or architectures (an architecture "
                       "list names the modes too: architectures = ['sbw', 'sbtv', {...}])")
    cases = parse_table(src, "cases.", raw_cases, CasesTable)
    if archs or raw_cases is not raw["cases"]:
        cases.modes = arch_names
    known = [*MODES, VEHICLE_ARCHITECTURE, *archs]

    env = parse_table(src, "envelope.", raw.get("envelope", {}), EnvelopeTable).given()
    try:
        envelope_settings(env).validate()
    except ConfigError as exc:
        raise _err(src, f"envelope.{exc.key}", exc.expected, exc.got) from None

    combine, axes = "product", {}
    if raw.get("grid") is not None:
        gt = parse_table(src, "grid.", raw["grid"], GridTable)
        if not gt.parameters:
            raise _err(src, "grid.parameters", "a non-empty table of parameter -> values")
        combine = gt.combine
        for pname, spec in gt.parameters.items():
            key = f"grid.parameters.{pname}"
            _check_param(src, key, pname, vehicle)
            axes[pname] = _grid_values(src, key, spec)
        if combine == "zip" and len({len(v) for v in axes.values()}) != 1:
            raise _err(src, "grid.parameters", "lists of equal length for combine = 'zip'",
                       {k: len(v) for k, v in axes.items()})

    ymd = _parse_ymd(raw, src, vehicle, cases, archs) if raw.get("ymd") is not None else None
    sens = _parse_sensitivities(raw, src, vehicle, cases, known)
    uncs = _parse_uncertainties(raw, src, vehicle.with_overrides(vt.overrides), cases, known)
    opts = _parse_optimisations(raw, src, vehicle, vt.overrides, cases, env, known, archs)
    if cases.installed == "equal":  # the sizing would fight an optimiser over the motors
        for k, o in enumerate(opts):
            motor = [p for p in o.parameters if p.split(".")[0] in ("powertrain",
                                                                      "second_motors")]
            if motor:
                raise _err(src, f"optimisation[{k}].parameters", "no motor parameters when "
                           "cases.installed = 'equal' (it sizes the motors itself)", motor[0])
    return StudySpec(src=src, text=text, raw=copy.deepcopy(raw), study=study,
                     vehicle_ref=vehicle_ref, vehicle=vehicle, overrides=dict(vt.overrides),
                     cases=cases, envelope=env, grid_combine=combine, grid_axes=axes,
                     sensitivities=sens, optimisations=opts, architectures=archs,
                     uncertainties=uncs, ymd=ymd)


def _parse_ymd(raw: dict[str, Any], src: str, vehicle: Vehicle, cases: CasesTable,
               archs: dict[str, dict[str, str]]) -> dict[str, Any]:
    """``[ymd]`` checked against every case architecture (each needs the steering input
    its grid gives), resolved to plain values."""
    from sbtv.model.architecture import resolve

    yt = parse_table(src, "ymd.", raw["ymd"], YMDTable)
    out: dict[str, Any] = {"kinds": list(yt.kinds), "radius_m": yt.radius_m, "ax": yt.ax,
                           "frame": yt.frame, "slip_limits": yt.slip_limits,
                           "authority": yt.authority}
    for key in ("beta_deg", "steer_deg", "torque_difference"):  # rule None: checked here
        out[key] = _grid_values(src, f"ymd.{key}", raw["ymd"].get(key, getattr(yt, key)))
    for key in ("radius_steer_deg", "radius_torque_difference"):
        out[key] = _grid_values(src, f"ymd.{key}", raw["ymd"][key]) if key in raw["ymd"] \
            else out[key.removeprefix("radius_")]
    for mode in cases.modes:
        arch = from_table(archs[mode], src, "cases.architectures") if mode in archs \
            else resolve(mode, vehicle)
        for kind in out["kinds"]:
            settings = ymd_settings(out, arch, kind)
            try:
                settings.validate(src)
                settings.steer_input_of(arch)
            except ConfigError as exc:
                steer = "torque_difference" if settings.steer_input == "torque_difference" \
                    else "steer_deg"
                steer = ("radius_" + steer) if kind == "constant_radius" else steer
                key = {"betas": "beta_deg", "steers": steer, "radius": "radius_m"}.get(
                    exc.key, exc.key)
                raise _err(src, f"ymd.{key}", f"{exc.expected} (architecture {mode})",
                           exc.got) from None
    return out


def ymd_settings(table: dict[str, Any], arch: Architecture, kind: str = "constant_speed",
                 solver: str = "ipopt") -> Any:
    """The :class:`sbtv.problem.ymd.YMDSettings` of a resolved ``[ymd]`` table for one
    architecture and diagram kind (the grid of its steering input, in SI units)."""
    from sbtv.problem.ymd import YMDSettings

    tv = arch.steering("front") == "sbtv"
    pre = "radius_" if kind == "constant_radius" else ""
    steers = (table[pre + "torque_difference"] if tv else
              [math.radians(v) for v in table[pre + "steer_deg"]])
    return YMDSettings(kind=kind, betas=tuple(math.radians(v) for v in table["beta_deg"]),
                       steers=tuple(float(v) for v in steers),
                       steer_input="torque_difference" if tv else "road_wheel_angle",
                       radius=float(table["radius_m"]), ax=float(table["ax"]),
                       frame=table["frame"], slip_limits=table["slip_limits"],
                       authority=bool(table["authority"]), solver=solver)


def _parse_architectures(src: str, raw: Any, vehicle: Vehicle
                         ) -> tuple[list[str], dict[str, dict[str, str]]]:
    """``[cases] architectures``: a non-empty list of built-in names (the thesis modes and
    ``vehicle``) and tables ``{name, front_steering, rear_steering, front_drive,
    rear_drive, brakes}`` (:func:`sbtv.model.architecture.from_table`); returns the names
    in study order and the tables by name."""
    key = "cases.architectures"
    builtins = [*MODES, VEHICLE_ARCHITECTURE]
    if not isinstance(raw, list) or not raw:
        raise _err(src, key, f"a non-empty list of built-in names {builtins} and tables "
                   "{name, front_steering, rear_steering, front_drive, rear_drive, brakes}",
                   raw)
    order: list[str] = []
    tables: dict[str, dict[str, str]] = {}
    for k, entry in enumerate(raw):
        item = f"{key}[{k}]"
        if isinstance(entry, str):
            if entry not in builtins:
                import difflib

                near = difflib.get_close_matches(entry, builtins, n=1)
                hint = f" (did you mean {near[0]!r}?)" if near else ""
                raise _err(src, item, f"a built-in architecture {builtins}{hint} or a table "
                           "with a name", entry)
            name = entry
        else:
            arch = from_table(entry, src, item)
            if arch.name in builtins:
                raise _err(src, f"{item}.name", f"a name that is not a built-in one {builtins}",
                           arch.name)
            name = arch.name
            tables[name] = arch.as_dict()
        if name in order:
            raise _err(src, item, "a name no other entry of the list has", name)
        order.append(name)
    return order, tables


def case_architecture(inputs: dict[str, Any]) -> str | Architecture:
    """What a case computes: its study's architecture table, or the built-in name."""
    table = inputs.get("architecture")
    if table is None:
        return str(inputs["mode"])
    return from_table(table, "<case>", "architecture")


def _parse_sensitivities(raw: dict[str, Any], src: str, vehicle: Vehicle, cases: CasesTable,
                         known: list[str]) -> list[SensitivitySpec]:
    sl = raw.get("sensitivity", [])
    if not isinstance(sl, list):
        raise _err(src, "sensitivity", "an array of tables [[sensitivity]]", sl)
    out: list[SensitivitySpec] = []
    for k, s in enumerate(sl):
        pre = f"sensitivity[{k}]."
        t = parse_table(src, pre, s, SensitivityTable, {"modes": list(cases.modes)})
        for mname in t.modes or []:
            if mname not in known:
                raise _err(src, pre + "modes", f"modes or architecture names from {known}",
                           mname)
        sname = t.name if t.name is not None else f"sensitivity{k}"
        if sname in {o.name for o in out}:
            raise _err(src, pre + "name", "a name no other [[sensitivity]] has", sname)
        if "parameters" not in s:
            raise _err(src, pre + "parameters", "a non-empty list of parameter paths")
        for pname in t.parameters:
            if pname != ROAD_FRICTION:
                _check_param(src, pre + "parameters", pname, vehicle)
        if t.method == "exact" and ROAD_FRICTION in t.parameters:
            raise _err(src, pre + "parameters", "vehicle parameters only with method = "
                       "'exact' (mu also scales the slip limits, which the envelope theorem "
                       "does not see): use 'finite-difference' for mu")
        rel, ab = t.relative_step, t.absolute_step
        if t.method == "exact" and rel is None and ab is None:
            rel = DEFAULT_EXACT_STEP
        if (rel is None) == (ab is None):
            raise _err(src, pre + "relative_step", "exactly one of relative_step or "
                       "absolute_step")
        step = rel if rel is not None else ab
        if not step > 0:  # type: ignore[operator]
            raise _err(src, pre + ("relative_step" if rel is not None else "absolute_step"),
                       "a positive number", step)
        if rel is not None and rel > MAX_RELATIVE_STEP:
            raise _err(src, pre + "relative_step",
                       f"a relative step <= {MAX_RELATIVE_STEP:g}", rel)
        allowed = EXACT_METRICS if t.method == "exact" else METRICS
        metrics = t.metrics if t.metrics is not None else list(allowed)
        for m in metrics:
            if m not in allowed:
                raise _err(src, pre + "metrics", f"metrics from {list(allowed)}", m)
        out.append(SensitivitySpec(sname, list(t.parameters), rel, ab, t.method,
                                   list(t.modes or cases.modes), list(metrics)))
    return out


def _parse_uncertainties(raw: dict[str, Any], src: str, vehicle: Vehicle, cases: CasesTable,
                         known: list[str]) -> list[UncertaintySpec]:
    ul = raw.get("uncertainty", [])
    if isinstance(ul, dict):
        ul = [ul]
    if not isinstance(ul, list):
        raise _err(src, "uncertainty", "an array of tables [[uncertainty]]", ul)
    out: list[UncertaintySpec] = []
    for k, u in enumerate(ul):
        pre = f"uncertainty[{k}]."
        t = parse_table(src, pre, u, UncertaintyTable)
        uname = t.name if t.name is not None else f"uncertainty{k}"
        if uname in {o.name for o in out}:
            raise _err(src, pre + "name", "a name no other [[uncertainty]] has", uname)
        for mname in t.modes or []:
            if mname not in known:
                raise _err(src, pre + "modes", f"modes or architecture names from {known}",
                           mname)
        laws: dict[str, Distribution] = {}
        for pname in t.parameters or []:
            _check_param(src, pre + "parameters", pname, vehicle)
            if pname not in vehicle.uncertainties:
                raise _err(src, pre + "parameters", "parameters whose law the vehicle file "
                           f"declares (uncertainty = {{...}} next to the value), or a law "
                           f"under {pre}laws", pname)
            laws[pname] = vehicle.uncertainties[pname]
        for pname, law in t.laws.items():
            _check_param(src, pre + "laws", pname, vehicle)
            meta = leaf_spec(pname).metadata
            try:
                laws[pname] = distribution(law, float(vehicle.get(pname)), meta["lo"],
                                           meta["hi"], f"{pre}laws.{pname}")
            except ValueError as exc:
                key, _, expected = str(exc).partition(": ")
                raise _err(src, key, expected) from None
        if not laws:
            raise _err(src, pre + "parameters", "at least one parameter (parameters = "
                       "[...] with declared laws, or laws = {...})")
        metrics = t.metrics if t.metrics is not None else list(EXACT_METRICS)
        for m in metrics:
            if m not in EXACT_METRICS:
                raise _err(src, pre + "metrics", f"metrics from {list(EXACT_METRICS)}", m)
        n = t.samples if t.samples is not None else UNC_DEFAULT_SAMPLES[t.method]
        if t.method in ("sobol", "dgsm") and n & (n - 1):
            raise _err(src, pre + "samples", "a power of 2 (Sobol' points balance only "
                       "then)", n)
        out.append(UncertaintySpec(uname, t.method, laws, n, t.seed,
                                   list(t.modes or cases.modes), list(metrics)))
    return out


def _parse_optimisations(raw: dict[str, Any], src: str, vehicle: Vehicle,
                         overrides: dict[str, Any], cases: CasesTable, env: dict[str, Any],
                         known: list[str], archs: dict[str, dict[str, str]]
                         ) -> list[OptimisationSpec]:
    ol = raw.get("optimisation", [])
    if isinstance(ol, dict):
        ol = [ol]
    if not isinstance(ol, list):
        raise _err(src, "optimisation", "an array of tables [[optimisation]]", ol)
    out = []
    seen = set()
    for k, o in enumerate(ol):
        pre = f"optimisation[{k}]."
        inherit = {"mode": cases.modes[0], "speed_kph": cases.speeds_kph[0],
                   "mu": cases.mu[0], "slip_limits": cases.slip_limits[0]}
        o_ = dict(o) if isinstance(o, dict) else o
        cons = o_.pop("constraints", []) if isinstance(o_, dict) else []
        t = parse_table(src, pre, o_, OptimisationTable, inherit)
        if t.mode not in known:
            raise _err(src, pre + "mode", f"a mode or architecture name from {known}", t.mode)
        oname = t.name if t.name is not None else f"optimisation{k}"
        if not oname or oname in seen:
            raise _err(src, pre + "name", "a unique non-empty string", oname)
        seen.add(oname)
        acc = t.accelerating_only if t.accelerating_only is not None else (
            t.objective == "pi_acc")
        if not t.parameters:
            raise _err(src, pre + "parameters", "a table of parameter = [lo, hi]", t.parameters)
        box = {}
        pair = numbers(None, "", "two numbers [lo, hi]", scalar_ok=False).metadata["rule"]
        for pname, b in t.parameters.items():
            key = f"{pre}parameters.{pname}"
            _check_param(src, key, pname, vehicle)
            vals = check_value(src, key, b, pair)
            if len(vals) != 2 or not vals[0] < vals[1]:
                raise _err(src, key, "[lo, hi] with lo < hi", b)
            for v in vals:
                try:
                    vehicle.check_overrides({**overrides, pname: float(v)},
                                            source=f"{src} [{pre[:-1]}]")
                except ConfigError as exc:
                    raise _err(src, key, f"bounds inside the parameter's range ({exc})"
                               ) from None
            box[pname] = (float(vals[0]), float(vals[1]))
        if not isinstance(cons, list) or not all(isinstance(c, dict) for c in cons):
            raise _err(src, pre + "constraints", "an array of tables {metric, equals|min|max}",
                       cons)
        for j, c in enumerate(cons):
            for k2 in ("equals", "min", "max"):
                if k2 in c and (isinstance(c[k2], bool) or not isinstance(c[k2], int | float)):
                    raise _err(src, f"{pre}constraints[{j}].{k2}", "a number", c[k2])
        spec = OptimisationSpec(name=oname, objective=t.objective, parameters=box,
                                method=t.method, mode=str(t.mode),
                                speed_kph=float(t.speed_kph or 0.0), mu=float(t.mu or 0.0),
                                slip_limits=str(t.slip_limits), accelerating_only=acc,
                                max_iterations=t.max_iterations, seed=t.seed,
                                envelope=dict(env), constraints=[dict(c) for c in cons],
                                architecture=archs.get(str(t.mode)))
        try:
            spec.validate(src)
        except ConfigError as exc:
            raise _err(src, pre + exc.key, exc.expected, exc.got) from None
        out.append(spec)
    return out


def grid_points(spec: StudySpec) -> list[dict[str, float]]:
    """The vehicle-parameter points of the grid (``[{}]`` without a grid)."""
    axes = spec.grid_axes
    if not axes:
        return [{}]
    if spec.grid_combine == "zip":
        return [dict(zip(axes, vals, strict=True)) for vals in zip(*axes.values(), strict=True)]
    return [dict(zip(axes, vals, strict=True)) for vals in itertools.product(*axes.values())]


def expand(spec: StudySpec) -> Study:
    """The cases of a parsed study: every grid point at every operating point, the base and
    perturbed cases of each sensitivity analysis (shared where equal), each validated as a
    vehicle. A study of more than :data:`MAX_CASES` (counted first) is refused."""
    src, vehicle, overrides, ct = spec.src, spec.vehicle, spec.overrides, spec.cases
    n = count_cases(spec)
    if n > MAX_CASES:
        raise _err(src, "grid", f"at most {MAX_CASES} cases (this study has {n}: split it into "
                   "several studies)")
    points = grid_points(spec)
    for gp in points:  # every grid point must be a valid vehicle
        try:
            vehicle.check_overrides({**overrides, **gp}, source=f"{src} [grid]")
        except ConfigError as exc:
            raise _err(src, "grid.parameters", f"values giving a valid vehicle ({exc})"
                       ) from None
    # the case identity holds the vehicle's values and the package version, not only the
    # vehicle's path: a resume after the file was edited, or after an update changed the
    # bundled data or the code, would otherwise mix two vehicles in one file
    base = {"vehicle": spec.vehicle_ref, "vehicle_digest": vehicle_digest(vehicle),
            "sbtv_version": __version__, "solver": ct.solver, "steering": ct.steering,
            "steering_points": ct.steering_points, "accelerating_only": ct.accelerating_only,
            "envelope": spec.envelope, "installed": ct.installed}
    if spec.ymd is not None:  # only then: the cases of a study without one keep their ids
        base["ymd"] = spec.ymd
    cases: dict[str, Case] = {}
    varied_of: dict[str, dict[str, float]] = {}

    def add(kind: str, mode: str, v: float, mu: float, slip: str, ov: dict[str, float],
            varied: dict[str, float]) -> str:
        inputs = {**base, "mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                  "overrides": dict(sorted(ov.items()))}
        if mode in spec.architectures:  # a study's own architecture (built-ins: by name)
            inputs["architecture"] = dict(spec.architectures[mode])
        cid = case_id(inputs)
        if cid not in cases:
            cases[cid] = Case(cid, _label(inputs, varied), kind, inputs)
            varied_of[cid] = varied
        return cid

    for gp, mode, v, mu, slip in itertools.product(points, ct.modes, ct.speeds_kph, ct.mu,
                                                   ct.slip_limits):
        add("grid", mode, v, mu, slip, {**overrides, **gp}, gp)

    # sensitivity analyses (finite differences: perturbed cases; exact: gradients of the
    # base case from its own solution)
    gradients: dict[str, set[str]] = {}
    sens_cases: dict[str, dict[str, Any]] = {}
    for k, s in enumerate(spec.sensitivities):
        pre = f"sensitivity[{k}]."
        rel, ab = s.relative_step, s.absolute_step
        entries = []
        for mode, v, mu, slip in itertools.product(s.modes, ct.speeds_kph, ct.mu,
                                                   ct.slip_limits):
            base_id = add("grid", mode, v, mu, slip, dict(overrides), {})
            if s.method == "exact":
                gradients.setdefault(base_id, set()).update(s.parameters)
                ov0 = vehicle.with_overrides(overrides)
                for pname in s.parameters:
                    entries.append({"mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                                    "parameter": pname,
                                    "unit": leaf_spec(pname).metadata["unit"],
                                    "base_value": float(ov0.get(pname)), "step": 0.0,
                                    "base": base_id})
                continue
            for pname in s.parameters:
                if pname == ROAD_FRICTION:  # an operating condition, not a vehicle parameter
                    h = rel * mu if rel is not None else float(ab or 0.0)
                    for m in (mu - h, mu + h):  # refused here, not when the case computes
                        if not in_range(m, MU_RANGE):
                            raise _err(src, pre + ("relative_step" if rel is not None
                                                   else "absolute_step"),
                                       "a step that keeps mu in [{:g}, {:g}] (mu {:g} -> "
                                       "{:g})".format(*MU_RANGE, mu, m))
                    ids = {tag: add("sensitivity", mode, v, mu + sign * h, slip,
                                    dict(overrides), {"mu": mu + sign * h})
                           for sign, tag in ((-1, "minus"), (1, "plus"))}
                    entries.append({"mode": mode, "speed_kph": v, "mu": mu,
                                    "slip_limits": slip, "parameter": "mu", "unit": "-",
                                    "base_value": mu, "step": h, "base": base_id, **ids})
                    continue
                p0 = float(vehicle.with_overrides(overrides).get(pname))
                h = rel * abs(p0) if rel is not None else float(ab or 0.0)
                if h == 0:
                    raise _err(src, pre + "relative_step", f"an absolute_step: {pname} is 0, "
                               "so a relative step is zero")
                ids = {}
                for sign, tag in ((-1, "minus"), (1, "plus")):
                    ov = {**overrides, pname: p0 + sign * h}
                    try:
                        vehicle.check_overrides(ov, source=f"{src} [{pre[:-1]}]")
                    except ConfigError as exc:
                        raise _err(src, pre + "parameters", f"steps that keep {pname} valid "
                                   f"({exc})") from None
                    ids[tag] = add("sensitivity", mode, v, mu, slip, ov,
                                   {pname: p0 + sign * h})
                entries.append({"mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                                "parameter": pname, "unit": leaf_spec(pname).metadata["unit"],
                                "base_value": p0, "step": h, "base": base_id, **ids})
        sens_cases[s.name] = {"metrics": s.metrics, "method": s.method, "entries": entries}

    unc_cases = _expand_uncertainties(spec, vehicle, overrides, ct, add, gradients)
    if not cases:
        raise _err(src, "cases", "at least one case")
    _unique_labels(cases, varied_of)
    if gradients:  # a case asked for gradients is a different computation: new id
        remap = {}
        for old, params in gradients.items():
            c = cases.pop(old)
            c.inputs["gradients"] = sorted(params)
            c.case_id = case_id(c.inputs)
            cases[c.case_id] = c
            remap[old] = c.case_id
        for sc in sens_cases.values():
            for e in sc["entries"]:
                for tag in ("base", "minus", "plus"):
                    if tag in e and e[tag] in remap:
                        e[tag] = remap[e[tag]]
        for uc in unc_cases.values():
            for e in uc["entries"]:
                e["cases"] = [remap.get(c, c) for c in e["cases"]]
                if e.get("base") in remap:
                    e["base"] = remap[e["base"]]
    return Study(name=str(spec.study.name), description=spec.study.description, path=src,
                 text=spec.text, raw=spec.raw, vehicle=vehicle, cases=list(cases.values()),
                 sensitivities=spec.sensitivities, sensitivity_cases=sens_cases,
                 optimisations=spec.optimisations, base_overrides=dict(overrides),
                 vehicle_ref=spec.vehicle_ref, uncertainty_cases=unc_cases)


def _expand_uncertainties(spec: StudySpec, vehicle: Vehicle, overrides: dict[str, Any],
                          ct: CasesTable, add: Any, gradients: dict[str, set[str]]
                          ) -> dict[str, dict[str, Any]]:
    """The cases of every [[uncertainty]]: the base case with gradients (first-order), or
    one case per sample and mode (the same samples for every mode: common random numbers,
    so that comparisons see the same vehicles); dgsm's samples with gradients."""
    out: dict[str, dict[str, Any]] = {}
    ov0 = vehicle.with_overrides(overrides)
    for u in spec.uncertainties:
        params = list(u.laws)
        laws = [u.laws[p] for p in params]
        theta0 = [float(ov0.get(p)) for p in params]
        entries = []
        for v, mu, slip in itertools.product(ct.speeds_kph, ct.mu, ct.slip_limits):
            if u.method == "first-order":
                for mode in u.modes:
                    base = add("grid", mode, v, mu, slip, dict(overrides), {})
                    gradients.setdefault(base, set()).update(params)
                    entries.append({"mode": mode, "speed_kph": v, "mu": mu,
                                    "slip_limits": slip, "cases": [], "base": base,
                                    "theta0": theta0})
                continue
            units = unit_samples(u.method, u.samples, len(params), u.seed)
            values = to_values(units, laws)
            for mode in u.modes:
                ids = []
                for k, row in enumerate(values):
                    ov = {**overrides, **{p: float(x) for p, x in zip(params, row,
                                                                       strict=True)}}
                    cid = add("uncertainty", mode, v, mu, slip, ov,
                              {f"{u.name}_sample": k})
                    if u.method == "dgsm":
                        gradients.setdefault(cid, set()).update(params)
                    ids.append(cid)
                entries.append({"mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                                "cases": ids, "u": units.tolist(), "x": values.tolist(),
                                "theta0": theta0})
        out[u.name] = {"method": u.method, "metrics": u.metrics, "parameters": params,
                       "laws": [d.as_dict() for d in laws], "seed": u.seed,
                       "samples": u.samples, "entries": entries}
    return out


def _check_param(src: str, key: str, pname: str, vehicle: Vehicle) -> None:
    try:
        meta = leaf_spec(pname).metadata
    except KeyError:
        import difflib

        from sbtv.model.params import all_leaf_paths

        near = difflib.get_close_matches(pname, all_leaf_paths(), n=2, cutoff=0.5)
        raise _err(src, key, "a vehicle parameter path" + (
            f" (did you mean {', '.join(near)}?)" if near else ""), pname) from None
    if "options" in meta:
        raise _err(src, key, "a numeric vehicle parameter", pname)
    if not math.isfinite(float(vehicle.get(pname))):
        raise _err(src, key, "a finite parameter", pname)
