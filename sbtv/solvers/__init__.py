"""Generic NLP solving: one ``solve`` for every registered solver.

Knows nothing of vehicles; :mod:`sbtv.problem` hands it an :class:`NLP`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sbtv.errors import ProblemError, SolverError
from sbtv.solvers.base import (
    INF,
    KKT_TOL,
    NLP,
    KKTResiduals,
    SolutionStatus,
    SolveResult,
    TerminationCondition,
)
from sbtv.solvers.ipopt import solve_ipopt

__all__ = ["INF", "KKT_TOL", "NLP", "KKTResiduals", "SolutionStatus", "SolveResult",
           "TerminationCondition", "available_solvers", "check_problem_data", "register", "solve",
           "verify"]

SolverFn = Callable[..., SolveResult]
_REGISTRY: dict[str, SolverFn] = {"ipopt": solve_ipopt}


def _register_builtin() -> None:
    """IPOPT, CasADi's sqpmethod, and the SQP with every installed qpsolvers back-end."""
    from sbtv.solvers.casadi_sqp import solve_sqpmethod
    from sbtv.solvers.qp import installed_qp_backends
    from sbtv.solvers.sqp import make_sqp_solver

    _REGISTRY["casadi-sqpmethod"] = solve_sqpmethod
    for qp in installed_qp_backends():
        _REGISTRY[f"sqp-{qp}"] = make_sqp_solver(qp)


def register(name: str, fn: SolverFn) -> None:
    """Register an NLP solver under ``name``."""
    _REGISTRY[name] = fn


def available_solvers() -> list[str]:
    """Names accepted by :func:`solve`."""
    return sorted(_REGISTRY)


def second_solver(solver: str, fallback: str) -> str:
    """The solver a fallback setting names for ``solver``: ``auto`` is the other family
    (sqp-daqp after IPOPT, IPOPT after any other solver), any other value itself
    (``none``: no second try)."""
    if fallback != "auto":
        return fallback
    return "sqp-daqp" if solver == "ipopt" else "ipopt"


_register_builtin()


def sanitize_multipliers(lam: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Drop warm-start multipliers that cannot belong to the new bounds.

    A row relaxed to (-inf, inf) (a switched-off block) carries no multiplier; a
    positive multiplier needs a finite upper bound and a negative one a finite lower
    bound (CasADi sign convention).
    """
    lam = np.array(lam, dtype=float, copy=True)
    lam[(lam > 0) & (ub >= INF)] = 0.0
    lam[(lam < 0) & (lb <= -INF)] = 0.0
    return lam


def _check_vector(nlp: str, name: str, v: np.ndarray, n: int, allow_inf: bool) -> None:
    if v.shape != (n,):
        raise ProblemError(f"NLP '{nlp}': {name} has shape {v.shape}, expected ({n},)")
    bad = np.flatnonzero(np.isnan(v) if allow_inf else ~np.isfinite(v))
    if bad.size:
        raise ProblemError(f"NLP '{nlp}': {name}[{bad[0]}] = {v[bad[0]]!r}: expected a "
                           + ("number (+-inf for no bound)" if allow_inf else "finite number")
                           + f" ({bad.size} such entries)")


def check_problem_data(nlp: NLP, x0: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
                       lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None
                       ) -> None:
    """Refuse inconsistent solve data before any solver runs (one error for every solver).

    Raises
    ------
    ProblemError
        A vector of the wrong size, NaN (or inf) in ``x0``, ``p`` or a warm start, NaN in a
        bound, or a lower bound above its upper bound (``lbx > ubx``, ``lbg > ubg``); the
        message names the vector and the first offending index.
    """
    _check_vector(nlp.name, "x0", x0, nlp.nx, False)
    _check_vector(nlp.name, "p", p, nlp.n_p, False)
    for k, n in (("lbx", nlp.nx), ("ubx", nlp.nx), ("lbg", nlp.ng), ("ubg", nlp.ng)):
        _check_vector(nlp.name, k, b[k], n, True)
    if lam_g0 is not None:
        _check_vector(nlp.name, "lam_g0", lam_g0, nlp.ng, False)
    if lam_x0 is not None:
        _check_vector(nlp.name, "lam_x0", lam_x0, nlp.nx, False)
    for lo, hi in (("lbx", "ubx"), ("lbg", "ubg")):
        bad = np.flatnonzero(b[lo] > b[hi])
        if bad.size:
            i = bad[0]
            raise ProblemError(f"NLP '{nlp.name}': inconsistent bounds {lo}[{i}] = "
                               f"{b[lo][i]:g} > {hi}[{i}] = {b[hi][i]:g} ({bad.size} such rows)")


def verify(nlp: NLP, res: SolveResult, p: np.ndarray, b: dict[str, np.ndarray],
           tol: float = KKT_TOL) -> SolveResult:
    """Recompute the scaled KKT residuals of ``res`` and keep OPTIMAL only where they hold
    and the point is not a saddle or a maximum.

    A back-end's "optimal" whose residuals fail ``tol`` becomes FEASIBLE (primal residual
    within ``tol``) or NO_SOLUTION, with the failing residual in the message; a result
    with non-finite values is NO_SOLUTION. A first-order point with negative curvature of
    the Lagrangian along a direction of its critical cone (the second-order necessary
    condition fails, :func:`sbtv.solvers.second_order.negative_curvature`) becomes
    FEASIBLE, saying so. Other statuses pass unchanged, with the recomputed residuals. The
    values at the point are :attr:`SolveResult.evaluation` where the solver kept its last
    evaluation of exactly this point (the residuals and the check are still recomputed
    here), else evaluated.
    """
    from sbtv.solvers.base import kkt_residuals
    from sbtv.solvers.second_order import negative_curvature

    finite = bool(np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.lam_g))
                  and np.all(np.isfinite(res.lam_x)))
    ev, res.evaluation = res.evaluation, None  # used here only: not kept with the result
    if finite:
        # the point's values (also the second-order check's): the solver's own last
        # evaluation of exactly this point where it has one (the lean SQP), else evaluated
        g, gf, jg = values = ev[:3] if ev is not None else nlp.values(res.x, p)
        res.kkt = kkt_residuals(values, res.x, res.lam_g, res.lam_x, **b)
        res.g = np.array(g, float).ravel()
    if res.status is not SolutionStatus.OPTIMAL:
        return res
    if not finite or not np.isfinite(res.f):
        res.status = SolutionStatus.NO_SOLUTION
        res.message = f"{res.message}; not verified: non-finite solution"
        return res
    k = res.kkt
    failed = [(n, v) for n, v in (("primal", k.primal), ("stationarity", k.stationarity),
                                  ("complementarity", k.complementarity)) if not v <= tol]
    if failed:
        res.status = (SolutionStatus.FEASIBLE if k.primal <= tol
                      else SolutionStatus.NO_SOLUTION)
        res.message = (f"{res.message}; not verified: "
                       + ", ".join(f"{n} residual {v:.1e}" for n, v in failed)
                       + f" > {tol:g}")
        return res
    kept = ev[3] if ev is not None else None
    why = negative_curvature(np.asarray(res.x, float), g, gf, jg,
                             (lambda: kept) if kept is not None
                             else (lambda: nlp.hessian(res.x, p, res.lam_g)),
                             np.asarray(res.lam_g, float),
                             np.asarray(res.lam_x, float), b["lbx"], b["ubx"], b["lbg"],
                             b["ubg"])
    if why:
        res.status = SolutionStatus.FEASIBLE
        res.message = f"{res.message}; not verified: {why}"
    return res


def solve(nlp: NLP, x0: np.ndarray, p: np.ndarray, solver: str = "ipopt",
          lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None,
          bounds: dict[str, np.ndarray] | None = None,
          options: dict[str, Any] | None = None) -> SolveResult:
    """Solve ``nlp`` from ``x0`` at parameters ``p``.

    Parameters
    ----------
    nlp : NLP
        The problem.
    x0, p : numpy.ndarray
        Initial guess and parameter values.
    solver : str
        A name from :func:`available_solvers`.
    lam_g0, lam_x0 : numpy.ndarray, optional
        Multiplier warm start (CasADi sign convention).
    bounds : dict, optional
        ``lbx``, ``ubx``, ``lbg``, ``ubg`` overriding the NLP's defaults.
    options : dict, optional
        Solver-specific options.

    Returns
    -------
    SolveResult
        ``success`` (status OPTIMAL) only when the back-end converged and the scaled KKT
        residuals recomputed here are within :data:`KKT_TOL` (see :func:`verify`).

    Raises
    ------
    ProblemError
        Inconsistent data, before any solver runs (see :func:`check_problem_data`).
    """
    if solver not in _REGISTRY:
        raise SolverError(f"unknown solver '{solver}'; available: {', '.join(available_solvers())}"
                          " (the SQP back-ends need the extras osqp/proxsuite: "
                          "pip install 'qpsolvers[osqp,proxqp]')")
    b = {"lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
    b.update(bounds or {})
    b = {k: np.asarray(v, dtype=float).ravel() for k, v in b.items()}
    x0 = np.asarray(x0, dtype=float).ravel()
    p = np.asarray(p, dtype=float).ravel()
    lam_g0 = None if lam_g0 is None else np.asarray(lam_g0, dtype=float).ravel()
    lam_x0 = None if lam_x0 is None else np.asarray(lam_x0, dtype=float).ravel()
    check_problem_data(nlp, x0, p, b, lam_g0, lam_x0)
    if lam_g0 is not None:
        lam_g0 = sanitize_multipliers(lam_g0, b["lbg"], b["ubg"])
    if lam_x0 is not None:
        lam_x0 = sanitize_multipliers(lam_x0, b["lbx"], b["ubx"])
    res = _REGISTRY[solver](nlp, x0, p, b, lam_g0=lam_g0, lam_x0=lam_x0, options=options,
                            name=solver)
    return verify(nlp, res, p, b)
