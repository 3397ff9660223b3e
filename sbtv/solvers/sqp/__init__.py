"""A line-search SQP whose QP subproblems go to OSQP, ProxSuite or any qpsolvers back-end.

Reference: Nocedal & Wright, *Numerical Optimization*, 2nd ed. (N&W), ch. 18.
Layout after scipy's trust-constr package, one module per piece of the algorithm:
:mod:`.settings` (constants, :class:`SQPSettings`, termination messages),
:mod:`.direction` (the QP, its elastic variant, the :class:`~.direction.Step` and its
:class:`~.direction.StepKind`), :mod:`.linesearch` (merit, penalty, nonmonotone reference,
backtracking with second-order correction), :mod:`.damping` (Levenberg damping),
:mod:`.report` (the iteration table), :mod:`.linalg`, and :mod:`.solver` (the loop).

Per iteration (one CasADi call evaluates f, g, grad f, J and the exact Hessian of
the Lagrangian L = f + lam_g^T g):

1. **Convexify** the Hessian for the QP (OSQP and ProxSuite need a convex QP):
   eigenvalue modification ``B = V diag(max(|w_i|, delta)) V^T`` (Greenstadt's
   absolute-value modification, N&W §3.4), delta = max(EIG_FLOOR_ABS,
   EIG_FLOOR_REL * max|w|); n is small, so a dense eigen-decomposition is cheap.
   ``hessian="bfgs"`` uses damped BFGS instead (N&W Procedure 18.2). A
   Levenberg-type term tau I is added in the first iteration and raised after every
   backtracked step (and removed again after full steps), which acts like a trust
   region on poorly curved models.
2. **QP** ``min 1/2 d^T B d + grad f^T d`` s.t. the linearised constraints and the
   bounds shifted by x, warm-started from the previous QP, and accepted at residuals
   of ``qp_forcing`` times the current KKT residual (inexact SQP). If the linearised
   constraints are inconsistent (or the back-end fails), the **elastic** QP adds
   nonnegative slacks on every row with penalty max(ELASTIC_PENALTY, nu), the merit's
   own penalty (Sl1QP, N&W §18.5), so a poor initial guess does not end the solve.
3. **Merit and penalty**: exact l1 merit phi = f + nu * ||viol(g)||_1 (N&W 18.27)
   with nu >= PENALTY_FACTOR * ||lam_QP||_inf, which makes the QP step a descent
   direction (N&W Theorem 18.2); after an elastic step nu >= the elastic penalty.
4. **Line search**: backtracking Armijo on phi with the directional derivative
   bound D = grad f^T d - nu ||viol||_1 (N&W 18.29, Algorithm 18.3), against a
   nonmonotone reference (the largest merit of the last few iterates, see
   ``SQPSettings.nonmonotone``). If the full step is rejected, a **second-order
   correction** against the Maratos effect: the minimum-norm step back onto the
   constraints active at the QP step, evaluated at x + d (N&W eq. 15.36), or
   (``soc_method="qp"``) the QP re-solved with the constraints evaluated at x + d
   (N&W §18.3).
5. Multipliers: lam <- lam + alpha (lam_QP - lam); a cold start takes least-squares
   equality multipliers.
6. Recovery: a QP that fails the accuracy check but is primal feasible with a dual
   residual <= QP_INEXACT is used as an inexact direction; otherwise the elastic QP is
   tried, and failing that an inexact elastic solution; if the line search fails, the
   iteration is repeated with more Levenberg damping (STALL_RETRIES times) before the
   solve ends as stalled; infeasibility is declared only after INFEASIBLE_STREAK accurate
   elastic steps that cannot reduce the violation, with growing damping in between.

Termination on the scaled KKT residuals of :class:`KKTResiduals`, with iteration
and time limits; an iteration table is logged at ``verbosity >= 1``.

The loop is one description of an iteration: :meth:`SQP.solve` runs :meth:`SQP.stop` and
:meth:`SQP.iterate` on an :class:`~.solver.SQPState` (the iterate, its evaluation and the
bookkeeping, updated in place), and ``SQPSettings.callback`` sees that state after every
accepted step, as scipy's trust-constr hands its state to a callback.
"""

from __future__ import annotations

from sbtv.solvers.sqp.settings import MESSAGES, SQPSettings
from sbtv.solvers.sqp.solver import SQP, make_sqp_solver

__all__ = ["MESSAGES", "SQP", "SQPSettings", "make_sqp_solver"]
