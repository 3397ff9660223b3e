"""Exact sensitivities of the ratings from the solved envelope (no extra solve).

Envelope theorem: at a KKT point of ``min f(x, p) s.t. g(x, p) in [lbg, ubg]`` with
multipliers lam (CasADi convention, L = f + lam^T g), the optimal value obeys
``d f*/dp = dL/dp = df/dp + lam^T dg/dp``, provided the bounds do not depend on p.
Each full-model envelope point maximises a_y (scaled: f = -a_y / 10), so

    d a_y*/dp (at fixed a_x) = -10 (df/dp + lam^T dg/dp).

PI = integral of a_y over a_x from a_x,min to a_x,max (eq. 4.1). Differentiating
under the integral sign, the moving end points contribute a_y(a_x,max) d a_x,max/dp
- a_y(a_x,min) d a_x,min/dp, which is zero because a_y = 0 there (straight line), so

    dPI/dp = integral of (d a_y/dp)(a_x) da_x,

evaluated with the same trapezoidal rule and points as PI itself; PI_acc likewise
over a_x >= 0, and d a_y,max/dp is the envelope theorem at the a_y,max point.

Scope: parameters that enter the NLP as parameters (every numeric vehicle
parameter, since they are the NLP's ``vehicle`` vector). Quantities that enter
only through variable bounds (rack friction and actuator force limits) and the
slip limits' scaling with mu are not covered.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from sbtv.errors import ProblemError
from sbtv.problem.envelope import Envelope, envelope_area
from sbtv.problem.qss import QSSProblem

OBJECTIVE_SCALE = 10.0
"""The full QSS problem maximises a_y / OBJECTIVE_SCALE (see sbtv.problem.qss)."""


def _dldp(prob: QSSProblem) -> ca.Function:
    nlp = prob.full.nlp
    key = "dL_dp"
    if key not in nlp._cache:
        lam = ca.SX.sym("lam", nlp.ng)
        lag = nlp.f + ca.dot(lam, nlp.g)
        nlp._cache[key] = ca.Function("dLdp", [nlp.x, nlp.p, lam],
                                      [ca.jacobian(lag, nlp.p)])
    return nlp._cache[key]


def parameter_indices(prob: QSSProblem, names: list[str]) -> list[int]:
    """Indices of vehicle parameters in the full problem's parameter vector."""
    s = prob.full.par_slices["vehicle"]
    labels = prob.model.param_names
    out = []
    for n in names:
        if n not in labels:
            raise ProblemError(f"'{n}' is not a numeric vehicle parameter of the NLP")
        out.append(s.start + labels.index(n))
    return out


def point_gradients(prob: QSSProblem, env: Envelope, names: list[str]) -> np.ndarray:
    """d a_y/dp of every point of ``env`` (rows) for the parameters ``names`` (columns).

    Straight-line points have a_y = 0 for every p (their row is zero); failed points are
    NaN (they take no part in PI either).
    """
    f = _dldp(prob)
    idx = parameter_indices(prob, names)
    rows = []
    for pt in env.points:
        if not pt.success:
            rows.append(np.full(len(names), np.nan))
        elif not pt.full_model:
            rows.append(np.zeros(len(names)))
        else:
            g = np.asarray(f(pt.x_scaled, pt.problem["p"], pt.lam_g), float).ravel()
            rows.append(-OBJECTIVE_SCALE * g[idx])
    return np.array(rows).reshape(len(env.points), len(names))


def envelope_gradients(prob: QSSProblem, env: Envelope, names: list[str]
                       ) -> dict[str, dict[str, float]]:
    """Exact dPI/dp, dPI_acc/dp and d a_y,max/dp for each parameter (see module docstring)."""
    grads = point_gradients(prob, env, names)
    ok = [k for k, p in enumerate(env.points) if p.success]
    ax = np.array([env.points[k].ax for k in ok])
    out: dict[str, dict[str, float]] = {}
    acc = ax >= -1e-9
    ay_max_k = next((k for k, p in enumerate(env.points) if p.kind == "ay_max"), None)
    for j, name in enumerate(names):
        d = grads[ok, j]
        out[name] = {
            "pi": float("nan") if env.settings.accelerating_only else envelope_area(ax, d),
            "pi_acc": envelope_area(np.maximum(ax[acc], 0.0), d[acc]),
            "ay_max": float(grads[ay_max_k, j]) if ay_max_k is not None else float("nan"),
        }
    return out


def gradient_check(prob: QSSProblem, env: Envelope, name: str, h: float) -> dict[str, Any]:
    """Exact d a_y/dp of each full point against a central difference re-solve of that
    same point (same bounds, warm-started), for diagnosing the integral check."""
    from sbtv.solvers import solve

    j = parameter_indices(prob, [name])[0]
    exact = point_gradients(prob, env, [name])[:, 0]
    fd = np.full(len(env.points), np.nan)
    for k, pt in enumerate(env.points):
        if not (pt.success and pt.full_model):
            continue
        vals = []
        for sign in (-1, 1):
            p = pt.problem["p"].copy()
            p[j] += sign * h
            r = solve(prob.full.nlp, pt.x_scaled, p, lam_g0=pt.lam_g, lam_x0=pt.lam_x,
                      bounds=pt.problem["bounds"])
            vals.append(-OBJECTIVE_SCALE * r.f if r.success else np.nan)
        fd[k] = (vals[1] - vals[0]) / (2 * h)
    return {"exact": exact, "finite_difference": fd}
