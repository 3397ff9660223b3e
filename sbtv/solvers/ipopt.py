"""IPOPT through CasADi's ``nlpsol`` (the reference solver)."""

from __future__ import annotations

from typing import Any

import numpy as np

from sbtv.solvers.base import (
    NLP,
    SolutionStatus,
    SolveResult,
    TerminationCondition,
    solve_with_nlpsol,
)

DEFAULT_OPTIONS: dict[str, Any] = {
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "print_time": 0,
    "ipopt.tol": 1e-8,           # IPOPT's default scaled tolerance
    "ipopt.max_iter": 500,
    "ipopt.mu_strategy": "adaptive",  # fewer iterations on warm-started QSS points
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
    """Solve ``nlp`` with IPOPT (multipliers warm-start only when both are given).

    Option ``jit`` (default True, as the SQP's) makes IPOPT evaluate compiled derivatives
    (:meth:`NLP.oracle`), so that the solver comparison does not credit the SQP with the
    compiler's speed-up (docs/solver-tuning.md)."""
    opts = dict(DEFAULT_OPTIONS)
    opts.update(options or {})
    jit = bool(opts.pop("jit", True))
    warm = lam_g0 is not None and lam_x0 is not None
    if warm:
        opts.setdefault("ipopt.warm_start_init_point", "yes")
        opts.setdefault("ipopt.warm_start_bound_push", 1e-9)
        opts.setdefault("ipopt.warm_start_mult_bound_push", 1e-9)
        opts.setdefault("ipopt.mu_init", 1e-4)
    if not warm:
        lam_g0 = lam_x0 = None
    res = solve_with_nlpsol(nlp, "ipopt", opts, x0, p, bounds, lam_g0, lam_x0, name,
                            STATUS_MAP, FEASIBILITY_TOL, jit=jit)
    if res.message == "User_Requested_Stop":
        # IPOPT catches SIGINT itself and returns this status; the interrupt is the user's,
        # so it must stop the run, not become a failed point that is retried and committed
        raise KeyboardInterrupt("IPOPT was interrupted (SIGINT)")
    return res
