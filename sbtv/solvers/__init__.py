"""Generic NLP solving: one ``solve`` for every registered solver.

Knows nothing of vehicles; :mod:`sbtv.problem` hands it an :class:`NLP`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sbtv.errors import SolverError
from sbtv.solvers.base import (
    INF,
    NLP,
    KKTResiduals,
    SolutionStatus,
    SolveResult,
    TerminationCondition,
)
from sbtv.solvers.ipopt import solve_ipopt

__all__ = ["INF", "NLP", "KKTResiduals", "SolutionStatus", "SolveResult",
           "TerminationCondition", "available_solvers", "register", "solve"]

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
    """
    if solver not in _REGISTRY:
        raise SolverError(f"unknown solver '{solver}'; available: {', '.join(available_solvers())}"
                          " (the SQP back-ends need the extras osqp/proxsuite: "
                          "pip install 'qpsolvers[osqp,proxqp]')")
    b = {"lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
    b.update(bounds or {})
    b = {k: np.asarray(v, dtype=float) for k, v in b.items()}
    if lam_g0 is not None:
        lam_g0 = sanitize_multipliers(lam_g0, b["lbg"], b["ubg"])
    if lam_x0 is not None:
        lam_x0 = sanitize_multipliers(lam_x0, b["lbx"], b["ubx"])
    return _REGISTRY[solver](nlp, np.asarray(x0, dtype=float), np.asarray(p, dtype=float), b,
                             lam_g0=lam_g0, lam_x0=lam_x0, options=options, name=solver)
