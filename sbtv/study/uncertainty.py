"""Ratings with their uncertainty: distributions of the estimated vehicle values, the
samples a study computes for them, and the analyses of what came back (issue #27;
docs/uncertainty.md).

Distributions (a vehicle file's ``uncertainty = {...}`` next to a value, or a study's
``[[uncertainty]] parameters``): ``uniform`` on [low, high]; ``normal`` with mean (default:
the value) and sd, truncated to [low, high] (required: every parameter has a physical range);
``triangular`` on [low, high] with its mode (default: the value). Samples are drawn in the
unit cube and mapped through each law's inverse distribution function, so the variance-based
indices are the parameters' (independent inputs: a monotone map per coordinate keeps them).

Methods, cheapest first:

* ``first-order``: the delta method from the exact gradients g of one envelope per case:
  mean f(theta0) + g . (E theta - theta0), variance sum_i g_i^2 Var theta_i;
* ``dgsm``: derivative-based global sensitivity measures nu_i = E[(df/dtheta_i)^2] from exact
  gradients at N scrambled Sobol' points, with the bound of the total Sobol index
  S_Ti <= C_i nu_i / D (Sobol' & Kucherenko, 2009; Lamboni et al., 2013): C_i the law's
  Poincare constant, (b - a)^2 / pi^2 for a uniform or triangular law on [a, b] (Payne-
  Weinberger: a log-concave density on an interval), min(sd^2, (b - a)^2 / pi^2) for a
  bounded normal; D the variance of f over the same samples;
* ``sobol``: first- and total-order indices by Saltelli's scheme (SALib's sample and analyze,
  with its bootstrap confidence intervals), N (D + 2) cases;
* ``morris``: elementary-effects screening (SALib), mu* and sigma in units of the parameter's
  probability (the unit cube), N (D + 1) cases;
* ``monte-carlo``: N independent samples: each rating's distribution (mean, sd, 5/50/95 %) and,
  with the same samples for every mode (common random numbers), each comparison's: P(A > B)
  with its verdict.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sbtv.model.distributions import DISTRIBUTIONS as DISTRIBUTIONS
from sbtv.model.distributions import Distribution as Distribution
from sbtv.model.distributions import distribution as distribution

METHODS = ("first-order", "dgsm", "sobol", "morris", "monte-carlo")
"""The declared methods of an ``[[uncertainty]]`` analysis."""
DEFAULT_SAMPLES = {"first-order": 0, "dgsm": 32, "sobol": 64, "morris": 10,
                   "monte-carlo": 200}
"""Samples N per method (dgsm, sobol: a power of 2 for the Sobol' sequence; morris:
trajectories)."""
ROBUST = 0.95
"""A comparison holds when it does in at least this share of the samples (and is reversed
below 1 - ROBUST); in between it is undecided."""


# --------------------------------------------------------------------------- sampling
def unit_problem(names: Sequence[str]) -> dict[str, Any]:
    """SALib's problem on the unit cube (the laws are applied by :func:`to_values`)."""
    return {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}


def unit_samples(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """Points in the unit cube for ``method`` (rows: samples, columns: parameters)."""
    names = [f"x{k}" for k in range(d)]
    if method == "sobol":
        from SALib.sample import sobol as sobol_sample

        return np.asarray(sobol_sample.sample(unit_problem(names), n,
                                              calc_second_order=False, seed=seed), float)
    if method == "morris":
        from SALib.sample import morris as morris_sample

        return np.asarray(morris_sample.sample(unit_problem(names), n, num_levels=4,
                                               seed=seed), float)
    if method == "dgsm":
        from scipy.stats import qmc

        return np.asarray(qmc.Sobol(d, scramble=True, seed=seed).random(n), float)
    if method == "monte-carlo":
        return np.random.default_rng(seed).random((n, d))
    raise ValueError(f"no samples for method {method!r}")


def to_values(u: np.ndarray, dists: Sequence[Distribution]) -> np.ndarray:
    """Unit-cube points -> parameter values (each column through its law's inverse)."""
    # keep the probabilities off 0 and 1, where a normal's inverse is its bound exactly
    u = np.clip(u, 1e-12, 1 - 1e-12)
    return np.column_stack([d.ppf(u[:, k]) for k, d in enumerate(dists)])


# --------------------------------------------------------------------------- analyses
def first_order(f0: float, grad: np.ndarray, theta0: np.ndarray,
                dists: Sequence[Distribution]) -> dict[str, float]:
    """The delta method: mean and standard deviation of f to first order."""
    mean = f0 + float(np.dot(grad, [d.expectation() for d in dists] - theta0))
    var = float(np.sum(grad**2 * np.array([d.variance() for d in dists])))
    return {"mean": mean, "sd": math.sqrt(var)}


def dgsm(grads: np.ndarray, values: np.ndarray, dists: Sequence[Distribution]
         ) -> dict[str, np.ndarray]:
    """nu_i = E[(df/dtheta_i)^2] over the samples, and the total-index bound
    C_i nu_i / D (module docstring); NaN rows of failed samples are left out."""
    ok = np.all(np.isfinite(grads), axis=1) & np.isfinite(values)
    g, y = grads[ok], values[ok]
    nu = np.mean(g**2, axis=0) if len(g) else np.full(grads.shape[1], np.nan)
    var = float(np.var(y, ddof=1)) if len(y) > 1 else np.nan
    c = np.array([d.poincare() for d in dists])
    return {"nu": nu, "bound": c * nu / var if var > 0 else np.full_like(nu, np.nan),
            "n": np.full(len(nu), int(ok.sum()))}


def sobol(u: np.ndarray, values: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """First- and total-order Sobol indices with 95 % bootstrap intervals (SALib)."""
    from SALib.analyze import sobol as sobol_analyze

    d = u.shape[1]
    res = sobol_analyze.analyze(unit_problem([f"x{k}" for k in range(d)]),
                                np.asarray(values, float), calc_second_order=False,
                                num_resamples=200, conf_level=0.95, seed=seed)
    return {k: np.asarray(res[k], float) for k in ("S1", "S1_conf", "ST", "ST_conf")}


def morris(u: np.ndarray, values: np.ndarray, seed: int) -> dict[str, np.ndarray]:
    """Morris screening: mu*, sigma and mu*'s 95 % interval (SALib), in units of the
    parameters' probability."""
    from SALib.analyze import morris as morris_analyze

    d = u.shape[1]
    res = morris_analyze.analyze(unit_problem([f"x{k}" for k in range(d)]), u,
                                 np.asarray(values, float), num_resamples=200,
                                 conf_level=0.95, num_levels=4, seed=seed)
    return {k: np.asarray(res[k], float) for k in ("mu_star", "mu_star_conf", "sigma")}


def summary(values: np.ndarray) -> dict[str, float]:
    """A rating's sample distribution: mean, sd, 5/50/95 %, the samples used."""
    y = np.asarray(values, float)
    y = y[np.isfinite(y)]
    if not len(y):
        return {"mean": math.nan, "sd": math.nan, "p5": math.nan, "p50": math.nan,
                "p95": math.nan, "n": 0}
    p5, p50, p95 = np.percentile(y, [5, 50, 95])
    return {"mean": float(y.mean()), "sd": float(y.std(ddof=1)) if len(y) > 1 else math.nan,
            "p5": float(p5), "p50": float(p50), "p95": float(p95), "n": int(len(y))}


def comparison(a: np.ndarray, b: np.ndarray, names: tuple[str, str], metric: str
               ) -> dict[str, Any]:
    """P(A > B) over the samples both computed, and the one-line verdict."""
    ok = np.isfinite(a) & np.isfinite(b)
    n = int(ok.sum())
    if n == 0:
        return {"a": names[0], "b": names[1], "metric": metric, "p_greater": math.nan,
                "n": 0, "verdict": f"{metric}: no sample computed both"}
    p = float(np.mean(a[ok] > b[ok]))
    return {"a": names[0], "b": names[1], "metric": metric, "p_greater": p, "n": n,
            "verdict": _verdict(p, *names, metric, lambda q: f"in {100 * q:.0f} % of {n} "
                                "samples")}


def _verdict(p: float, a: str, b: str, metric: str, evidence: Any) -> str:
    """The verdict of ``p`` = P(A > B): robust at :data:`ROBUST` either way, otherwise
    undecided; ``evidence(q)`` says how the share q was found."""
    if not np.isfinite(p):
        return f"{metric}: not determined"
    if p >= ROBUST:
        return f"{a} above {b} in {metric} {evidence(p)}"
    if p <= 1 - ROBUST:
        return f"{a} below {b} in {metric} {evidence(1 - p)}"
    lead = a if p >= 0.5 else b
    return f"{lead} ahead in {metric} {evidence(max(p, 1 - p))}: undecided"


# --------------------------------------------------------------------------- a study's tables
METRIC_ATTR = {"pi": "performance_index", "pi_acc": "performance_index_acc",
               "si": "steering_index", "ay_max": "ay_max"}
"""Each metric's case attribute in a results file."""


def _value(res: Any, cid: str | None, metric: str) -> float:
    c = res.cases.get(cid) if cid else None
    return float(c.attrs.get(METRIC_ATTR[metric], math.nan)) if c else math.nan


def _gradient(res: Any, cid: str | None, metric: str, params: Sequence[str]) -> np.ndarray:
    c = res.cases.get(cid) if cid else None
    if c is None or not c.gradients:
        return np.full(len(params), math.nan)
    names = list(c.gradients["parameter"])
    col = c.gradients.get(metric)
    if col is None:
        return np.full(len(params), math.nan)
    return np.array([float(col[names.index(p)]) if p in names else math.nan
                     for p in params])


def study_tables(plan: Mapping[str, Any], res: Any) -> dict[str, list[dict[str, Any]]]:
    """The tables of one analysis of a study (``plan``: its entry of
    ``Study.uncertainty_cases``) from the computed cases in ``res`` (a results file read
    back): ``ratings`` (each rating's mean, sd and 5/50/95 %), ``indices`` (per parameter),
    ``comparisons`` (every pair of modes at each operating point, P(A > B) and the
    verdict). A sample that failed is left out and counted (``n``)."""
    from scipy.stats import norm

    method, params = plan["method"], list(plan["parameters"])
    laws = [Distribution(**d) for d in plan["laws"]]
    seed = int(plan["seed"])
    ratings, indices, comparisons = [], [], []
    by_op: dict[tuple[Any, ...], dict[tuple[str, str], Any]] = {}
    for e in plan["entries"]:
        op = {"speed_kph": e["speed_kph"], "mu": e["mu"], "slip_limits": e["slip_limits"]}
        key = tuple(op.values())
        theta0 = np.array(e["theta0"], float)
        for metric in plan["metrics"]:
            row0 = {"mode": e["mode"], **op, "metric": metric, "method": method}
            if method == "first-order":
                f0 = _value(res, e["base"], metric)
                g = _gradient(res, e["base"], metric, params)
                fo = first_order(f0, g, theta0, laws)
                ratings.append({**row0, "value": f0, **fo, "p5": math.nan, "p50": math.nan,
                                "p95": math.nan, "n": 1})
                var = np.array([d.variance() for d in laws])
                share = g**2 * var / fo["sd"]**2 if fo["sd"] > 0 else np.full_like(g, np.nan)
                for p, gi, si in zip(params, g, share, strict=True):
                    indices.append({**row0, "parameter": p, "index": "variance_share",
                                    "value": float(si), "conf": math.nan, "gradient": float(gi)})
                by_op.setdefault(key, {})[(e["mode"], metric)] = (f0, fo, g)
                continue
            y = np.array([_value(res, c, metric) for c in e["cases"]])
            ratings.append({**row0, "value": math.nan, **summary(y)})
            by_op.setdefault(key, {})[(e["mode"], metric)] = y
            u = np.array(e["u"], float)
            ok = np.isfinite(y)
            if method == "dgsm":
                grads = np.array([_gradient(res, c, metric, params) for c in e["cases"]])
                res_d = dgsm(grads, y, laws)
                for k, p in enumerate(params):
                    for idx in ("nu", "bound"):
                        indices.append({**row0, "parameter": p,
                                        "index": "bound_ST" if idx == "bound" else idx,
                                        "value": float(res_d[idx][k]), "conf": math.nan,
                                        "gradient": math.nan})
            elif method in ("sobol", "morris"):
                if not ok.all():  # the designs need every sample: no indices, say why
                    for p in params:
                        indices.append({**row0, "parameter": p, "index": "not computed",
                                        "value": math.nan, "conf": math.nan,
                                        "gradient": float(np.sum(~ok))})
                    continue
                if method == "sobol":
                    r = sobol(u, y, seed)
                    pairs = (("S1", "S1_conf"), ("ST", "ST_conf"))
                else:
                    r = morris(u, y, seed)
                    pairs = (("mu_star", "mu_star_conf"), ("sigma", ""))
                for k, p in enumerate(params):
                    for idx, conf in pairs:
                        indices.append({**row0, "parameter": p, "index": idx,
                                        "value": float(r[idx][k]),
                                        "conf": float(r[conf][k]) if conf else math.nan,
                                        "gradient": math.nan})
    # comparisons between the modes at each operating point, metric by metric
    var = np.array([d.variance() for d in laws])
    for key, vals in by_op.items():
        op = dict(zip(("speed_kph", "mu", "slip_limits"), key, strict=True))
        modes = list(dict.fromkeys(m for m, _ in vals))
        for metric in plan["metrics"]:
            for i, a in enumerate(modes):
                for b in modes[i + 1:]:
                    va, vb = vals.get((a, metric)), vals.get((b, metric))
                    if va is None or vb is None:
                        continue
                    if method == "first-order":
                        (_, foa, ga), (_, fob, gb) = va, vb
                        sd = math.sqrt(float(np.sum((ga - gb)**2 * var)))
                        diff = foa["mean"] - fob["mean"]
                        p = (float(norm.cdf(diff / sd)) if sd > 0 else
                             float(diff > 0) if np.isfinite(diff) else math.nan)
                        row = {"a": a, "b": b, "metric": metric, "p_greater": p, "n": 1,
                               "verdict": _verdict(p, a, b, metric, lambda q: (
                                   f"with probability {100 * q:.0f} % (normal "
                                   "approximation)"))}
                    else:
                        row = comparison(np.asarray(va), np.asarray(vb), (a, b), metric)
                    comparisons.append({**op, "method": method, **row})
    return {"ratings": ratings, "indices": indices, "comparisons": comparisons}
