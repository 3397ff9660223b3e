"""OSQP's own object, kept between the QPs of one NLP (see :class:`OsqpDirect`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from sbtv.solvers.qp.data import QPData, QPResult, finish_result
from sbtv.solvers.qp.qpsolvers_ import OSQP_EPS
from sbtv.solvers.qp.sparsity import Pattern

OSQP_STAGES = ((1e-3, 500), (1e-5, 2000), (1e-7, 5000))
"""(eps_abs = eps_rel, iteration cap) of the direct adapter's stages: ADMM stops early at
a loose tolerance and polishing recovers the exact active-set solution; only if that
fails the residual check does ADMM go on, from where it stopped, to the next tolerance
(fewer ADMM iterations than one tight stage: docs/solver-tuning.md)."""
OSQP_RESCUE_ITER = 5000
"""Iteration cap of the direct adapter's rescue solve (adaptive rho, see OsqpDirect)."""


class OsqpDirect:
    """OSQP's own object, kept between the QPs of one SQP solve.

    qpsolvers builds a new OSQP object per call, whose conversion to CSC and setup
    (scaling, ordering, factorisation) cost far more than the ADMM iterations of a QSS
    subproblem (docs/solver-tuning.md). Here each matrix
    keeps a pattern (:class:`Pattern`: the nonzeros seen so far, plus the diagonal of
    B, which the SQP's damping changes), so that a later QP of the same shape whose
    nonzeros fit is only a numeric :meth:`osqp.OSQP.update` (OSQP keeps its ordering and
    symbolic factorisation); a nonzero outside the pattern grows it and sets the solver
    up again. The SQP passes the structural patterns (:attr:`QPData.B_pattern`,
    :attr:`QPData.A_pattern`: entries of the constraint Jacobian that are zero at one
    iterate and not at the next forced a new setup in 2 of 3 QPs otherwise). The
    SQP resets the adapter at the start of every solve (:meth:`reset`), so no solve depends
    on another; within a solve the QPs share the objects. The warm start passes primal and
    dual values; without one the iterate is reset to zero (OSQP would otherwise start from its
    previous solution). OSQP's rows are ``[A_eq; A_in; I]`` with ``l <= A d <= u`` and
    the two-sided multiplier convention of :class:`QPData` (y > 0 at an upper bound),
    so y splits into y, z and z_box unchanged.

    Known upstream issue: OSQP 1.x prints "Polishing not needed - no active set detected
    at optimal point" on stdout whatever ``verbose`` says, once per QP with no active row
    (osqp/osqp#785, open). The QSS subproblems always have equality rows, so it does not
    print there; small test problems without active rows do.
    """

    name = "osqp"
    BIG = 1e30
    """What OSQP reads as an infinite bound (its OSQP_INFTY)."""
    SETTINGS: dict[str, Any] = {
        "polishing": True, "polish_refine_iter": 10, "verbose": False,
        # check every 5 iterations (default 25): a warm-started QP often converges in fewer
        "check_termination": 5,
        # rho fixed at OSQP's default 0.1: adaptive rho solved fewer subproblems with more
        # iterations (docs/solver-tuning.md, OSQP_STAGES)
        "adaptive_rho": False, "rho": 0.1,
    }
    STAGES = OSQP_STAGES

    def __init__(self) -> None:
        import osqp  # noqa: F401  (fail here if the extra is missing)

        self._solvers: dict[tuple[int, int, int], tuple[Any, Pattern, Pattern]] = {}
        self._stage: dict[tuple[int, int, int], int] = {}  # the stage a solver is set to

    def reset(self) -> None:
        """Forget the solver objects and patterns: the next QP sets OSQP up afresh. Called
        at the start of every SQP solve, so a solve's result does not depend on what was
        solved before (a cold solve stalled after 82 iterations in a fresh process and ran
        to the iteration limit after 40 other solves of the same NLP, because ADMM's state
        and the grown patterns carried over)."""
        self._solvers.clear()
        self._stage.clear()

    def solve(self, data: QPData, warm: QPResult | None = None) -> QPResult:
        """Solve one QP (see class docstring)."""
        import osqp

        n, me, mi = data.n, data.b_eq.size, data.l_in.size
        m = me + mi
        A = np.vstack([data.A_eq, data.A_in, np.eye(n)])
        P = data.B  # read on the upper triangle only (the patterns' region)
        l = np.maximum(np.concatenate([data.b_eq, data.l_in, data.l_box]), -self.BIG)
        u = np.minimum(np.concatenate([data.b_eq, data.u_in, data.u_box]), self.BIG)
        key = (n, me, mi)
        t0 = time.perf_counter()
        entry = self._solvers.get(key)
        if entry is not None and entry[1].covers(P) and entry[2].covers(A):
            solver, pp, pa = entry
            solver.update(q=data.q, l=l, u=u, Px=pp.data(P), Ax=pa.data(A))
        else:
            if entry is None:
                bp = (np.ones((n, n), bool) if data.B_pattern is None
                      else data.B_pattern.astype(bool)) | np.eye(n, dtype=bool)
                ap = np.zeros(A.shape, bool)
                if data.A_pattern is not None:
                    ap[:m] = data.A_pattern
                upper = np.triu(np.ones((n, n), bool))
                pp, pa = Pattern(P, bp & upper, upper), Pattern(A, ap)
            else:
                pp, pa = entry[1], entry[2]
                pp.grow(P)
                pa.grow(A)
            solver = osqp.OSQP()
            eps, cap = self.STAGES[0]
            solver.setup(pp.csc(P), data.q, pa.csc(A), l, u, eps_abs=eps, eps_rel=eps,
                         max_iter=cap, **self.SETTINGS)
            self._solvers[key] = (solver, pp, pa)
            self._stage[key] = 0
        if (warm is not None and warm.d.size == n and warm.y.size == me
                and warm.z.size == mi and np.all(np.isfinite(warm.d))):
            solver.warm_start(x=warm.d, y=np.concatenate([warm.y, warm.z, warm.z_box]))
        else:
            solver.warm_start(x=np.zeros(n), y=np.zeros(m + n))
        def result(r: Any, iters: int) -> QPResult:
            x = np.asarray(r.x, float) if r.x is not None else np.full(n, np.nan)
            y = np.asarray(r.y, float) if r.y is not None else np.full(m + n, np.nan)
            solved = r.info.status_val == osqp.SolverStatus.OSQP_SOLVED
            return finish_result(data, QPResult(x, y[:me], y[me:m], y[m:], bool(solved),
                                          r.info.status, iters, 0.0))

        iters = 0
        for k, (eps, cap) in enumerate(self.STAGES):
            if self._stage[key] != k:
                solver.update_settings(eps_abs=eps, eps_rel=eps, max_iter=cap)
                self._stage[key] = k
            r = solver.solve(raise_error=False)
            iters += int(r.info.iter)
            res = result(r, iters)
            if res.ok or r.info.status_val in (osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE,
                                               osqp.SolverStatus.OSQP_DUAL_INFEASIBLE):
                break
        else:
            # rescue: adaptive rho at OSQP_EPS (the qpsolvers path's settings) for up to
            # OSQP_RESCUE_ITER iterations, on a fresh object from the last iterate. A fixed
            # rho crawls towards far-away solutions (a step reaching STEP_CAP on an
            # unbounded NLP); the rescue's answer is kept only if it is the better one
            rescue = osqp.OSQP()
            settings = {**self.SETTINGS, "adaptive_rho": True, "check_termination": 25}
            rescue.setup(pp.csc(P), data.q, pa.csc(A), l, u, eps_abs=OSQP_EPS,
                         eps_rel=OSQP_EPS, max_iter=OSQP_RESCUE_ITER, **settings)
            if np.all(np.isfinite(res.d)) and np.all(np.isfinite(res.y)):
                rescue.warm_start(x=res.d, y=np.concatenate([res.y, res.z, res.z_box]))
            r = rescue.solve(raise_error=False)
            iters += int(r.info.iter)
            again = result(r, iters)
            if again.ok or not res.usable_inexact:
                res = again
            res.iterations = iters
        res.time = time.perf_counter() - t0
        return res
