"""Constants and settings of the SQP (:mod:`sbtv.solvers.sqp`).

Each constant states its meaning and source; the measurements behind the tuned values
are in ``docs/solver-tuning.md`` (by constant name).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sbtv.solvers.base import TerminationCondition

EIG_FLOOR_ABS = 1e-10
"""Smallest eigenvalue of the convexified Hessian (absolute)."""
EIG_FLOOR_REL = 1e-6
"""Smallest eigenvalue of the convexified Hessian relative to its largest |w|."""
ARMIJO = 1e-4
"""eta of the sufficient-decrease condition, N&W Algorithm 18.3."""
BACKTRACK = 0.5
"""tau, step reduction factor of the backtracking line search."""
MIN_STEP = 1e-10
"""Smallest step length before the line search gives up (stalled)."""
PENALTY_FACTOR = 1.5
"""nu >= PENALTY_FACTOR * ||lam_QP||_inf (> 1 as N&W Theorem 18.2 requires)."""
ELASTIC_PENALTY = 1e4
"""Penalty on the elastic slacks (scaled units) and the merit's least nu after an elastic
step: one penalty for the elastic QP and the merit, as in Fletcher's Sl1QP (N&W §18.5)."""
ELASTIC_SLACK_CURVATURE = 1e-2
"""Quadratic term on the elastic slacks: keeps the elastic QP strictly convex (OSQP needs
it) while the linear penalty dominates for slacks of order one."""
STEP_CAP = 1e6
"""Smallest box on the QP step (scaled units; it grows with |x|, see
:func:`sbtv.solvers.sqp.direction.step_cap`)."""
UNBOUNDED_STREAK = 3
"""Capped steps in a row, each lowering the objective, that declare it unbounded below."""
DIVERGENCE = 1e12
"""|x|_inf beyond which the iterates count as diverging (scaled problems: x = O(1))."""
INFEASIBLE_STREAK = 3
"""Iterations in elastic mode with slacks left and no progress before declaring infeasible."""
INFEASIBLE_REDUCTION = 1e-6
"""Relative first-order violation reduction below which an elastic step makes no progress."""
PENALTY_RAISE = 10.0
"""Factor on nu when the SQP stalls (or would declare infeasibility) at a point from which
a pure feasibility step still reduces the violation."""
BUDGET_AFTER = 3
"""Iterations after which the solve's time limit is set from their mean cost."""
BUDGET_ITERATIONS = 60.0
"""Time limit of a solve: this many times the mean CPU cost (this thread's) of its first
BUDGET_AFTER iterations (at most ``SQPSettings.max_time``), so that a failing solve costs a
bounded multiple of a converging one (converged QSS solves take 5-15 iterations); an OSQP
failure took 1-9.5 s where IPOPT fails in 6-66 ms. CPU time, not wall time: on a loaded
machine a 0.13 s pause of the process during a textbook solve (HS 26 by sqp-quadprog, the
full suite on two workers) ended it "infeasible"."""
MIN_BUDGET = 0.05
"""Smallest scaled time limit (s of CPU): the first iterations include one-off set-up
work."""
PROGRESS_FACTOR = 0.1
"""Stall detection: the solve ends (``no_progress``) when the best KKT residual has not
fallen below PROGRESS_FACTOR times its value ``SQPSettings.progress_window`` iterations
earlier."""
MAX_PENALTY_RAISES = 6
"""Penalty raises per solve before infeasibility (or the stall) is accepted."""
TAU_MIN = 0.1
"""First and smallest nonzero Levenberg damping tau I added to B (scaled units)."""
TAU_UP = 3.0
"""Factor on tau after a backtracked step."""
TAU_DOWN = 10.0
"""Divisor of tau after a full step (tau drops to zero below TAU_MIN)."""
STALL_RETRIES = 3
"""Retries of an iteration whose line search failed, before the solve ends as stalled."""
TAU_STALL = 100.0
"""Factor on tau for such a retry (and while an elastic step makes no progress)."""
LS_MULTIPLIER_CAP = 1e3
"""Bound on the least-squares initial multipliers (scaled units)."""
SOC_DAMPING = 1e-10
"""Relative Tikhonov damping of the minimum-norm second-order correction
(:func:`sbtv.solvers.sqp.linalg.damped_min_norm`)."""
ACTIVE_TOL = 1e-8
"""A linearised row or a variable within ACTIVE_TOL (scaled units, the QP's accuracy) of
a bound counts as active in the second-order correction."""
QP_LOOSE = 1e-3
"""Loosest QP acceptance of the inexact SQP (``SQPSettings.qp_forcing``): OSQP's first
stage tolerance (:data:`sbtv.solvers.qp.osqp_.OSQP_STAGES`)."""
WATCHDOG_STEPS = 3
"""Iterations the watchdog (:class:`sbtv.solvers.sqp.solver.Watch`) lets a relaxed step
have to reach its sufficient decrease, after which the solve goes back to the point before
it: t = 1 + WATCHDOG_STEPS of N&W Algorithm 15.2 (after Chamberlain, Powell, Lemarechal &
Pedersen, Math. Prog. Study 16, 1982). On the stress seeds 6201-6203 and 6301-6308, with
the watchdog on at every backtracked step, three solved one warm start more than two or
five (docs/solver-tuning.md)."""
BFGS_DAMPING = 0.2
"""Powell's damping threshold (N&W Procedure 18.2)."""

MESSAGES = {
    "converged": "KKT residuals below tolerance",
    "iteration_limit": "iteration limit reached",
    "time_limit": "time limit reached",
    "infeasible": "converged to a stationary point of the constraint violation",
    "unbounded": "the QP step keeps reaching its cap: objective unbounded below",
    "stalled": "line search could not reduce the merit function",
    "numerical_error": "QP subproblem failed even in elastic mode",
    "diverging": "iterates diverge: the objective looks unbounded below",
    "no_progress": "no progress: the best KKT residual fell less than tenfold in the last "
                   "progress_window iterations",
    "callback": "stopped by the callback",
}
"""Termination messages by termination key (after scipy's ``TERMINATION_MESSAGES``)."""

TERMINATIONS: dict[str, TerminationCondition] = {
    "converged": TerminationCondition.CONVERGED,
    "iteration_limit": TerminationCondition.ITERATION_LIMIT,
    "time_limit": TerminationCondition.TIME_LIMIT,
    "no_progress": TerminationCondition.STALLED,
    "stalled": TerminationCondition.STALLED,
    "numerical_error": TerminationCondition.NUMERICAL_ERROR,
    "unbounded": TerminationCondition.UNBOUNDED,
    "diverging": TerminationCondition.UNBOUNDED,
    "infeasible": TerminationCondition.INFEASIBLE,
    "callback": TerminationCondition.ITERATION_LIMIT,
}
"""The termination condition of each termination key (:data:`MESSAGES`); a callback's stop
counts as a user-set iteration limit."""


@dataclass
class SQPSettings:
    """Settings of the SQP (each field documents its source)."""

    qp: str = "osqp"
    """QP back-end (see :func:`sbtv.solvers.qp.qp_backend`)."""
    max_iter: int = 500
    """The same iteration budget as IPOPT's here (sbtv.solvers.ipopt.DEFAULT_OPTIONS)."""
    max_time: float = 60.0
    """Wall-clock limit per solve (s); within it, a CPU-time limit scaled to the problem
    (see BUDGET_ITERATIONS)."""
    progress_window: int = 30
    """Stall detection window in iterations (see PROGRESS_FACTOR; 0 switches it off)."""
    tol_primal: float = 1e-8
    """Scaled constraint violation, as IPOPT's tol on our scaled NLPs."""
    tol_stationarity: float = 1e-6
    """Scaled |grad L|_inf / max(1, |grad f|_inf)."""
    tol_complementarity: float = 1e-7
    """Largest |multiplier| x distance to its bound (scaled)."""
    hessian: str = "exact"
    """``exact`` (convexified, see :func:`sbtv.solvers.sqp.linalg.convexify`) or ``bfgs``
    (damped)."""
    soc: bool = True
    """Second-order correction against the Maratos effect."""
    soc_method: str = "least_squares"
    """``least_squares``: the minimum-norm correction on the QP's active set (N&W eq.
    15.36), one small least-squares solve; ``qp``: re-solve the QP with the constraints
    evaluated at x + d (N&W §18.3), slower here (docs/solver-tuning.md)."""
    eig_floor_rel: float = EIG_FLOOR_REL
    """Relative eigenvalue floor of the convexified Hessian (see EIG_FLOOR_REL)."""
    nonmonotone: int = 8
    """Armijo reference: the largest merit (at the current penalty) of the last
    ``nonmonotone`` iterates, the nonmonotone rule of Grippo, Lampariello & Lucidi (SIAM J.
    Numer. Anal. 23, 1986) as used in SQP by Panier & Tits (1991); 1 is the monotone
    N&W Algorithm 18.3."""
    watchdog: bool = True
    """Nonmonotone watchdog (N&W §15.6, Algorithm 15.2), switched on when the progress
    window first runs out (the window then starts again; the solve ends ``no_progress`` at
    its second end): an exact step whose predicted merit decrease is mostly the objective's
    (``grad f^T d < -nu reduction``) and which the line search backtracked is taken whole,
    and the solve accepts where the next WATCHDOG_STEPS iterations lead if one of them
    reaches the sufficient decrease the full step had to give, else goes back to the point
    before it and takes the backtracked step. Against the Maratos effect on a curved active
    boundary, where the second-order correction is not enough: max-a_y points of the
    ``tight`` preset crept along it with steps of 1e-2 until the progress window ended the
    solve, where IPOPT converges in five iterations. Only after a stall, so that a solve
    that progresses takes the same iterations as without it, and as the lean path's
    (docs/solver-tuning.md: on at every backtracked step, it lost a point of an envelope and
    sent 69 of 580 solves from the lean path to this one)."""
    damp_after_backtrack: bool = True
    """Raise the Levenberg damping tau after a backtracked step (see TAU_UP)."""
    inexact_first: bool = True
    """When a QP fails the accuracy check but is primal feasible with a small dual residual
    (:attr:`sbtv.solvers.qp.QPResult.usable_inexact`: ADMM stopped short), take it as the
    search direction before trying the elastic QP. Infeasible QPs still go to elastic
    mode."""
    qp_forcing: float = 0.1
    """Inexact SQP: a QP solution is accepted at relative residuals of ``qp_forcing`` times
    the current (largest scaled) KKT residual, between QP_ACCEPT and QP_LOOSE (0: always
    QP_ACCEPT), a forcing term in the sense of inexact Newton methods (Dembo, Eisenstat &
    Steihaug, SIAM J. Numer. Anal. 19, 1982); the merit line search still vets every step
    and termination still needs the full tolerances."""
    jit: bool = True
    """Evaluate with compiled, disk-cached CasADi Functions (sbtv.solvers.jit); falls back
    to the interpreted ones without a C compiler."""
    lean: bool = True
    """With the ``daqp`` back-end, the exact Hessian and compiled Functions: try the
    compiled lean path first (:mod:`sbtv.solvers.sqp.lean`), the Python SQP after it for
    anything it does not finish (no verbosity, no callback; ``SBTV_SQP_LEAN=0`` in the
    environment switches it off everywhere)."""
    verbosity: int = 0
    """1: log an iteration table (logger ``sbtv.solvers.sqp``, level INFO)."""
    callback: Callable[[Any], bool] | None = None
    """Called with the :class:`sbtv.solvers.sqp.solver.SQPState` after every accepted step
    (scipy's trust-constr ``callback(intermediate_result)``); a true return ends the solve
    with the message "stopped by the callback"."""
