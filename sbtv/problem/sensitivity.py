"""Exact sensitivities of the ratings from the solved envelope (no extra solve).

**Points.** At a KKT point of ``min f(x, p) s.t. lb(p) <= (x, g(x, p)) <= ub(p)`` with
multipliers lam (CasADi convention, L = f + lam^T g + lam_x^T x; lam > 0 at an active upper
bound, < 0 at an active lower one) the optimal value obeys the envelope theorem

    d f*/d theta = dL/d theta - sum_j lam_j d b_j/d theta,

where b_j is the bound that row (or variable) j is held at. The second term covers
parameters that act through bounds only or also: the rack friction and actuator force
limits (variable bounds of the rack force), the slip limits and their scaling with
mu / mu_0 (bounds of the slip rows), the motor-torque box. The bounds' derivatives are
taken by a central difference of the bound construction itself (no solve: the bounds are
linear or rational in the parameters, so this is exact to ~1e-10). A fixed variable or
an equality row (lb = ub) gives -lam d b/d theta with the sign of lam, so for the
zero rack-force band of SbTV without friction the derivative with respect to the
friction is the one-sided -|lam| (the band opens to both sides).

Full-model points maximise a_y (scaled: f = -a_y / 10): d a_y*/d theta = -10 d f*/d theta.
Straight-line points and the end-cap points at imposed a_y maximise w a_x (w = +-1):
d a_x*/d theta = -10 d f*/d theta / w.
Where a_x is not imposed (the absolute a_y,max point, a_x,max, a_x,min) a_x moves with
theta; for the a_y,max point its rate comes from the implicit-function theorem on that
point's KKT system with the active set held (:func:`solution_sensitivity`).

**Areas.** PI is the trapezoid area over the solved points sorted by a_x (eq. 4.1,
:func:`sbtv.problem.envelope.envelope_area`). Its exact derivative at a frozen mesh (the
imposed a_x of grid and refined points held) is

    dPI/d theta = sum_k (dA/d a_y,k  d a_y,k/d theta + dA/d a_x,k  d a_x,k/d theta),
    dA/d a_y,k = (a_x,k+1 - a_x,k-1) / 2,  dA/d a_x,k = (a_y,k-1 - a_y,k+1) / 2

(one-sided at the ends). The second sum is the corner term: dropping it made dPI/d theta
of the SbTV steering geometry 2-4 % low. PI_acc likewise over the points with a_x >= 0;
d a_y,max/d theta is the envelope theorem at the a_y,max point.

The envelope algorithm places its mesh from the solution itself (grid points at fixed
fractions of [a_x,min, a_x,max], refined points at their parents' means), so the
discrete PI it reports moves with theta also through the mesh. :func:`point_rates`
follows that chain by default; holding the mesh (``frozen``) differs from it by up to
1-4 % on parameters of small elasticity (|e| ~ 0.02, measured on the default vehicle),
because the trapezoid's own error moves with the mesh. A change of the refinement's
decisions (which segment it splits) is a jump, not covered by any derivative.

**Parameters** are dotted vehicle paths (every numeric vehicle parameter is in the NLPs'
``vehicle`` vector) or ``mu`` (an NLP parameter that also scales the slip limits).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from sbtv.errors import ProblemError
from sbtv.model.params import Vehicle
from sbtv.problem.declare import Bounds
from sbtv.problem.envelope import (
    Envelope,
    EnvelopeComputer,
    FullPoint,
    PointResult,
    StraightPoint,
    envelope_area,
)
from sbtv.problem.qss import QSSProblem
from sbtv.solvers import solve

BOUND_STEP = 1e-6
"""Relative step of the central difference of the bound construction (see module
docstring); the bounds are smooth in the parameters, so the error is ~BOUND_STEP^2."""

def parameter_indices(prob: QSSProblem, names: Sequence[str], straight: bool = False
                      ) -> list[int]:
    """Indices of parameters (vehicle paths or ``mu``) in a QSS problem's parameter vector."""
    cp = prob.straight if straight else prob.full
    labels = prob.model.param_names
    out = []
    for n in names:
        if n == "mu":
            out.append(cp.parameter_index("mu"))
        elif n in labels:
            out.append(cp.parameter_index("vehicle", n))
        else:
            raise ProblemError(f"'{n}' is not a numeric vehicle parameter of the NLP nor 'mu'")
    return out


def _perturbed(env: Envelope, prob: QSSProblem, name: str, value: float,
               validate: bool = False) -> EnvelopeComputer:
    """An envelope computer for ``env``'s case with one parameter changed (no solve).

    Without ``validate`` the value is set as it is (the bound differences step just past
    a parameter's range, e.g. below a zero rack friction; the bounds are smooth there)."""
    veh: Vehicle = _vehicle(env)
    mu = env.mu
    if name == "mu":
        mu = value
    elif validate:
        veh = veh.with_overrides({name: value})
    else:
        veh = veh.replace_numeric({name: value})
    return EnvelopeComputer(prob, veh, env.architecture or env.mode, env.speed, mu,
                            env.slip_limits, env.settings)


def _vehicle(env: Envelope) -> Vehicle:
    if env.vehicle is None:
        raise ProblemError("the exact sensitivities need an Envelope that carries its vehicle")
    return env.vehicle


def _base_value(env: Envelope, name: str) -> float:
    return float(env.mu if name == "mu" else _vehicle(env).get(name))


_BOUND_FIELDS = ("lbx", "ubx", "lbg", "ubg")


def bound_rates(prob: QSSProblem, env: Envelope, names: Sequence[str],
                points: Sequence[PointResult] | None = None) -> list[Bounds]:
    """d(bounds)/d theta of every point of ``env`` (or of ``points`` of the same case) for
    each parameter (scaled units), as :class:`Bounds` of arrays with a trailing parameter
    axis."""
    pts = list(env.points if points is None else points)
    out: list[dict[str, Any]] = [{k: [] for k in _BOUND_FIELDS} for _ in pts]
    for name in names:
        v0 = _base_value(env, name)
        h = BOUND_STEP * max(abs(v0), 1e-3)
        cm, cp = _perturbed(env, prob, name, v0 - h), _perturbed(env, prob, name, v0 + h)
        memo: dict[tuple[Any, ...], dict[str, np.ndarray]] = {}  # a few recipes serve all
        for k, pt in enumerate(pts):
            recipe = pt.spec.bounds_key
            if recipe not in memo:
                bm, bp = cm.point_bounds(pt).as_dict(), cp.point_bounds(pt).as_dict()
                memo[recipe] = {}
                for key in out[k]:
                    lo, hi = bm[key], bp[key]
                    rate = np.where(lo == hi, 0.0, (hi - lo) / (2 * h))
                    memo[recipe][key] = np.where(np.isfinite(rate), rate, 0.0)
            for key in out[k]:
                out[k][key].append(memo[recipe][key])
    return [Bounds(**{key: np.stack(v, axis=-1) if v and v[0].size
                      else np.zeros((0, len(names))) for key, v in d.items()}) for d in out]


def _bound_term(pt: PointResult, rates: Bounds) -> np.ndarray:
    """sum_j lam_j d b_j/d theta over the bounds each multiplier belongs to."""
    lg, lx = pt.lam_g, pt.lam_x
    tg = np.where(lg[:, None] > 0, rates.ubg, rates.lbg) * lg[:, None]
    tx = np.where(lx[:, None] > 0, rates.ubx, rates.lbx) * lx[:, None]
    return tg.sum(axis=0) + tx.sum(axis=0)


def _point_rate(prob: QSSProblem, pt: PointResult, names: Sequence[str],
                rates: Bounds, move: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d a_x/d theta, d a_y/d theta) of one solved point whose imposed a_x (or a_y, at an
    end-cap point) moves at ``move`` (zero at a frozen mesh); ``rates`` are its bound
    rates (:func:`bound_rates`).

    The NLP minimises sense * J / objective_scale with J = w . (a_y, a_x, ...), so
    dJ*/d theta = sense * objective_scale * df*/d theta."""
    spec = pt.spec
    cp = pt.solution.problem
    dl = cp.lagrangian_parameter_jacobian(pt.x_scaled, pt.solution.instance.p, pt.lam_g)
    dfdt = dl[parameter_indices(prob, names, straight=isinstance(spec, StraightPoint))] - (
        _bound_term(pt, rates))
    to_phys = cp.sense * cp.objective_scale
    if isinstance(spec, StraightPoint):  # J = w a_x
        return to_phys * dfdt / spec.weight, np.zeros(len(names))
    if spec.ay_target is not None:
        # an end-cap point: a_y imposed, a_x maximised (w_ax = +1) or minimised (-1)
        i_ayd = cp.parameter_index("ay_des")
        return to_phys * (dfdt + dl[i_ayd] * move) / spec.weights[1], move
    if spec.ax_target is None:  # a_x free: its rate by the implicit-function theorem
        dax = solution_sensitivity(prob, pt, names, bound_rates_of_point=rates)["ax"]
        return dax, to_phys * dfdt
    i_axd = cp.parameter_index("ax_des")
    return move, to_phys * (dfdt + dl[i_axd] * move)


def point_rates(prob: QSSProblem, env: Envelope, names: Sequence[str],
                frozen: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(d a_x/d theta, d a_y/d theta) of every point of ``env`` (rows) for each parameter
    (columns). Failed points are NaN.

    With ``frozen`` the imposed a_x (a_y) of grid and refined points are held; otherwise
    they follow the mesh as the envelope algorithm builds it (:attr:`PointResult.mesh`):
    a grid point at lo + t (hi - lo) moves with a_x,min and a_x,max, a refined point with
    the mean of its two parents, and the imposed value's rate enters through the point's
    own d f*/d(a_x,des) (or a_y,des), the envelope theorem in that NLP parameter.
    """
    n = len(names)
    rates = bound_rates(prob, env, names)
    dax = np.zeros((len(env.points), n))
    day = np.zeros((len(env.points), n))
    for k, pt in enumerate(env.points):  # creation order: parents before children
        if not pt.success:
            dax[k] = day[k] = np.nan
            continue
        move = np.zeros(n)  # rate of the imposed a_x (or a_y) along the mesh
        if not frozen and pt.mesh:
            axis = dax if pt.ay_target is None else day
            if pt.mesh[0] == "grid":
                _, t, i_lo, i_hi = pt.mesh
                lo = np.zeros(n) if i_lo is None else axis[i_lo]
                move = lo + t * (axis[i_hi] - lo)
            else:
                move = 0.5 * (axis[pt.mesh[1]] + axis[pt.mesh[2]])
            # parents are converged points, so their rates are finite; were one NaN, the
            # rate of every point built on it (and so of PI) would rightly be NaN too
        dax[k], day[k] = _point_rate(prob, pt, names, rates[k], move)
    return dax, day


def area_partials(ax: np.ndarray, ay: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dA/d a_x,k, dA/d a_y,k) of the trapezoid area A over points sorted by a_x."""
    n = ax.size
    dx, dy = np.zeros(n), np.zeros(n)
    if n < 2:
        return dx, dy
    # A = sum_i (y_i + y_i+1)/2 (x_i+1 - x_i)
    seg = np.diff(ax)
    mid = 0.5 * (ay[1:] + ay[:-1])
    dy[:-1] += 0.5 * seg
    dy[1:] += 0.5 * seg
    dx[:-1] -= mid
    dx[1:] += mid
    return dx, dy


def _area_rate(ax: np.ndarray, ay: np.ndarray, dax: np.ndarray, day: np.ndarray
               ) -> np.ndarray:
    order = np.argsort(ax, kind="stable")
    px, py = area_partials(ax[order], ay[order])
    return px @ dax[order] + py @ day[order]


def envelope_gradients(prob: QSSProblem, env: Envelope, names: Sequence[str],
                       frozen: bool = False) -> dict[str, dict[str, float]]:
    """Exact dPI/d theta, dPI_acc/d theta and d a_y,max/d theta for each parameter (see
    module docstring): of the discrete PI as the envelope algorithm computes it, or with
    ``frozen`` at the envelope's frozen mesh."""
    _vehicle(env)
    dax, day = point_rates(prob, env, names, frozen=frozen)
    ok = [k for k, p in enumerate(env.points) if p.success]
    ax = np.array([env.points[k].ax for k in ok])
    ay = np.array([env.points[k].ay for k in ok])
    acc = ax >= -1e-9
    d_pi = _area_rate(ax, ay, dax[ok], day[ok])
    # PI_acc integrates over max(a_x, 0): a point held at a_x = 0 does not move
    axa = np.maximum(ax[acc], 0.0)
    dax_acc = np.where((ax[acc] > 0)[:, None], dax[ok][acc], 0.0)
    d_acc = _area_rate(axa, ay[acc], dax_acc, day[ok][acc])
    ay_max_k = next((k for k, p in enumerate(env.points) if p.kind == "ay_max"), None)
    out: dict[str, dict[str, float]] = {}
    nan = float("nan")
    ay_ok = ay_max_k is not None and env.points[ay_max_k].success
    for j, name in enumerate(names):
        # a rating that could not be computed has no derivative (never 0)
        out[name] = {
            "pi": float(d_pi[j]) if np.isfinite(env.pi) else nan,
            "pi_acc": float(d_acc[j]) if np.isfinite(env.pi_acc) else nan,
            "ay_max": float(day[ay_max_k, j]) if ay_ok and ay_max_k is not None else nan,
        }
    return out


def frozen_mesh_areas(prob: QSSProblem, env: Envelope, name: str, value: float
                      ) -> tuple[float, float]:
    """(PI, PI_acc) of ``env``'s mesh re-solved with one parameter at ``value``: every point
    keeps its kind and imposed a_x and is warm-started from its own solution, so the
    difference quotient of this is what :func:`envelope_gradients` differentiates (the
    check of the exact derivative)."""
    comp = _perturbed(env, prob, name, value, validate=True)
    ax, ay = [], []
    for pt in env.points:
        if not pt.success:
            continue
        cp = pt.solution.problem
        r = solve(cp.nlp, pt.x_scaled, comp.point_params(pt), solver=env.settings.solver,
                  lam_g0=pt.lam_g, lam_x0=pt.lam_x, bounds=comp.point_bounds(pt).as_dict())
        if not r.success:
            raise ProblemError(f"frozen-mesh re-solve of a {pt.kind} point failed: {r.message}")
        phys = cp.unpack_x(r.x)
        if isinstance(pt.spec, FullPoint):
            _, o = prob.model.evaluate(phys["state"], phys["inputs"], comp.speed, comp.mu,
                                       comp.veh)
            ax.append(o["ax"] if pt.ax_target is None else pt.ax_target)
            ay.append(o["ay"] if pt.ay_target is None else pt.ay_target)
        else:
            ax.append(cp.sense * cp.objective_scale * r.f / pt.spec.weight)
            ay.append(0.0)
    a, b = np.array(ax), np.array(ay)
    acc = a >= -1e-9
    return envelope_area(a, b), envelope_area(np.maximum(a[acc], 0.0), b[acc])


def gradient_check(prob: QSSProblem, env: Envelope, name: str, h: float) -> dict[str, Any]:
    """Exact d a_y/dp of each full point against a central difference re-solve of that
    same point (same mesh, warm-started), for diagnosing the integral check."""
    exact = point_rates(prob, env, [name], frozen=True)[1][:, 0]
    fd = np.full(len(env.points), np.nan)
    v0 = _base_value(env, name)
    comps = [_perturbed(env, prob, name, v0 + s * h) for s in (-1, 1)]
    for k, pt in enumerate(env.points):
        if not (pt.success and pt.full_model):
            continue
        vals = []
        for comp in comps:
            r = solve(prob.full.nlp, pt.x_scaled, comp.point_params(pt), lam_g0=pt.lam_g,
                      lam_x0=pt.lam_x, bounds=comp.point_bounds(pt).as_dict())
            cp = prob.full
            vals.append(cp.sense * cp.objective_scale * r.f if r.success else np.nan)
        fd[k] = (vals[1] - vals[0]) / (2 * h)
    return {"exact": exact, "finite_difference": fd}


# ------------------------------------------------------------------ solution sensitivities
def solution_sensitivity(prob: QSSProblem, pt: PointResult, names: Sequence[str],
                         bound_rates_of_point: Bounds | None = None,
                         p_index: Sequence[int] | None = None) -> dict[str, np.ndarray]:
    """d(a_y, a_x, alpha_f - alpha_r, rack)/dq of one solved full-model point, by output
    name (``ay``, ``ax``, ``slip_angle_difference``, ``rack``; one value per parameter).

    The implicit-function theorem on the point's KKT system with its active set held
    (:meth:`sbtv.problem.declare.CompiledProblem.solution_sensitivity`); ``names`` are
    vehicle paths or ``mu``, or ``p_index`` gives indices of the NLP's parameter vector
    instead; ``bound_rates_of_point`` (from :func:`bound_rates`) are the rates of the
    bounds the active rows are held at.
    """
    idx = list(p_index) if p_index is not None else parameter_indices(prob, names)
    return prob.full.solution_sensitivity(pt.solution, idx, bound_rates_of_point)


def steering_index_gradient(prob: QSSProblem, env: Envelope, points: Sequence[PointResult],
                            names: Sequence[str], fit_fraction: float) -> dict[str, float]:
    """Exact dSI/d theta (eq. 4.5) of a steering characteristic ``points`` of ``env``'s case.

    The points sit at imposed a_y,k = c_k a_y,end (:mod:`sbtv.problem.steering`), and
    a_y,end (the a_y-at-a_x=0 point, the last one) moves with theta, so

        d a_y,k/d theta = c_k d a_y,end/d theta  (envelope theorem at the end point),
        d da_k/d theta = S_theta + S_ay,des c_k d a_y,end/d theta,

    with S the implicit-function sensitivities of alpha_f - alpha_r at each point (bound
    terms included); the end point's own da rate is its IFT sensitivity. The fit set
    (c_k <= fit_fraction) does not depend on theta. SI is the least-squares slope
    sum((a - am)(y - ym)) / sum((a - am)^2), differentiated in closed form.
    """
    from sbtv.problem.steering import SteeringCharacteristic

    ok = [p for p in points if p.success]
    end = ok[-1]
    if end.kind != "ay_at_ax0":
        raise ProblemError("a steering characteristic ends at its a_y-at-a_x=0 point")
    n = len(names)
    idx = parameter_indices(prob, names) + [prob.full.parameter_index("ay_des")]
    rates = bound_rates(prob, env, names, ok)
    end_rates = _point_rate(prob, end, names, rates[-1], np.zeros(n))[1]  # d a_y,end/d theta
    ay = np.array([p.ay for p in ok])
    da = np.array([SteeringCharacteristic.slip_angle_difference(p) for p in ok])
    top = fit_fraction * ay.max()
    sel = ay <= top * (1 + 1e-9) + 1e-12
    dA = np.zeros((len(ok), n))
    dY = np.zeros((len(ok), n))
    for k, p in enumerate(ok):
        if not p.full_model or not sel[k]:
            continue  # the origin: a_y = 0 and da = 0 for every theta
        r = rates[k].as_dict()
        r_ext = Bounds(**{key: np.concatenate([v, np.zeros((v.shape[0], 1))], axis=1)
                          for key, v in r.items()})
        sens = solution_sensitivity(prob, p, names, bound_rates_of_point=r_ext,
                                    p_index=idx)["slip_angle_difference"]
        if p is end:
            dA[k] = end_rates
            dY[k] = sens[:n]
        else:
            c = (p.ay_target or 0.0) / end.ay
            dA[k] = c * end_rates
            dY[k] = sens[:n] + sens[n] * c * end_rates
    a, y = ay[sel], da[sel]
    dA, dY = dA[sel], dY[sel]
    am, ym = a.mean(), y.mean()
    saa = np.sum((a - am) ** 2)
    slope = np.sum((a - am) * (y - ym)) / saa
    out = {}
    for j, name in enumerate(names):
        dam, dym = dA[:, j].mean(), dY[:, j].mean()
        dsay = np.sum((dA[:, j] - dam) * (y - ym) + (a - am) * (dY[:, j] - dym))
        dsaa = 2 * np.sum((a - am) * (dA[:, j] - dam))
        out[name] = float(dsay / saa - slope * dsaa / saa)
    return out

