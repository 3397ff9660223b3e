"""CasADi's own ``sqpmethod`` (with its built-in active-set QP solver ``qrqp``) as a peer.

It runs with CasADi's defaults apart from tolerances and printing. Its option
``convexify_strategy`` was measured on 131 comparison points (CasADi 3.8.2): ``regularize``
cut the cold failures from 77 to 40 but raised the warm ones from 73 to 81 and doubled the
warm time, so the default (no convexification) stays; ``eigen-reflect`` and ``eigen-clip``
stopped after ~0.8 ms with a solution on 2 of 53 points, and ``stats()`` then raised
("basic_string: construction from null")."""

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
    "qpsol": "qrqp",
    "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                      "error_on_fail": False},
    "print_time": False, "print_header": False, "print_iteration": False, "print_status": False,
    "max_iter": 200, "tol_pr": 1e-8, "tol_du": 1e-6,
    "error_on_fail": False,
}

FEASIBILITY_TOL = 1e-6
"""Primal violation below which a non-converged point still counts as feasible."""

STATUS_MAP = {
    "Solve_Succeeded": (TerminationCondition.CONVERGED, SolutionStatus.OPTIMAL),
    "Maximum_Iterations_Exceeded": (TerminationCondition.ITERATION_LIMIT,
                                    SolutionStatus.INFEASIBLE),
    "Search_Direction_Becomes_Too_Small": (TerminationCondition.STALLED,
                                           SolutionStatus.INFEASIBLE),
}


def solve_sqpmethod(nlp: NLP, x0: np.ndarray, p: np.ndarray, bounds: dict[str, np.ndarray],
                    lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None,
                    options: dict[str, Any] | None = None, name: str = "casadi-sqpmethod"
                    ) -> SolveResult:
    """Solve with CasADi's sqpmethod; built once per NLP and option set (option ``jit``
    as for IPOPT: compiled derivatives, default True)."""
    opts = {**DEFAULT_OPTIONS, **(options or {})}
    jit = bool(opts.pop("jit", True))
    return solve_with_nlpsol(nlp, "sqpmethod", opts, x0, p, bounds, lam_g0, lam_x0, name,
                             STATUS_MAP, FEASIBILITY_TOL,
                             promote=(SolutionStatus.INFEASIBLE, SolutionStatus.NO_SOLUTION),
                             jit=jit)
