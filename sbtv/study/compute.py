"""Computing one case: envelope and steering characteristic, as a
:class:`~sbtv.store.case.CaseResult` for storage.

``run_case`` is what executors (serial, processes, Dask) call; it takes picklable plain
inputs, returns a picklable ``CaseResult`` carrying the case's id, and never raises: an
exception becomes a failed case with its traceback.
"""

from __future__ import annotations

import os
import time
import traceback
from typing import Any

import numpy as np

from sbtv.model.vehicle import INPUT_NAMES, STATE_NAMES
from sbtv.store.case import CaseResult


def points_table(points: list[Any], output_names: list[str],
                 state_names: list[str] | None = None, input_names: list[str] | None = None
                 ) -> dict[str, Any]:
    """Column arrays of a list of PointResult (what the HDF5 envelope group holds); the state
    and input columns are ``state_names`` / ``input_names`` (default: the thesis modes',
    :data:`sbtv.model.vehicle.STATE_NAMES`; an architecture has more)."""
    state_names = state_names or STATE_NAMES
    input_names = input_names or INPUT_NAMES
    n = len(points)
    nan = float("nan")
    tab: dict[str, Any] = {
        "ax": np.array([p.ax for p in points], float),
        "ay": np.array([p.ay for p in points], float),
        "ax_target": np.array([nan if p.ax_target is None else p.ax_target for p in points]),
        "success": np.array([p.success for p in points], bool),
        "status": [p.status for p in points],
        "termination": [p.termination for p in points],
        "message": [p.message for p in points],
        "kind": [p.kind for p in points],
        "border": ["+".join(p.border) for p in points],
        "solver": [p.solver for p in points],
        "iterations": np.array([p.iterations for p in points], np.int64),
        "attempts": np.array([p.attempts for p in points], np.int64),
        "solve_time": np.array([p.solve_time for p in points], float),
        "kkt_max": np.array([p.kkt_max for p in points], float),
        "torque_difference": np.array([p.torque_difference for p in points], float),
        "state": np.array([[p.state[k] for k in state_names] for p in points],
                          float).reshape(n, len(state_names)),
        "inputs": np.array([[p.inputs[k] for k in input_names] for p in points],
                           float).reshape(n, len(input_names)),
        "outputs": np.array([[p.outputs.get(k, nan) for k in output_names] for p in points],
                            float).reshape(n, len(output_names)),
    }
    tab.update(stability_columns(points))
    return tab


N_EIGENVALUES = 30
"""Eigenvalue columns per point (the rack-free loops' 22 states and the tyres' 8 lagged slips;
SbW's 28 pad with NaN, 20 and 22 without the lag); an architecture with two free racks has
32, and its case's columns are that wide."""


def stability_columns(points: list[Any]) -> dict[str, Any]:
    """The points' linearised stability (:mod:`sbtv.model.stability`) as columns:
    ``stability`` (stable | unstable | unknown | not computed), its ``stability_loop`` and
    ``stability_reason``, ``max_real_eigenvalue`` (1/s), ``rack_stiffness`` (frozen
    dQ_u/du, N/m), ``yaw_margin`` (1/s), the closed dT loop's ``stability_closed``,
    ``max_real_eigenvalue_closed`` and ``yaw_margin_closed`` (SbTV and combined; else
    ``not computed`` / NaN), and ``eigenvalues_real`` / ``eigenvalues_imag`` (n x 22,
    NaN-padded, sorted by descending real part)."""
    nan = float("nan")
    main = [p.stability for p in points]
    closed = [p.stability_closed for p in points]
    width = max([N_EIGENVALUES, *(st.eigenvalues.size for st in main if st is not None)])
    ev = np.full((len(points), width), nan, complex)
    for i, st in enumerate(main):
        if st is not None and st.eigenvalues.size:
            ev[i, :st.eigenvalues.size] = st.eigenvalues

    def col(sts: list[Any], attr: str) -> np.ndarray:
        return np.array([nan if st is None else float(getattr(st, attr)) for st in sts])

    def word(sts: list[Any]) -> list[str]:
        return ["not computed" if st is None else st.status for st in sts]

    return {
        "stability": word(main),
        "stability_loop": ["" if st is None else st.loop for st in main],
        "stability_reason": ["" if st is None else st.reason for st in main],
        "max_real_eigenvalue": col(main, "max_real"),
        "rack_stiffness": col(main, "rack_stiffness"),
        "yaw_margin": col(main, "yaw_margin"),
        "stability_closed": word(closed),
        "max_real_eigenvalue_closed": col(closed, "max_real"),
        "yaw_margin_closed": col(closed, "yaw_margin"),
        "eigenvalues_real": ev.real.copy(),
        "eigenvalues_imag": ev.imag.copy(),
    }


YMD_VALUES = ("yaw_moment", "lateral_force", "ay", "ax", "road_wheel_angle", "speed",
              "yaw_rate", "sideslip", "dT_front", "dT_rear")
"""The value columns of a case's ``ymd`` table (SI units; NaN where a point did not converge
or the structure has no such value, e.g. ``dT_rear`` without rear motors)."""


def ymd_table(diagrams: list[Any], state_names: list[str], input_names: list[str]
              ) -> dict[str, Any]:
    """Column arrays of every point of a case's yaw-moment diagrams
    (:class:`sbtv.problem.ymd.YawMomentDiagram`): ``diagram`` (its kind), ``point``
    (:data:`sbtv.problem.ymd.POINT_KINDS`), ``i_beta`` / ``i_steer`` (grid indices, -1 off
    the grid), the imposed or found ``beta`` (rad) and ``steer`` (rad or N m, as
    ``steer_input`` says), the solver's record and :data:`YMD_VALUES`; a point that did not
    converge keeps its status and message, and its values read NaN (a gap)."""
    rows: list[tuple[Any, Any, int, int]] = []
    for d in diagrams:
        ns = len(d.steers)
        rows += [(d, p, k // ns, k % ns) for k, p in enumerate(d.grid)]
        rows += [(d, p, -1, -1) for p in d.points[len(d.grid):]]
    nan = float("nan")

    def val(p: Any, k: str) -> float:
        return float(p.values.get(k, nan)) if p.success else nan

    n = len(rows)
    return {
        "diagram": [d.kind for d, _, _, _ in rows],
        "steer_input": [d.steer_input for d, _, _, _ in rows],
        "point": [p.kind for _, p, _, _ in rows],
        "i_beta": np.array([i for _, _, i, _ in rows], np.int64),
        "i_steer": np.array([j for _, _, _, j in rows], np.int64),
        "beta": np.array([p.beta for _, p, _, _ in rows], float),
        "steer": np.array([p.steer for _, p, _, _ in rows], float),
        "success": np.array([p.success for _, p, _, _ in rows], bool),
        "status": [p.status for _, p, _, _ in rows],
        "message": [p.message for _, p, _, _ in rows],
        "solver": [p.solver for _, p, _, _ in rows],
        "iterations": np.array([p.iterations for _, p, _, _ in rows], np.int64),
        "solve_time": np.array([p.solve_time for _, p, _, _ in rows], float),
        "kkt_max": np.array([p.kkt_max for _, p, _, _ in rows], float),
        **{k: np.array([val(p, k) for _, p, _, _ in rows], float) for k in YMD_VALUES},
        "state": np.array([[p.state.get(k, nan) for k in state_names] for _, p, _, _ in rows],
                          float).reshape(n, len(state_names)),
        "inputs": np.array([[p.inputs.get(k, nan) for k in input_names]
                            for _, p, _, _ in rows], float).reshape(n, len(input_names)),
    }


def ymd_meta(d: Any) -> dict[str, Any]:
    """A diagram's scalars as case attributes ``ymd_<kind>_<key>``: the limit a_y (m/s^2),
    the derivatives at straight running and at the limit, Milliken's derivatives, the
    normaliser m g l (N m), the failed grid points and the wall time (s)."""
    pre = f"ymd_{d.kind}_"
    out: dict[str, Any] = {pre + "limit_ay": float(d.limit_ay),
                           pre + "normaliser": float(d.normaliser),
                           pre + "n_grid": len(d.grid), pre + "n_failed": int(d.n_failed),
                           pre + "wall_time": float(d.wall_time),
                           pre + "speed": float(d.speed), pre + "radius": float(d.radius),
                           pre + "reasons": "; ".join(d.reasons)}
    out.update({pre + k: float(v) for k, v in d.derivatives.items()})
    out.update({pre + k: float(v) for k, v in d.linear.items()})
    return out


FAULT_ENV = "SBTV_FAULT_KILL_CASE"
"""Fault injection for the executor tests: a worker computing the case with this id exits
at once, as a crashed or OOM-killed process would."""


def installed_vehicle(veh: Any, mode: Any, installed: str) -> Any:
    """``veh`` with its motors sized for architecture ``mode`` (a name or an Architecture)
    as ``installed`` says (:data:`sbtv.model.architecture.INSTALLED`; ``equal``:
    :func:`sbtv.model.architecture.equal_installed`)."""
    from sbtv.model.architecture import equal_installed, resolve

    if installed != "equal":
        return veh
    overrides = equal_installed(veh, resolve(mode, veh))
    return veh.with_overrides(overrides) if overrides else veh


BRACKET_KEYS = ("performance_index", "performance_index_acc", "ay_max")
"""The ratings a friction bracket re-computes, stored as ``<key>_friction_<edge>``."""


def friction_bracket(veh: Any, arch: Any, inputs: dict[str, Any], st: Any) -> dict[str, float]:
    """The case's ratings with the rack friction ``opposing`` and ``assisting``
    (:data:`sbtv.conventions.RACK_FRICTION`): the bracket about the nominal that the static
    friction band could move them by, whichever way the rack last moved. Like a partial
    case's ratings, an edge whose envelope has points that did not converge covers the
    converged ones; ``failed_points_friction_<edge>`` counts the others, and the report
    shows the count beside the edge (the points of the bracket envelopes are not stored).
    An edge with no rating at all (too few converged points) is NaN."""
    import dataclasses

    import sbtv

    out = {}
    for edge in ("opposing", "assisting"):
        s = dataclasses.replace(st, rack_friction=edge, stability=False, require="none"
                                if st.require == "stable" else st.require)
        env = sbtv.envelope(veh, mode=arch, speed_kph=inputs["speed_kph"], mu=inputs["mu"],
                            slip_limits=inputs["slip_limits"], settings=s)
        for key, value in zip(BRACKET_KEYS, (env.pi, env.pi_acc, env.ay_max), strict=True):
            out[f"{key}_friction_{edge}"] = float(value)
        out[f"failed_points_friction_{edge}"] = float(len(env.failed))
    return out


def run_case(inputs: dict[str, Any]) -> CaseResult:
    """Compute one case (see module docstring)."""
    from sbtv.study.schema import case_id

    t0 = time.perf_counter()
    cid = case_id(inputs)
    if os.environ.get(FAULT_ENV) == cid:
        os._exit(137)
    try:
        return _run(inputs, cid, t0)
    except Exception:  # recorded, never raised: the rest of the study goes on
        return CaseResult.failure(cid, traceback.format_exc(), time.perf_counter() - t0)


def _run(inputs: dict[str, Any], cid: str, t0: float) -> CaseResult:
    import sbtv
    from sbtv.api import get_problem, resolve_vehicle
    from sbtv.problem.steering import FIT_FRACTION
    from sbtv.study.schema import case_architecture, envelope_settings

    if "vehicle_digest" in inputs:  # the vehicle is the one the study was expanded with
        from sbtv.errors import ConfigError
        from sbtv.model.params import vehicle_digest

        if vehicle_digest(resolve_vehicle(inputs["vehicle"])) != inputs["vehicle_digest"]:
            raise ConfigError(str(inputs["vehicle"]), "<vehicle>", "the vehicle the study "
                              "was expanded with (its values changed since: the file was "
                              "edited, or another copy is read here)")
    veh = resolve_vehicle(inputs["vehicle"], inputs["overrides"])
    arch = case_architecture(inputs)
    veh = installed_vehicle(veh, arch, inputs.get("installed", "as_built"))
    bracket = bool(inputs["envelope"].get("friction_bracket", False))
    st = envelope_settings(inputs["envelope"], solver=inputs["solver"],
                           accelerating_only=inputs["accelerating_only"])
    env = sbtv.envelope(veh, mode=arch, speed_kph=inputs["speed_kph"],
                        mu=inputs["mu"], slip_limits=inputs["slip_limits"], settings=st)
    prob = get_problem(veh, settings=st, architecture=arch)
    model = prob.model
    names, units = model.output_names, model.output_units
    cols = (names, model.state_names, model.input_names)
    status = "ok"
    columns = {"state": model.state_names, "state_units": model.state_units,
               "inputs": model.input_names, "inputs_units": model.input_units,
               "outputs": names, "outputs_units": units}
    steering = gradients = None
    fit: dict[str, Any] = {}
    sc = {"performance_index": env.pi, "performance_index_acc": env.pi_acc,
          "ay_max": env.ay_max, "ay_at_ax0": env.ay_at_ax0, "ax_min": env.ax_min,
          "ax_max": env.ax_max, "steering_index": float("nan"),
          "steering_index_linear": float("nan"), "critical_speed": float("nan")}
    meta = {"n_points": len(env.points), "n_failed": len(env.failed),
            "envelope_complete": env.complete, "wheelbase": float(veh.wheelbase),
            # drag as a deceleration at the case speed, F_D / m (exports remove or add it)
            "drag_deceleration": float(0.5 * veh.aero.air_density * veh.aero.frontal_area
                                       * veh.aero.drag_coefficient * env.speed**2
                                       / veh.chassis.total_mass),
            "gravity": float(veh.gravity),
            "architecture_text": env.architecture.describe() if env.architecture else "",
            # the multi-start where neighbours disagreed (issue #25, 8)
            "multistart_checked": int(env.multistart.get("checked", 0)),
            "multistart_improved": int(env.multistart.get("improved", 0)),
            "multistart_largest_gain": float(env.multistart.get("largest_gain", 0.0))}
    reasons = []
    main = "performance_index_acc" if inputs["accelerating_only"] else "performance_index"
    why = env.pi_reason(accelerating=inputs["accelerating_only"])
    if why:  # the case's rating could not be computed: a failed case, never a number
        status = "failed"
        reasons.append(f"{main} not computed: {why}")
    elif not env.complete:
        status = "partial"
        reasons.append(f"{len(env.failed)} of {len(env.points)} envelope points did not "
                       "converge; the ratings cover the converged ones")
    if bracket:
        sc.update(friction_bracket(veh, arch, inputs, st))
    if inputs["steering"] and not inputs["accelerating_only"]:
        ch = sbtv.steering_characteristic(veh, mode=arch, speed_kph=inputs["speed_kph"],
                                          mu=inputs["mu"], slip_limits=inputs["slip_limits"],
                                          solver=inputs["solver"],
                                          n_points=inputs["steering_points"],
                                          envelope_result=env)
        tab = points_table(ch.points, *cols)
        tab["slip_angle_difference"] = np.array(
            [ch.slip_angle_difference(p) for p in ch.points], float)
        tab["rack"] = tab["state"][:, STATE_NAMES.index("rack")]
        steering = tab
        fit = {"fit_ay_min": ch.fit_range[0], "fit_ay_max": ch.fit_range[1],
                               "fit_points": ch.fit_points, "fit_intercept": ch.fit_intercept,
                               "steering_complete": ch.complete,
                               "steering_word": ch.word, "steering_reason": ch.reason}
        # the critical speed from the model's own eigenvalues, beside SI's (issue #25, 5)
        from sbtv.problem.critical import eigen_critical_speeds
        from sbtv.problem.envelope import EnvelopeComputer

        meta.update(eigen_critical_speeds(EnvelopeComputer(
            prob, veh, arch, env.speed, inputs["mu"], inputs["slip_limits"], st)))
        sc["steering_index"] = ch.steering_index
        sc["steering_index_linear"] = ch.steering_index_linear
        sc["critical_speed"] = ch.critical_speed
        if ch.word == "not determined":  # recorded, counted, never "ok"
            if status == "ok":
                status = "warning"
            reasons.append(f"steering index not determined: {ch.reason}")
    ymd = None
    if inputs.get("ymd"):
        from sbtv.problem.ymd import YMDComputer
        from sbtv.study.schema import ymd_settings

        plain = get_problem(veh, architecture=arch)
        diagrams = []
        for kind in inputs["ymd"]["kinds"]:
            ys = ymd_settings(inputs["ymd"], plain.architecture(arch), kind, inputs["solver"])
            d = YMDComputer(plain, veh, arch, env.speed, inputs["mu"], ys).run()
            diagrams.append(d)
            meta.update(ymd_meta(d))
            if d.reasons:  # the limit or straight running not computed: recorded, counted
                if status == "ok":
                    status = "warning"
                reasons.append(f"yaw-moment diagram ({kind}): " + "; ".join(d.reasons))
        ymd = ymd_table(diagrams, model.state_names, model.input_names)
    if inputs.get("gradients"):
        from sbtv.problem.sensitivity import envelope_gradients, steering_index_gradient

        names_g = list(inputs["gradients"])
        grads = envelope_gradients(prob, env, names_g)
        gradients = {"parameter": names_g, **{
            m: np.array([grads[p][m] for p in names_g], float)
            for m in ("pi", "pi_acc", "ay_max")}}
        si = np.full(len(names_g), np.nan)
        end = next((p for p in env.points if p.kind == "ay_at_ax0" and p.success), None)
        if steering is not None and end is not None and np.isfinite(sc["steering_index"]):
            g_si = steering_index_gradient(prob, env, ch.points, names_g, FIT_FRACTION)
            si = np.array([g_si[p] for p in names_g], float)
        gradients["si"] = si
    return CaseResult(case_id=cid, status=status, error="; ".join(reasons),
                      wall_time=time.perf_counter() - t0,
                      scalars={k: float(v) for k, v in sc.items()}, meta=meta,
                      columns=columns, envelope=points_table(env.points, *cols),
                      steering=steering, gradients=gradients, ymd=ymd, steering_fit=fit)
