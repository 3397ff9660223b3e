"""IPOPT through CasADi's ``nlpsol`` (the reference solver)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from sbtv.solvers.base import NLP, SolutionStatus, SolveResult, TerminationCondition, Timer

DEFAULT_OPTIONS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": 0,
    "ipopt.tol": 1e-8,           # IPOPT's default scaled tolerance
    "ipopt.max_iter": 500,
    "ipopt.mu_strategy": "adaptive",  # fewer iterations on warm-started QSS points (measured)
}

# IPOPT's return statuses -> (termination condition, solution status)
STATUS_MAP: dict[str, tuple[TerminationCondition, SolutionStatus]] = {
    "Solve_Succeeded": (TerminationCondition.CONVERGED, SolutionStatus.OPTIMAL),
    "Solved_To_Acceptable_Level": (TerminationCondition.CONVERGED, SolutionStatus.FEASIBLE),
    "Feasible_Point_Found": (TerminationCondition.CONVERGED, SolutionStatus.FEASIBLE),
    "Infeasible_Problem_Detected": (TerminationCondition.INFEASIBLE, SolutionStatus.INFEASIBLE),
    "Diverging_Iterates": (TerminationCondition.UNBOUNDED, SolutionStatus.NO_SOLUTION),
    "Maximum_Iterations_Exceeded": (TerminationCondition.ITERATION_LIMIT,
                                    SolutionStatus.INFEASIBLE),
    "Maximum_CpuTime_Exceeded": (TerminationCondition.TIME_LIMIT, SolutionStatus.INFEASIBLE),
    "Maximum_WallTime_Exceeded": (TerminationCondition.TIME_LIMIT, SolutionStatus.INFEASIBLE),
    "Restoration_Failed": (TerminationCondition.STALLED, SolutionStatus.INFEASIBLE),
    "Search_Direction_Becomes_Too_Small": (TerminationCondition.STALLED,
                                           SolutionStatus.INFEASIBLE),
    "Error_In_Step_Computation": (TerminationCondition.NUMERICAL_ERROR,
                                  SolutionStatus.INFEASIBLE),
    "Invalid_Number_Detected": (TerminationCondition.NUMERICAL_ERROR,
                                SolutionStatus.NO_SOLUTION),
}
FEASIBILITY_TOL = 1e-6
"""Primal violation below which a non-converged IPOPT point still counts as feasible."""


def solve_ipopt(nlp: NLP, x0: np.ndarray, p: np.ndarray, bounds: dict[str, np.ndarray],
                lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None,
                options: dict[str, Any] | None = None, name: str = "ipopt") -> SolveResult:
    """Solve ``nlp`` with IPOPT; the solver object is built once per NLP and option set."""
    opts = dict(DEFAULT_OPTIONS)
    opts.update(options or {})
    warm = lam_g0 is not None and lam_x0 is not None
    if warm:
        opts.setdefault("ipopt.warm_start_init_point", "yes")
        opts.setdefault("ipopt.warm_start_bound_push", 1e-9)
        opts.setdefault("ipopt.warm_start_mult_bound_push", 1e-9)
        opts.setdefault("ipopt.mu_init", 1e-4)
    key = "ipopt:" + repr(sorted(opts.items()))
    build = 0.0
    if key not in nlp._cache:
        with Timer() as t:
            nlp._cache[key] = ca.nlpsol(f"{nlp.name}_ipopt", "ipopt",
                                        {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}, opts)
        build = t.elapsed
    solver = nlp._cache[key]
    args: dict[str, Any] = {"x0": x0, "p": p, **bounds}
    if warm:
        args["lam_g0"], args["lam_x0"] = lam_g0, lam_x0
    with Timer() as t:
        sol = solver(**args)
    stats = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    lam_g = np.asarray(sol["lam_g"]).ravel()
    lam_x = np.asarray(sol["lam_x"]).ravel()
    kkt = nlp.kkt(x, p, lam_g, lam_x, **bounds)
    ret = stats.get("return_status", "unknown")
    term, status = STATUS_MAP.get(ret, (TerminationCondition.ERROR, SolutionStatus.NO_SOLUTION))
    if status is SolutionStatus.INFEASIBLE and kkt.primal < FEASIBILITY_TOL:
        status = SolutionStatus.FEASIBLE
    if not np.all(np.isfinite(x)):
        status = SolutionStatus.NO_SOLUTION
    return SolveResult(solver=name, x=x, lam_g=lam_g, lam_x=lam_x, f=float(sol["f"]),
                       termination=term, status=status,
                       iterations=int(stats.get("iter_count", 0)), build_time=build,
                       solve_time=t.elapsed, kkt=kkt, message=ret)
