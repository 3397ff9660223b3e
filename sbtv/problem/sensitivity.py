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

STATE_RACK = 7
"""Index of the rack position in the QSS state (sbtv.model.vehicle.STATE_NAMES)."""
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


# ------------------------------------------------------------------ solution sensitivities
ACTIVE_TOL = 1e-7
"""Scaled distance to a bound below which a constraint or variable bound counts as active
in the implicit-function system."""


def _ift_functions(prob: QSSProblem, names: list[str]) -> ca.Function:
    """(x, p, lam_g, lam_x) -> H, d(grad L)/dq, J, dg/dq, d out/dx, d out/dq with
    q = the requested vehicle parameters and out = (a_y, alpha_f - alpha_r)."""
    nlp = prob.full.nlp
    key = ("ift", tuple(names))
    if key in nlp._cache:
        return nlp._cache[key]
    idx = parameter_indices(prob, names)
    q = ca.vertcat(*[nlp.p[i] for i in idx])
    lam = ca.SX.sym("lam", nlp.ng)
    lag = nlp.f + ca.dot(lam, nlp.g)
    grad_l = ca.gradient(lag, nlp.x)
    full = prob.full
    phys = nlp.x * ca.DM(full.x_scale)
    state = phys[full.var_slices["state"]]
    inputs = phys[full.var_slices["inputs"]]
    pv = nlp.p[full.par_slices["vehicle"]]
    op = ca.vertcat(nlp.p[full.par_slices["speed"]], nlp.p[full.par_slices["mu"]])
    _, o = prob.model.function(state, inputs, op, pv)
    on = prob.model.output_names
    da = 0.5 * (o[on.index("slip_angle1")] + o[on.index("slip_angle2")]) - 0.5 * (
        o[on.index("slip_angle3")] + o[on.index("slip_angle4")])
    out = ca.vertcat(o[on.index("ay")], da, state[STATE_RACK])
    fn = ca.Function("ift", [nlp.x, nlp.p, lam],
                     [ca.hessian(lag, nlp.x)[0], ca.jacobian(grad_l, q),
                      ca.jacobian(nlp.g, nlp.x), ca.jacobian(nlp.g, q),
                      ca.jacobian(out, nlp.x), ca.jacobian(out, q)])
    nlp._cache[key] = fn
    return fn


def solution_sensitivity(prob: QSSProblem, pt: Any, names: list[str],
                         rack_rate: np.ndarray | None = None) -> np.ndarray:
    """d(a_y, alpha_f - alpha_r, rack)/dq of one solved full-model point (3 x len(names)).

    Implicit-function theorem on the KKT system with the active set held fixed:
    ``[H J_A^T E_B^T; J_A 0 0; E_B 0 0] [dx; dlam_A; dlam_B] = -[L_xq; g_A,q; 0]``,
    where A are the equality rows and the active inequality rows, and B the variables at
    a bound (fixed ones included). ``rack_rate`` (d rack/dq) replaces the zero on the
    rack's row when the rack is imposed and its imposed value itself moves with q.
    Solved in the least-squares sense, which also covers a degenerate active set.
    """
    fn = _ift_functions(prob, names)
    p = pt.problem["p"]
    b = pt.problem["bounds"]
    h, lxq, jac, gq, ox, oq = (np.asarray(v, float) for v in fn(pt.x_scaled, p, pt.lam_g))
    g = np.asarray(prob.full._eval(pt.x_scaled, p), float).ravel()
    x = pt.x_scaled
    act_g = (b["lbg"] == b["ubg"]) | (np.abs(g - b["lbg"]) <= ACTIVE_TOL) | (
        np.abs(g - b["ubg"]) <= ACTIVE_TOL)
    act_x = (b["lbx"] == b["ubx"]) | (np.abs(x - b["lbx"]) <= ACTIVE_TOL) | (
        np.abs(x - b["ubx"]) <= ACTIVE_TOL)
    nx, na, nb = x.size, int(act_g.sum()), int(act_x.sum())
    e_b = np.eye(nx)[act_x]
    kkt = np.zeros((nx + na + nb, nx + na + nb))
    kkt[:nx, :nx] = h
    kkt[:nx, nx:nx + na] = jac[act_g].T
    kkt[:nx, nx + na:] = e_b.T
    kkt[nx:nx + na, :nx] = jac[act_g]
    kkt[nx + na:, :nx] = e_b
    fixed_rhs = np.zeros((nb, len(names)))
    if rack_rate is not None:
        k = prob.full.var_slices["state"].start + STATE_RACK
        if act_x[k]:
            row = int(np.flatnonzero(np.flatnonzero(act_x) == k)[0])
            fixed_rhs[row] = -np.asarray(rack_rate) / prob.full.x_scale[k]
    rhs = -np.vstack([lxq, gq[act_g], fixed_rhs])
    sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
    dx = sol[:nx]
    return ox @ dx + oq


def steering_index_gradient(prob: QSSProblem, points: list[Any], names: list[str],
                            fit_fraction: float, end_point: Any) -> dict[str, float]:
    """Exact dSI/dq (eq. 4.5) through the solution sensitivities of the fit points.

    The imposed rack positions are u_k = (k/n) u_max with u_max the rack of the
    a_y-at-a_x=0 point ``end_point``, so they move with q too: d u_k/dq = (u_k/u_max)
    d u_max/dq enters each point's system. The set of fit points (a_y <= fit_fraction
    a_y,max) is held fixed: SI jumps when a point crosses that threshold, and there
    it has no derivative.
    """
    from sbtv.problem.steering import SteeringCharacteristic

    u_max = end_point.state["rack"]
    du_max = solution_sensitivity(prob, end_point, names)[2]
    ok = [p for p in points if p.success]
    ay = np.array([p.ay for p in ok])
    da = np.array([SteeringCharacteristic.slip_angle_difference(p) for p in ok])
    sel = ay <= fit_fraction * ay.max() + 1e-12
    d = np.zeros((len(ok), 2, len(names)))
    for k, p in enumerate(ok):
        if p.full_model and sel[k]:
            rate = du_max * (p.state["rack"] / u_max) if u_max else None
            d[k] = solution_sensitivity(prob, p, names, rate)[:2]
    a, y = ay[sel], da[sel]
    dA, dY = d[sel, 0, :], d[sel, 1, :]
    am, ym = a.mean(), y.mean()
    saa = np.sum((a - am) ** 2)
    slope = np.sum((a - am) * (y - ym)) / saa
    out = {}
    for j, n in enumerate(names):
        dam, dym = dA[:, j].mean(), dY[:, j].mean()
        dsay = np.sum((dA[:, j] - dam) * (y - ym) + (a - am) * (dY[:, j] - dym))
        dsaa = 2 * np.sum((a - am) * (dA[:, j] - dam))
        out[n] = float(dsay / saa - slope * dsaa / saa)
    return out
