"""Study files (TOML): validation before any computation, and expansion into cases.

A study::

    [study]
    name = "quickstart"
    description = "SbW vs SbTV at 50 km/h"

    [vehicle]
    name = "x5_e70_sbtv"              # or path = "my_vehicle.toml" (relative to the study)
    overrides = { "front.spacer_width" = 0.0 }

    [cases]
    modes = ["sbw", "sbtv"]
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

Every error names the file, the key and what was expected.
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

from sbtv.conventions import DEFAULT_VEHICLE, MODES, MU_RANGE, SPEED_RANGE_KPH, in_range
from sbtv.errors import ConfigError
from sbtv.model.params import Vehicle, leaf_spec, load_vehicle
from sbtv.problem.envelope import EnvelopeSettings
from sbtv.problem.qss import SLIP_PRESETS

MAX_CASES_WITHOUT_CONFIRM = 200
"""Above this many cases ``sbtv run`` asks for ``--yes``."""
METRICS = ("pi", "pi_acc", "si", "ay_max")
"""Ratings a finite-difference sensitivity analysis can differentiate."""
ROAD_FRICTION = "mu"
"""A sensitivity parameter that is the road friction of the case, not a vehicle parameter."""
EXACT_METRICS = ("pi", "pi_acc", "si", "ay_max")
"""Ratings with an exact (envelope-theorem) derivative, see sbtv.problem.sensitivity."""

_TOP = {"study", "vehicle", "cases", "envelope", "grid", "sensitivity", "optimisation"}
_STUDY = {"name", "description"}
_VEHICLE = {"name", "path", "overrides"}
_CASES = {"modes", "speeds_kph", "mu", "slip_limits", "solver", "steering", "steering_points",
          "accelerating_only"}
_ENVELOPE = {"n_initial", "max_points", "refine_tol", "min_spacing"}
_GRID = {"combine", "parameters"}
_SENS = {"name", "parameters", "relative_step", "absolute_step", "method", "modes", "metrics"}
_OPT = {"name", "objective", "method", "mode", "speed_kph", "mu", "slip_limits",
        "accelerating_only", "max_iterations", "seed", "parameters", "constraints"}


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
    """name -> {(mode, op, param): {"base": id, "minus": id, "plus": id, "step": h}}"""
    optimisations: list[Any] = field(default_factory=list)
    """OptimisationSpec of every [[optimisation]] (run after the cases)."""
    base_overrides: dict[str, Any] = field(default_factory=dict)
    vehicle_ref: str = DEFAULT_VEHICLE

    def resolved_json(self) -> str:
        """The resolved study (cases and their inputs) as JSON."""
        return json.dumps({"name": self.name, "description": self.description,
                           "cases": [{"id": c.case_id, "label": c.label, "kind": c.kind,
                                      "inputs": c.inputs} for c in self.cases],
                           "sensitivity": self.sensitivity_cases}, sort_keys=True)


def _err(src: str, key: str, expected: str, got: Any = None) -> ConfigError:
    return ConfigError(src, key, expected, got)


def _check_keys(src: str, table: Any, allowed: set[str], prefix: str) -> None:
    if not isinstance(table, dict):
        raise _err(src, prefix.rstrip("."), "a table", table)
    for k in table:
        if k not in allowed:
            import difflib

            near = difflib.get_close_matches(k, sorted(allowed), n=1)
            hint = f"did you mean '{prefix}{near[0]}'?" if near else (
                f"one of {sorted(allowed)}")
            raise _err(src, f"{prefix}{k}", f"a known key ({hint})")


def _list_of(src: str, key: str, v: Any, kind: type | tuple[type, ...], what: str,
             allow_scalar: bool = True) -> list[Any]:
    if allow_scalar and isinstance(v, kind) and not isinstance(v, list):
        v = [v]
    if not isinstance(v, list) or not v:
        raise _err(src, key, f"a non-empty list of {what}", v)
    for item in v:
        if isinstance(item, bool) and kind is not bool or not isinstance(item, kind):
            raise _err(src, key, f"a list of {what}", item)
    return v


def _values(src: str, key: str, spec: Any) -> list[float]:
    """Grid values: a list of numbers or {start, stop, num} (inclusive)."""
    if isinstance(spec, dict):
        _check_keys(src, spec, {"start", "stop", "num"}, key + ".")
        try:
            start, stop, num = float(spec["start"]), float(spec["stop"]), spec["num"]
        except KeyError as exc:
            raise _err(src, f"{key}.{exc.args[0]}", "a value (the key is missing)") from None
        if not isinstance(num, int) or num < 1:
            raise _err(src, f"{key}.num", "an integer >= 1", num)
        return [float(v) for v in np.linspace(start, stop, num)]
    vals = _list_of(src, key, spec, (int, float), "numbers")
    return [float(v) for v in vals]


def case_id(inputs: dict[str, Any]) -> str:
    """Stable id: a hash of the resolved inputs (sorted JSON)."""
    text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _label(inputs: dict[str, Any], varied: dict[str, float]) -> str:
    parts = [inputs["mode"], f"{inputs['speed_kph']:g}kph", f"mu{inputs['mu']:g}"]
    if inputs["slip_limits"] != "drivable":
        parts.append(str(inputs["slip_limits"]))
    parts += [f"{k}={v:g}" for k, v in varied.items()]
    return "_".join(parts)


def load_study(path: str | Path) -> Study:
    """Read, validate and expand a study file (no computation)."""
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise _err(src, "<file>", "an existing study TOML file")
    text = path.read_text()
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _err(src, "<file>", f"valid TOML ({exc})") from None
    return parse_study(raw, src, text, base_dir=path.parent)


def parse_study(raw: dict[str, Any], src: str = "<study>", text: str = "",
                base_dir: Path | None = None) -> Study:
    """Validate a study mapping and expand it into cases."""
    _check_keys(src, raw, _TOP, "")
    st = raw.get("study")
    if st is None:
        raise _err(src, "study", "a [study] table with a name")
    _check_keys(src, st, _STUDY, "study.")
    name = st.get("name")
    if not isinstance(name, str) or not name or any(c in name for c in "/\\ "):
        raise _err(src, "study.name", "a non-empty name without spaces or slashes", name)
    desc = st.get("description", "")
    if not isinstance(desc, str):
        raise _err(src, "study.description", "a string", desc)

    # vehicle
    vt = raw.get("vehicle", {"name": DEFAULT_VEHICLE})
    _check_keys(src, vt, _VEHICLE, "vehicle.")
    if ("name" in vt) == ("path" in vt):
        raise _err(src, "vehicle", "exactly one of vehicle.name or vehicle.path")
    overrides = vt.get("overrides", {})
    if not isinstance(overrides, dict):
        raise _err(src, "vehicle.overrides", "a table of dotted parameter paths", overrides)
    if "path" in vt:
        vpath = Path(vt["path"])
        if base_dir is not None and not vpath.is_absolute():
            vpath = base_dir / vpath
        vehicle_ref = str(vpath)
    else:
        vehicle_ref = vt["name"]
    try:
        vehicle = load_vehicle(vehicle_ref)
        vehicle.with_overrides(overrides, source=f"{src} [vehicle.overrides]")
    except ConfigError as exc:
        raise _err(src, "vehicle", f"a valid vehicle ({exc})") from None

    # cases
    ct = raw.get("cases")
    if ct is None:
        raise _err(src, "cases", "a [cases] table (modes, speeds_kph, ...)")
    _check_keys(src, ct, _CASES, "cases.")
    modes = _list_of(src, "cases.modes", ct.get("modes", ["sbw", "sbtv"]), str, "mode names")
    for m in modes:
        if m not in MODES:
            raise _err(src, "cases.modes", f"modes from {list(MODES)}", m)
    speeds = [float(v) for v in _list_of(src, "cases.speeds_kph", ct.get("speeds_kph", [50.0]),
                                         (int, float), "speeds in km/h")]
    for v in speeds:
        if not in_range(v, SPEED_RANGE_KPH):
            raise _err(src, "cases.speeds_kph",
                       "speeds in [{:g}, {:g}] km/h".format(*SPEED_RANGE_KPH), v)
    mus = [float(v) for v in _list_of(src, "cases.mu", ct.get("mu", [1.0]), (int, float),
                                      "friction coefficients")]
    for v in mus:
        if not in_range(v, MU_RANGE):
            raise _err(src, "cases.mu", "friction coefficients in [{:g}, {:g}]".format(*MU_RANGE),
                       v)
    slips = _list_of(src, "cases.slip_limits", ct.get("slip_limits", ["drivable"]), str,
                     "slip-limit preset names")
    for s_ in slips:
        if s_ not in SLIP_PRESETS:
            raise _err(src, "cases.slip_limits", f"presets from {list(SLIP_PRESETS)}", s_)
    solver = ct.get("solver", "ipopt")
    from sbtv.solvers import available_solvers

    if solver not in available_solvers():
        raise _err(src, "cases.solver", f"one of {available_solvers()}", solver)
    steering = ct.get("steering", True)
    if not isinstance(steering, bool):
        raise _err(src, "cases.steering", "true or false", steering)
    sp = ct.get("steering_points", 10)
    if isinstance(sp, bool) or not isinstance(sp, int) or not 4 <= sp <= 100:
        raise _err(src, "cases.steering_points", "an integer in [4, 100]", sp)
    acc_only = ct.get("accelerating_only", False)
    if not isinstance(acc_only, bool):
        raise _err(src, "cases.accelerating_only", "true or false", acc_only)

    # envelope settings
    et = raw.get("envelope", {})
    _check_keys(src, et, _ENVELOPE, "envelope.")
    env_settings: dict[str, Any] = {}
    for k, v in et.items():
        want_int = k in ("n_initial", "max_points")
        if isinstance(v, bool) or not isinstance(v, int if want_int else (int, float)):
            raise _err(src, f"envelope.{k}", "an integer" if want_int else "a number", v)
        env_settings[k] = v
    try:
        EnvelopeSettings(**env_settings).validate()
    except ConfigError as exc:
        raise _err(src, f"envelope.{exc.key}", exc.expected, exc.got) from None

    # grid
    grid_points: list[dict[str, float]] = [{}]
    gt = raw.get("grid")
    if gt is not None:
        _check_keys(src, gt, _GRID, "grid.")
        combine = gt.get("combine", "product")
        if combine not in ("product", "zip"):
            raise _err(src, "grid.combine", "'product' or 'zip'", combine)
        params = gt.get("parameters")
        if not isinstance(params, dict) or not params:
            raise _err(src, "grid.parameters", "a non-empty table of parameter -> values")
        axes = {}
        for pname, spec in params.items():
            key = f"grid.parameters.{pname}"
            _check_param(src, key, pname, vehicle)
            axes[pname] = _values(src, key, spec)
        if combine == "zip":
            lengths = {len(v) for v in axes.values()}
            if len(lengths) != 1:
                raise _err(src, "grid.parameters", "lists of equal length for combine = 'zip'",
                           {k: len(v) for k, v in axes.items()})
            grid_points = [dict(zip(axes, vals, strict=True)) for vals in zip(*axes.values(),
                                                                             strict=True)]
        else:
            grid_points = [dict(zip(axes, vals, strict=True))
                           for vals in itertools.product(*axes.values())]
        for gp in grid_points:  # every grid point must be a valid vehicle
            try:
                vehicle.with_overrides({**overrides, **gp}, source=f"{src} [grid]")
            except ConfigError as exc:
                raise _err(src, "grid.parameters", f"values giving a valid vehicle ({exc})"
                           ) from None

    base = {"vehicle": vehicle_ref, "solver": solver, "steering": steering,
            "steering_points": sp, "accelerating_only": acc_only, "envelope": env_settings}
    cases: dict[str, Case] = {}

    def add(kind: str, mode: str, v: float, mu: float, slip: str, ov: dict[str, float],
            varied: dict[str, float]) -> str:
        inputs = {**base, "mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                  "overrides": dict(sorted(ov.items()))}
        cid = case_id(inputs)
        if cid not in cases:
            cases[cid] = Case(cid, _label(inputs, varied), kind, inputs)
        return cid

    for gp, mode, v, mu, slip in itertools.product(grid_points, modes, speeds, mus, slips):
        add("grid", mode, v, mu, slip, {**overrides, **gp}, gp)

    # sensitivity analyses (finite differences: perturbed cases; exact: gradients of the
    # base case from its own solution)
    gradients: dict[str, set[str]] = {}
    sens_specs: list[SensitivitySpec] = []
    sens_cases: dict[str, dict[str, Any]] = {}
    sl = raw.get("sensitivity", [])
    if not isinstance(sl, list):
        raise _err(src, "sensitivity", "an array of tables [[sensitivity]]", sl)
    for k, s in enumerate(sl):
        pre = f"sensitivity[{k}]."
        _check_keys(src, s, _SENS, pre)
        sname = s.get("name", f"sensitivity{k}")
        if not isinstance(sname, str) or not sname:
            raise _err(src, pre + "name", "a non-empty string", sname)
        plist = _list_of(src, pre + "parameters", s.get("parameters"), str, "parameter paths",
                         allow_scalar=False)
        for pname in plist:
            if pname != ROAD_FRICTION:
                _check_param(src, pre + "parameters", pname, vehicle)
        method = s.get("method", "finite-difference")
        if method not in ("finite-difference", "exact"):
            raise _err(src, pre + "method", "'finite-difference' or 'exact'", method)
        if method == "exact" and ROAD_FRICTION in plist:
            raise _err(src, pre + "parameters", "vehicle parameters only with method = "
                       "'exact' (mu also scales the slip limits, which the envelope theorem "
                       "does not see): use 'finite-difference' for mu")
        rel, ab = s.get("relative_step"), s.get("absolute_step")
        if method == "exact" and rel is None and ab is None:
            rel = 0.05  # unused by the exact method; kept for the table's step column
        if (rel is None) == (ab is None):
            raise _err(src, pre + "relative_step", "exactly one of relative_step or "
                       "absolute_step")
        step = rel if rel is not None else ab
        if isinstance(step, bool) or not isinstance(step, int | float) or not step > 0:
            raise _err(src, pre + ("relative_step" if rel is not None else "absolute_step"),
                       "a positive number", step)
        if rel is not None and rel > 0.5:
            raise _err(src, pre + "relative_step", "a relative step <= 0.5", rel)
        smodes = _list_of(src, pre + "modes", s.get("modes", modes), str, "mode names")
        for m in smodes:
            if m not in MODES:
                raise _err(src, pre + "modes", f"modes from {list(MODES)}", m)
        default_metrics = list(EXACT_METRICS if method == "exact" else METRICS)
        metrics = _list_of(src, pre + "metrics", s.get("metrics", default_metrics), str,
                           "metric names")
        allowed = EXACT_METRICS if method == "exact" else METRICS
        for m in metrics:
            if m not in allowed:
                raise _err(src, pre + "metrics", f"metrics from {list(allowed)}", m)
        spec = SensitivitySpec(sname, plist, rel, ab, method, smodes, metrics)
        sens_specs.append(spec)
        entries = []
        for mode, v, mu, slip in itertools.product(smodes, speeds, mus, slips):
            base_id = add("grid", mode, v, mu, slip, dict(overrides), {})
            if method == "exact":
                gradients.setdefault(base_id, set()).update(plist)
                ov0 = vehicle.with_overrides(overrides)
                for pname in plist:
                    entries.append({"mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                                    "parameter": pname,
                                    "unit": leaf_spec(pname).metadata["unit"],
                                    "base_value": float(ov0.get(pname)), "step": 0.0,
                                    "base": base_id})
                continue
            for pname in plist:
                if pname == ROAD_FRICTION:  # an operating condition, not a vehicle parameter
                    h = rel * mu if rel is not None else ab
                    ids = {tag: add("sensitivity", mode, v, mu + sign * h, slip,
                                    dict(overrides), {"mu": mu + sign * h})
                           for sign, tag in ((-1, "minus"), (1, "plus"))}
                    entries.append({"mode": mode, "speed_kph": v, "mu": mu,
                                    "slip_limits": slip, "parameter": "mu", "unit": "-",
                                    "base_value": mu, "step": h, "base": base_id, **ids})
                    continue
                p0 = float(vehicle.with_overrides(overrides).get(pname))
                h = rel * abs(p0) if rel is not None else ab
                if h == 0:
                    raise _err(src, pre + "relative_step", f"an absolute_step: {pname} is 0, "
                               "so a relative step is zero")
                ids = {}
                for sign, tag in ((-1, "minus"), (1, "plus")):
                    ov = {**overrides, pname: p0 + sign * h}
                    try:
                        vehicle.with_overrides(ov, source=f"{src} [{pre[:-1]}]")
                    except ConfigError as exc:
                        raise _err(src, pre + "parameters", f"steps that keep {pname} valid "
                                   f"({exc})") from None
                    ids[tag] = add("sensitivity", mode, v, mu, slip, ov,
                                   {pname: p0 + sign * h})
                entries.append({"mode": mode, "speed_kph": v, "mu": mu, "slip_limits": slip,
                                "parameter": pname, "unit": leaf_spec(pname).metadata["unit"],
                                "base_value": p0, "step": h, "base": base_id, **ids})
        sens_cases[sname] = {"metrics": metrics, "method": method, "entries": entries}

    if not cases:
        raise _err(src, "cases", "at least one case")
    if gradients:  # a case asked for gradients is a different computation: new id
        remap = {}
        for old, params in gradients.items():
            c = cases.pop(old)
            c.inputs["gradients"] = sorted(params)
            c.case_id = case_id(c.inputs)
            cases[c.case_id] = c
            remap[old] = c.case_id
        for spec in sens_cases.values():
            for e in spec["entries"]:
                for tag in ("base", "minus", "plus"):
                    if tag in e and e[tag] in remap:
                        e[tag] = remap[e[tag]]
    opts = _parse_optimisations(raw, src, vehicle, overrides, modes, speeds, mus, slips,
                                env_settings)
    return Study(name=name, description=desc, path=src, text=text, raw=copy.deepcopy(raw),
                 vehicle=vehicle, cases=list(cases.values()), sensitivities=sens_specs,
                 sensitivity_cases=sens_cases, optimisations=opts,
                 base_overrides=dict(overrides), vehicle_ref=vehicle_ref)


def _parse_optimisations(raw: dict[str, Any], src: str, vehicle: Vehicle,
                         overrides: dict[str, Any], modes: list[str], speeds: list[float],
                         mus: list[float], slips: list[str], env_settings: dict[str, Any]
                         ) -> list[Any]:
    from sbtv.study.optimise import METHODS, OBJECTIVES, OptimisationSpec

    ol = raw.get("optimisation", [])
    if isinstance(ol, dict):
        ol = [ol]
    if not isinstance(ol, list):
        raise _err(src, "optimisation", "an array of tables [[optimisation]]", ol)
    out = []
    names = set()
    for k, o in enumerate(ol):
        pre = f"optimisation[{k}]."
        _check_keys(src, o, _OPT, pre)
        oname = o.get("name", f"optimisation{k}")
        if not isinstance(oname, str) or not oname or oname in names:
            raise _err(src, pre + "name", "a unique non-empty string", oname)
        names.add(oname)
        objective = o.get("objective", "pi_acc")
        if objective not in OBJECTIVES:
            raise _err(src, pre + "objective", f"one of {list(OBJECTIVES)}", objective)
        method = o.get("method", "slsqp")
        if method not in METHODS:
            raise _err(src, pre + "method", f"one of {list(METHODS)}", method)
        mode = o.get("mode", modes[0])
        if mode not in MODES:
            raise _err(src, pre + "mode", f"one of {list(MODES)}", mode)
        speed = o.get("speed_kph", speeds[0])
        mu = o.get("mu", mus[0])
        for key, val, lo_, hi_ in (("speed_kph", speed, *SPEED_RANGE_KPH), ("mu", mu, *MU_RANGE)):
            if isinstance(val, bool) or not isinstance(val, int | float) or not lo_ <= val <= hi_:
                raise _err(src, pre + key, f"a number in [{lo_:g}, {hi_:g}]", val)
        slip = o.get("slip_limits", slips[0])
        if slip not in SLIP_PRESETS:
            raise _err(src, pre + "slip_limits", f"one of {list(SLIP_PRESETS)}", slip)
        acc = o.get("accelerating_only", objective == "pi_acc")
        if not isinstance(acc, bool):
            raise _err(src, pre + "accelerating_only", "true or false", acc)
        mi = o.get("max_iterations", 30)
        seed = o.get("seed", 0)
        for key, val in (("max_iterations", mi), ("seed", seed)):
            if isinstance(val, bool) or not isinstance(val, int) or val < 0:
                raise _err(src, pre + key, "a non-negative integer", val)
        params = o.get("parameters")
        if not isinstance(params, dict) or not params:
            raise _err(src, pre + "parameters", "a table of parameter = [lo, hi]", params)
        box = {}
        for pname, b in params.items():
            key = f"{pre}parameters.{pname}"
            _check_param(src, key, pname, vehicle)
            vals = _list_of(src, key, b, (int, float), "two numbers [lo, hi]",
                            allow_scalar=False)
            if len(vals) != 2 or not vals[0] < vals[1]:
                raise _err(src, key, "[lo, hi] with lo < hi", b)
            for v in vals:
                try:
                    vehicle.with_overrides({**overrides, pname: float(v)},
                                           source=f"{src} [{pre[:-1]}]")
                except ConfigError as exc:
                    raise _err(src, key, f"bounds inside the parameter's range ({exc})"
                               ) from None
            box[pname] = (float(vals[0]), float(vals[1]))
        cons = o.get("constraints", [])
        if not isinstance(cons, list) or not all(isinstance(c, dict) for c in cons):
            raise _err(src, pre + "constraints", "an array of tables {metric, equals|min|max}",
                       cons)
        for j, c in enumerate(cons):
            for k2 in ("equals", "min", "max"):
                if k2 in c and (isinstance(c[k2], bool) or not isinstance(c[k2], int | float)):
                    raise _err(src, f"{pre}constraints[{j}].{k2}", "a number", c[k2])
        spec = OptimisationSpec(name=oname, objective=objective, parameters=box,
                                method=method, mode=mode, speed_kph=float(speed), mu=float(mu),
                                slip_limits=slip, accelerating_only=acc, max_iterations=mi,
                                seed=seed, envelope=dict(env_settings),
                                constraints=[dict(c) for c in cons])
        try:
            spec.validate(src)
        except ConfigError as exc:
            raise _err(src, pre + exc.key, exc.expected, exc.got) from None
        out.append(spec)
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
