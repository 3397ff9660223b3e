"""Any qpsolvers back-end through :func:`qpsolvers.solve_problem` (one call per QP)."""

from __future__ import annotations

import time
import warnings
from typing import Any

import numpy as np

from sbtv.solvers.qp.data import QP_TOL, QPData, QPResult

OSQP_EPS = 1e-6
"""OSQP's ADMM tolerance before polishing on the qpsolvers path (QpsolversBackend)."""
OSQP_MAX_ITER = 50000
"""OSQP iteration cap on the qpsolvers path: ADMM needed up to ~14000 iterations on QSS
subproblems at OSQP_EPS."""


class QpsolversBackend:
    """Any qpsolvers back-end through :func:`qpsolvers.solve_problem`."""

    SETTINGS: dict[str, dict[str, Any]] = {
        # OSQP inside SQP: solution polishing recovers an exact active-set solution
        # once ADMM has found the active set; at eps 1e-8 ADMM ran into the iteration cap
        # on QSS subproblems (20000 iterations, dual residual 3e-2), at 1e-6 + polishing
        # it solved them to 1e-16
        "osqp": {"eps_abs": OSQP_EPS, "eps_rel": OSQP_EPS, "polishing": True,
                 "max_iter": OSQP_MAX_ITER, "polish_refine_iter": 10},
        "proxqp": {"eps_abs": QP_TOL, "eps_rel": 0.0},
        "clarabel": {"tol_gap_abs": QP_TOL, "tol_gap_rel": QP_TOL, "tol_feas": QP_TOL},
        "cvxopt": {"abstol": QP_TOL, "reltol": QP_TOL, "feastol": QP_TOL},
        "daqp": {"primal_tol": QP_TOL, "dual_tol": QP_TOL},
        "piqp": {"eps_abs": QP_TOL, "eps_rel": QP_TOL},
        "qpalm": {"eps_abs": QP_TOL, "eps_rel": QP_TOL},
    }

    def __init__(self, name: str) -> None:
        self.name = name

    def solve(self, data: QPData, warm: QPResult | None = None) -> QPResult:
        """Solve one QP; multipliers are converted to the two-sided convention."""
        from qpsolvers import solve_problem

        prob = data.to_problem(sparse=self.name in _sparse_first())
        t0 = time.perf_counter()
        try:
            with warnings.catch_warnings():  # statuses are judged by our residual check
                warnings.simplefilter("ignore")
                sol = solve_problem(prob, solver=self.name,
                                    initvals=None if warm is None else warm.d,
                                    **self.SETTINGS.get(self.name, {}))
        except Exception as exc:  # a back-end that raises is a failed QP, not a crash
            n = data.n
            return QPResult(np.full(n, np.nan), np.zeros(data.b_eq.size),
                            np.zeros(data.l_in.size), np.zeros(n), False,
                            f"error: {exc}", 0, time.perf_counter() - t0)
        return QPResult.from_solution(data, sol, time.perf_counter() - t0)


def _sparse_first() -> set[str]:
    """qpsolvers back-ends that take only sparse matrices (they warn on dense ones)."""
    return {"osqp", "scs", "clarabel", "qpalm", "gurobi", "mosek", "highs"}
