"""Parameter optimisation of PI or PI_acc over bounded vehicle parameters (thesis ch. 7-8).

Methods:

* gradient-based, with the exact gradient of :mod:`sbtv.problem.sensitivity` (no extra
  solves per gradient): ``slsqp`` and ``l-bfgs-b`` (scipy);
* derivative-free / stochastic, for comparison as the thesis discusses deterministic
  and stochastic methods: ``nelder-mead`` (bounded) and ``differential-evolution``
  (seeded, so a run is reproducible).

The parameters are optimised in box-normalised coordinates z = (p - lo)/(hi - lo) in
[0, 1]. Every evaluation (parameters, value, gradient, envelope summary) is recorded
through a callback, so the history can be stored and plotted; an interrupted run is
resumed by handing the recorded evaluations back in ``cache``: the (deterministic)
optimiser then replays them without solving and continues where it stopped.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbtv.api import envelope, get_problem, steering_characteristic
from sbtv.errors import ConfigError
from sbtv.model.kinematics import geometry_at_design
from sbtv.model.params import Vehicle
from sbtv.problem.envelope import Envelope
from sbtv.problem.qss import ProblemCache
from sbtv.problem.self_centring import (
    geometry_rack_stiffness,
    geometry_rack_stiffness_gradient,
)
from sbtv.problem.sensitivity import envelope_gradients, steering_index_gradient
from sbtv.problem.steering import FIT_FRACTION, SteeringCharacteristic
from sbtv.study.settings import envelope_settings

METHODS = ("slsqp", "l-bfgs-b", "nelder-mead", "differential-evolution")
GRADIENT_METHODS = ("slsqp", "l-bfgs-b")
OBJECTIVES = ("pi", "pi_acc")
CONSTRAINT_METRICS = ("si", "front_track", "rack_stiffness")
GEOMETRY_STEP = 1e-6
"""Central-difference step (SI units) of the purely kinematic front-track constraint."""
CACHE_DECIMALS = 12
"""Evaluations are cached by their normalised parameters rounded to this many decimals."""


@dataclass
class OptimisationSpec:
    """What to optimise."""

    name: str
    objective: str
    parameters: dict[str, tuple[float, float]]
    method: str = "slsqp"
    mode: str = "sbtv"
    speed_kph: float = 50.0
    mu: float = 1.0
    slip_limits: str = "drivable"
    accelerating_only: bool = True
    max_iterations: int = 30
    seed: int = 0
    envelope: dict[str, Any] = field(default_factory=dict)
    constraints: list[dict[str, Any]] = field(default_factory=list)
    """Constraints on other ratings: ``{"metric": "si", "equals": SI_des}`` (eq. 6.1; also
    ``min``/``max``), ``{"metric": "front_track", "max": 1.75}`` (m, measured on the
    design pose, spacers included) or ``{"metric": "rack_stiffness", "max": -5e4}`` (N/m:
    the geometry's self-centring, the aggregate of every envelope point's frozen rack
    stiffness, :mod:`sbtv.problem.self_centring`)."""
    architecture: dict[str, str] | None = None
    """The study's architecture table named ``mode`` (None: ``mode`` is a built-in)."""

    @property
    def computes(self) -> Any:
        """What the envelopes compute: the architecture, or the built-in mode name."""
        if self.architecture is None:
            return self.mode
        from sbtv.model.architecture import from_table

        return from_table(self.architecture, "<optimisation>", "architecture")

    def validate(self, src: str = "<optimisation>") -> None:
        """Raise ConfigError on an invalid spec."""
        for k, c in enumerate(self.constraints):
            key = f"constraints[{k}]"
            if c.get("metric") not in CONSTRAINT_METRICS:
                raise ConfigError(src, key + ".metric", f"one of {list(CONSTRAINT_METRICS)}",
                                  c.get("metric"))
            kinds = [b for b in ("equals", "min", "max") if b in c]
            if len(kinds) != 1 or set(c) - {"metric", "equals", "min", "max"}:
                raise ConfigError(src, key, "a metric and exactly one of equals/min/max", c)
            if self.method not in ("slsqp", "differential-evolution"):
                raise ConfigError(src, "method", "slsqp or differential-evolution when there "
                                  "are constraints", self.method)
            if c["metric"] == "si" and self.accelerating_only:
                raise ConfigError(src, key, "accelerating_only = false: SI needs the "
                                  "steering characteristic at a_x = 0")
            if c["metric"] == "rack_stiffness" and self.envelope.get("stability") is False:
                raise ConfigError(src, key, "[envelope] stability on: the rack stiffness "
                                  "is computed with every point's stability")
        if self.objective not in OBJECTIVES:
            raise ConfigError(src, "objective", f"one of {list(OBJECTIVES)}", self.objective)
        if self.method not in METHODS:
            raise ConfigError(src, "method", f"one of {list(METHODS)}", self.method)
        if self.objective == "pi" and self.accelerating_only:
            raise ConfigError(src, "accelerating_only", "false when the objective is 'pi'")
        for pname, (lo, hi) in self.parameters.items():
            if not lo < hi:
                raise ConfigError(src, f"parameters.{pname}", "bounds [lo, hi] with lo < hi",
                                  [lo, hi])


@dataclass
class Evaluation:
    """One objective evaluation."""

    index: int
    parameters: dict[str, float]
    value: float
    gradient: dict[str, float]
    success: bool
    n_points: int
    n_failed: int
    cached: bool = False
    si: float = float("nan")
    si_gradient: dict[str, float] = field(default_factory=dict)
    rack_stiffness: float = float("nan")
    """The geometry's aggregate rack stiffness (N/m), when a constraint asks for it."""
    rack_stiffness_gradient: dict[str, float] = field(default_factory=dict)
    wall_time: float = 0.0
    """Seconds this evaluation took (0 for a cached one)."""


@dataclass
class OptimisationResult:
    """Outcome of an optimisation."""

    spec: OptimisationSpec
    optimum: dict[str, float]
    value: float
    initial_value: float
    evaluations: list[Evaluation]
    message: str
    success: bool


EvaluateFn = Callable[[Mapping[str, float]], Envelope]
"""``evaluate(overrides) -> Envelope``: the envelope of the vehicle with these overrides."""
SteeringFn = Callable[[Mapping[str, float], Envelope], SteeringCharacteristic]
"""``steering(overrides, envelope) -> SteeringCharacteristic`` at the same point."""


def envelope_evaluator(spec: OptimisationSpec, vehicle: Vehicle,
                       problems: ProblemCache | None = None) -> EvaluateFn:
    """The default ``evaluate``: :func:`sbtv.api.envelope` at the spec's operating point (an
    ``[envelope] friction_bracket`` is a case's report, not the objective's)."""
    def evaluate(overrides: Mapping[str, float]) -> Envelope:
        st = envelope_settings(spec.envelope, accelerating_only=spec.accelerating_only)
        return envelope(vehicle, mode=spec.computes, speed_kph=spec.speed_kph, mu=spec.mu,
                        slip_limits=spec.slip_limits, settings=st, overrides=overrides,
                        problems=problems)

    return evaluate


def steering_evaluator(spec: OptimisationSpec, vehicle: Vehicle,
                       problems: ProblemCache | None = None) -> SteeringFn:
    """The default ``steering``: :func:`sbtv.api.steering_characteristic` reusing the
    envelope's a_y-at-a_x=0 point."""

    def steering(overrides: Mapping[str, float], env: Envelope) -> SteeringCharacteristic:
        return steering_characteristic(vehicle, mode=spec.computes, speed_kph=spec.speed_kph,
                                       mu=spec.mu, slip_limits=spec.slip_limits,
                                       overrides=overrides, envelope_result=env,
                                       problems=problems)

    return steering


def optimise(spec: OptimisationSpec, vehicle: Vehicle,
             on_evaluation: Callable[[Evaluation], None] | None = None,
             cache: dict[tuple[float, ...], Evaluation] | None = None,
             evaluate: EvaluateFn | None = None, steering: SteeringFn | None = None,
             problems: ProblemCache | None = None) -> OptimisationResult:
    """Maximise ``spec.objective`` over the box of ``spec.parameters``.

    Parameters
    ----------
    spec : OptimisationSpec
        Objective, parameters and their bounds, method, operating point.
    vehicle : Vehicle
        The baseline; ``spec.parameters`` are overrides of it.
    on_evaluation : callable, optional
        Called with every :class:`Evaluation` (the study records them).
    cache : dict, optional
        Recorded evaluations keyed by rounded normalised parameters (a resumed run
        replays them without solving).
    evaluate, steering : callable, optional
        The envelope (and steering characteristic) at given overrides; default
        :func:`envelope_evaluator` / :func:`steering_evaluator`.
    problems : ProblemCache, optional
        Compiled problems for the defaults and for the exact gradients.
    """
    import scipy.optimize as so

    spec.validate()
    evaluate = evaluate or envelope_evaluator(spec, vehicle, problems)
    steering = steering or steering_evaluator(spec, vehicle, problems)
    names = list(spec.parameters)
    lo = np.array([spec.parameters[n][0] for n in names])
    hi = np.array([spec.parameters[n][1] for n in names])
    span = hi - lo
    cache = dict(cache or {})
    evals: list[Evaluation] = []

    def evaluation(z: np.ndarray) -> Evaluation:
        z = np.clip(np.asarray(z, float), 0.0, 1.0)
        key = tuple(np.round(z, CACHE_DECIMALS))
        if key in cache:
            ev = dataclasses.replace(cache[key], index=len(evals), cached=True)
        else:
            p = lo + z * span
            ov = dict(zip(names, map(float, p), strict=True))
            t0 = time.perf_counter()
            env = evaluate(ov)
            value = getattr(env, spec.objective)
            grad = {n: float("nan") for n in names}
            if spec.method in GRADIENT_METHODS and np.isfinite(value):
                g = envelope_gradients(get_problem(vehicle, problems, env.settings,
                                                   spec.computes), env, names)
                grad = {n: g[n][spec.objective] for n in names}
            si, si_grad = float("nan"), {}
            if any(c["metric"] == "si" for c in spec.constraints):
                ch = steering(ov, env)
                si = ch.steering_index
                end = next((q for q in env.points if q.kind == "ay_at_ax0" and q.success),
                           None)
                if end is not None and np.isfinite(si):
                    prob = get_problem(vehicle, problems, env.settings, spec.computes)
                    si_grad = steering_index_gradient(prob, env, ch.points, names,
                                                      FIT_FRACTION)
            k, k_grad = float("nan"), {}
            if any(c["metric"] == "rack_stiffness" for c in spec.constraints):
                k = geometry_rack_stiffness(env)
                if np.isfinite(k):
                    k_grad = geometry_rack_stiffness_gradient(
                        get_problem(vehicle, problems, env.settings, spec.computes), env,
                        names)
            ev = Evaluation(len(evals), ov, float(value), grad, env.complete, len(env.points),
                            len(env.failed), si=si, si_gradient=si_grad, rack_stiffness=k,
                            rack_stiffness_gradient=k_grad,
                            wall_time=time.perf_counter() - t0)
            cache[key] = ev
        evals.append(ev)
        if on_evaluation is not None:
            on_evaluation(ev)
        return ev

    def fun(z: np.ndarray) -> float:
        return -evaluation(z).value

    def fun_grad(z: np.ndarray) -> tuple[float, np.ndarray]:
        ev = evaluation(z)
        g = np.array([ev.gradient[n] for n in names]) * span
        return -ev.value, -g

    def front_track(z: np.ndarray) -> float:
        p = lo + np.clip(z, 0.0, 1.0) * span
        v = vehicle.with_overrides(dict(zip(names, map(float, p), strict=True)))
        return 2 * geometry_at_design(v, "front")["half_track"]

    def constraint_value(c: dict[str, Any], z: np.ndarray) -> tuple[float, np.ndarray]:
        if c["metric"] == "si":
            ev = evaluation(z)
            grad = np.array([ev.si_gradient.get(n, np.nan) for n in names]) * span
            return ev.si, grad
        if c["metric"] == "rack_stiffness":
            ev = evaluation(z)
            grad = np.array([ev.rack_stiffness_gradient.get(n, np.nan) for n in names]) * span
            return ev.rack_stiffness, grad
        val = front_track(z)
        grad = np.array([(front_track(z + GEOMETRY_STEP * e) - front_track(z - GEOMETRY_STEP * e))
                         / (2 * GEOMETRY_STEP) for e in np.eye(len(names))])
        return val, grad

    scipy_cons = []
    for c in spec.constraints:
        kind = next(b for b in ("equals", "min", "max") if b in c)
        target = float(c[kind])
        sign = -1.0 if kind == "max" else 1.0   # scipy: fun >= 0 ('ineq') or == 0 ('eq')

        def cfun(z: np.ndarray, c: dict[str, Any] = c, t: float = target, s_: float = sign
                 ) -> float:
            return s_ * (constraint_value(c, z)[0] - t)

        def cjac(z: np.ndarray, c: dict[str, Any] = c, s_: float = sign) -> np.ndarray:
            return s_ * constraint_value(c, z)[1]

        scipy_cons.append({"type": "eq" if kind == "equals" else "ineq", "fun": cfun,
                           "jac": cjac})

    z0 = np.clip((np.array([float(vehicle.get(n)) for n in names]) - lo) / span, 0.0, 1.0)
    bounds = [(0.0, 1.0)] * len(names)
    if spec.method == "slsqp":
        res = so.minimize(fun_grad, z0, jac=True, method="SLSQP", bounds=bounds,
                          constraints=scipy_cons,
                          options={"maxiter": spec.max_iterations, "ftol": 1e-6})
    elif spec.method == "l-bfgs-b":
        res = so.minimize(fun_grad, z0, jac=True, method="L-BFGS-B", bounds=bounds,
                          options={"maxiter": spec.max_iterations})
    elif spec.method == "nelder-mead":
        res = so.minimize(fun, z0, method="Nelder-Mead", bounds=bounds,
                          options={"maxiter": spec.max_iterations * len(names),
                                   "xatol": 1e-3, "fatol": 1e-4})
    else:
        nlc = [so.NonlinearConstraint(
            lambda z, f=c["fun"]: f(z), 0.0, 0.0 if c["type"] == "eq" else np.inf)
            for c in scipy_cons]
        res = so.differential_evolution(fun, bounds, seed=spec.seed,
                                        maxiter=spec.max_iterations, popsize=5, polish=False,
                                        tol=1e-4, x0=z0, updating="immediate",
                                        constraints=nlc or ())
    feasible = [e for e in evals if np.isfinite(e.value) and _satisfies(spec, e, front_track,
                                                                         lo, span, names)]
    best = max(feasible, key=lambda e: e.value, default=None)
    if best is None:
        return OptimisationResult(spec, {}, float("nan"), float("nan"), evals,
                                  f"no evaluation succeeded ({res.message})", False)
    return OptimisationResult(spec, best.parameters, best.value, evals[0].value, evals,
                              str(res.message), bool(res.success))


CONSTRAINT_TOL = {"si": 1e-6, "front_track": 1e-6, "rack_stiffness": 10.0}
"""Absolute violation (rad/(m/s^2), m, N/m) up to which an evaluation counts as feasible."""


def _satisfies(spec: OptimisationSpec, ev: Evaluation, front_track: Any, lo: np.ndarray,
               span: np.ndarray, names: list[str]) -> bool:
    """Whether an evaluation meets every constraint (the optimum is the best feasible one)."""
    for c in spec.constraints:
        if c["metric"] == "si":
            val = ev.si
        elif c["metric"] == "rack_stiffness":
            val = ev.rack_stiffness
        else:
            z = (np.array([ev.parameters[n] for n in names]) - lo) / span
            val = front_track(z)
        tol = CONSTRAINT_TOL[c["metric"]]
        if not np.isfinite(val):
            return False
        if "equals" in c and abs(val - c["equals"]) > tol * 10:
            return False
        if "min" in c and val < c["min"] - tol:
            return False
        if "max" in c and val > c["max"] + tol:
            return False
    return True
