"""CasADi's own ``sqpmethod`` (with its built-in active-set QP solver ``qrqp``) as a peer."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from sbtv.solvers.base import NLP, SolutionStatus, SolveResult, TerminationCondition, Timer

DEFAULT_OPTIONS: dict[str, Any] = {
    "qpsol": "qrqp",
    "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False,
                      "error_on_fail": False},
    "print_time": False, "print_header": False, "print_iteration": False, "print_status": False,
    "max_iter": 200, "tol_pr": 1e-8, "tol_du": 1e-6,
    "error_on_fail": False,
}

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
    """Solve with CasADi's sqpmethod; built once per NLP and option set."""
    opts = {**DEFAULT_OPTIONS, **(options or {})}
    key = "sqpmethod:" + repr(sorted((k, repr(v)) for k, v in opts.items()))
    build = 0.0
    if key not in nlp._cache:
        with Timer() as t:
            nlp._cache[key] = ca.nlpsol(f"{nlp.name}_sqpmethod", "sqpmethod",
                                        {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g}, opts)
        build = t.elapsed
    solver = nlp._cache[key]
    args: dict[str, Any] = {"x0": x0, "p": p, **bounds}
    if lam_g0 is not None:
        args["lam_g0"] = lam_g0
    if lam_x0 is not None:
        args["lam_x0"] = lam_x0
    with Timer() as t:
        try:
            sol = solver(**args)
            stats = solver.stats()
        except RuntimeError as exc:
            n = nlp.nx
            kkt = nlp.kkt(np.asarray(x0, float), p, np.zeros(nlp.ng), np.zeros(n), **bounds)
            return SolveResult(solver=name, x=np.asarray(x0, float), lam_g=np.zeros(nlp.ng),
                               lam_x=np.zeros(n), f=float("nan"),
                               termination=TerminationCondition.ERROR,
                               status=SolutionStatus.NO_SOLUTION, iterations=0,
                               build_time=build, solve_time=0.0, kkt=kkt, message=str(exc))
    x = np.asarray(sol["x"]).ravel()
    lam_g = np.asarray(sol["lam_g"]).ravel()
    lam_x = np.asarray(sol["lam_x"]).ravel()
    kkt = nlp.kkt(x, p, lam_g, lam_x, **bounds)
    ret = stats.get("return_status", "unknown")
    term, status = STATUS_MAP.get(ret, (TerminationCondition.ERROR, SolutionStatus.NO_SOLUTION))
    if status is not SolutionStatus.OPTIMAL and kkt.primal < 1e-6 and np.all(np.isfinite(x)):
        status = SolutionStatus.FEASIBLE
    return SolveResult(solver=name, x=x, lam_g=lam_g, lam_x=lam_x, f=float(sol["f"]),
                       termination=term, status=status,
                       iterations=int(stats.get("iter_count", 0)), build_time=build,
                       solve_time=t.elapsed, kkt=kkt, message=ret)
