"""A line-search SQP whose QP subproblems go to OSQP, ProxSuite or any qpsolvers back-end.

Reference: Nocedal & Wright, *Numerical Optimization*, 2nd ed. (N&W), ch. 18.
Layout after scipy's trust-constr package: settings dataclass, one loop, an
iteration table with fixed columns, and a termination-message table.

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
and time limits; an iteration table is printed at ``verbosity >= 1``.
"""

from __future__ import annotations

import threading
import time
import weakref
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sbtv.errors import SolverError
from sbtv.solvers.base import (
    INF,
    NLP,
    KKTEvaluator,
    SolutionStatus,
    SolveResult,
    TerminationCondition,
)
from sbtv.solvers.qp import QP_ACCEPT, QPData, QPResult, qp_backend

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
"""Penalty on the elastic slacks (scaled units), at least the merit's nu, which then becomes
at least ELASTIC_PENALTY: the elastic QP and the merit share one penalty, as in Fletcher's
Sl1QP (N&W §18.5). With the slack penalty at 10 nu and nu updated from the elastic
multipliers (which sit at that penalty), nu grew 15-fold per elastic step: 1.4e4 to 2.5e6
in three steps and a failed QP on the warm point sbtv_50kph_mu1_05, which now converges
in 13 iterations as IPOPT does (measured here)."""
ELASTIC_SLACK_CURVATURE = 1e-2
"""Small quadratic term on the elastic slacks. It keeps the elastic QP strictly convex; at
1e-6 OSQP's ADMM hit its iteration cap on it (dual residual 7e-2, measured here), while the
linear penalty (>= 1e4) still dominates for slacks of order one."""
STEP_CAP = 1e6
"""Box on the QP step; a step that reaches it in UNBOUNDED_STREAK iterations in a row means
the problem is unbounded below."""
UNBOUNDED_STREAK = 3
DIVERGENCE = 1e12
"""|x|_inf beyond which the iterates count as diverging (scaled problems: x = O(1))."""
INFEASIBLE_STREAK = 3
"""Iterations in elastic mode with slacks left and no progress before declaring infeasible."""
INFEASIBLE_REDUCTION = 1e-6
"""Relative first-order violation reduction below which an elastic step makes no progress."""
TAU_MIN = 0.1
TAU_UP = 3.0
TAU_DOWN = 10.0
"""Levenberg-type damping tau I added to B (scaled units): started at TAU_MIN and raised
TAU_UP-fold after a backtracked step, lowered TAU_DOWN-fold (to zero) after a full one. On
the QSS straight-line problem the undamped model gave steps cut to 1/16 for tens of
iterations in low-curvature directions (measured here). On all 262 cold QSS points of the
solver comparison, (1e-4, 10) took mean 12.2 iterations and a median 1.46 times IPOPT's;
(0.1, 3) takes 10.4 and 1.18, with the warm points unchanged (4 per point median) and the
same points solved; (0.1, 10), (0.03, 3), (1, 10) and raising tau by 1/alpha were between
(ProxQP, interleaved runs, measured here). The first iteration is damped too (tau = TAU_MIN;
it had been undamped, whose first step was cut to 1/32-1/256 on most cold points): mean
cold iterations 9.1 -> 8.6 and total cold time -14 % (ProxQP) and -17 % (OSQP), warm
unchanged; a first tau of 1.0 was worse (9.7 iterations)."""
STALL_RETRIES = 3
TAU_STALL = 100.0
"""After a failed line search the iteration is retried up to STALL_RETRIES times with tau
raised TAU_STALL-fold (on QSS points, OSQP's inexact directions stalled otherwise)."""
LS_MULTIPLIER_CAP = 1e3
"""Bound on the least-squares initial multipliers (scaled units)."""
SOC_DAMPING = 1e-10
"""Relative Tikhonov damping of the minimum-norm second-order correction
(:func:`_damped_min_norm`)."""
ACTIVE_TOL = 1e-8
"""A linearised row or a variable within ACTIVE_TOL (scaled units, the QP's accuracy) of
a bound counts as active in the second-order correction."""
QP_LOOSE = 1e-3
"""Loosest QP acceptance of the inexact SQP (``SQPSettings.qp_forcing``): OSQP's first
stage tolerance (sbtv.solvers.qp.osqp_.OSQP_STAGES)."""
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
    "diverging": "iterates diverge",
}


@dataclass
class SQPSettings:
    """Settings of the SQP (each field documents its source)."""

    qp: str = "osqp"
    """QP back-end (see :func:`sbtv.solvers.qp.qp_backend`)."""
    max_iter: int = 500
    """The same iteration budget as IPOPT's here (sbtv.solvers.ipopt.DEFAULT_OPTIONS)."""
    max_time: float = 60.0
    """Wall-clock limit per solve (s)."""
    tol_primal: float = 1e-8
    """Scaled constraint violation, as IPOPT's tol on our scaled NLPs."""
    tol_stationarity: float = 1e-6
    """Scaled |grad L|_inf / max(1, |grad f|_inf)."""
    tol_complementarity: float = 1e-7
    hessian: str = "exact"
    """``exact`` (convexified, see module docstring) or ``bfgs`` (damped)."""
    soc: bool = True
    """Second-order correction against the Maratos effect."""
    soc_method: str = "least_squares"
    """``least_squares``: the minimum-norm correction on the QP's active set (N&W eq.
    15.36), one small least-squares solve; ``qp``: re-solve the QP with the constraints
    evaluated at x + d (N&W §18.3). On 88 cold QSS points the QP form was 37 % of the
    SQP's time: 129 of its 443 QPs were infeasible or ran to the iteration cap, the
    mean one took 0.98 ms against 0.24 ms for a step's QP (ProxQP, measured here)."""
    eig_floor_rel: float = EIG_FLOOR_REL
    """Relative eigenvalue floor of the convexified Hessian (see EIG_FLOOR_REL)."""
    nonmonotone: int = 8
    """Armijo reference: the largest merit (at the current penalty) of the last
    ``nonmonotone`` iterates, the nonmonotone rule of Grippo, Lampariello & Lucidi (SIAM J.
    Numer. Anal. 23, 1986) as used in SQP by Panier & Tits (1991); 1 is the monotone
    N&W Algorithm 18.3. On 88 cold QSS points the monotone search took full steps in
    61 % of the iterations, mean / p90 20 / 54 ms per point; with 8, mean 10 iterations
    and p90 25 ms, with the same points solved (ProxQP, measured here)."""
    damp_after_backtrack: bool = True
    """Raise the Levenberg damping tau after a backtracked step (see TAU_UP)."""
    inexact_first: bool = True
    """When a QP fails the accuracy check but is primal feasible with a small dual residual
    (:attr:`QPResult.usable_inexact`: ADMM stopped short), take it as the search direction
    before trying the elastic QP; an elastic QP that OSQP cannot solve either cost up to
    120 ms here. Infeasible QPs still go to elastic mode."""
    qp_forcing: float = 0.1
    """Inexact SQP: a QP solution is accepted at relative residuals of ``qp_forcing`` times
    the current (largest scaled) KKT residual, between QP_ACCEPT and QP_LOOSE (0: always
    QP_ACCEPT), a forcing term in the sense of inexact Newton methods (Dembo, Eisenstat &
    Steihaug, SIAM J. Numer. Anal. 19, 1982); the merit line search still vets every step
    and termination still needs the full tolerances. It lets OSQP's adapter stop after
    its first, loose stage far from a solution: on 131 QSS points OSQP's total time fell
    by 17 % cold and 27 % warm with 0.1 and 0.01 alike, iterations +2 %; ProxQP, which
    solves to its fixed eps anyway, is unchanged (measured here). Loosening ProxQP's own
    eps with it cost iterations (8.8 -> 9.9 cold) and was not kept."""
    jit: bool = True
    """Evaluate with compiled, disk-cached CasADi Functions (sbtv.solvers.jit); falls back
    to the interpreted ones without a C compiler."""
    verbosity: int = 0


def _merit_viol(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> float:
    """||viol(g)||_1 (lbg <= ubg: at most one side of a row is violated)."""
    return float(np.maximum(np.maximum(lbg - g, g - ubg), 0.0).sum())


class _Buffered:
    """A CasADi Function evaluated in place on preallocated numpy arrays
    (``Function.buffer``): the plain call converts every output to a DM and then to
    numpy, which took 150 of 190 us per evaluation of the QSS problem (measured here).
    Outputs must be dense; each call returns copies, so results may be kept."""

    def __init__(self, fn: ca.Function) -> None:
        self.ins = [np.zeros(fn.nnz_in(i)) for i in range(fn.n_in())]
        self.outs = [np.zeros((fn.size1_out(i), fn.size2_out(i)), order="F")
                     for i in range(fn.n_out())]
        for i in range(fn.n_out()):
            if fn.nnz_out(i) != fn.numel_out(i):
                raise ValueError(f"output {i} of {fn.name()} is not dense")
        self.buf, self.trigger = fn.buffer()
        # CasADi's stubs declare a size argument that the binding refuses (it takes the
        # size from the memoryview), hence the ignores
        for i, a in enumerate(self.ins):
            self.buf.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        for i, o in enumerate(self.outs):
            self.buf.set_res(i, memoryview(o.reshape(-1, order="F")))  # type: ignore[call-arg, arg-type]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        for a, v in zip(self.ins, args, strict=True):
            a[:] = v
        self.trigger()
        return [o.copy() for o in self.outs]


_FUNCTIONS: weakref.WeakKeyDictionary[NLP, dict[bool, tuple[ca.Function, ...]]] = (
    weakref.WeakKeyDictionary())
"""The SQP's evaluation Functions per NLP (weakly), keyed by ``jit``: built (and compiled)
once per NLP and shared by every thread."""
_FUNCTIONS_LOCK = threading.Lock()


def _sqp_functions(nlp: NLP, jit: bool) -> tuple[ca.Function, ...]:
    """``(x, p, lam) -> (f, g, grad f, jac g, hess L)`` of ``nlp``, dense, built once."""
    with _FUNCTIONS_LOCK:
        per_nlp = _FUNCTIONS.setdefault(nlp, {})
        if jit not in per_nlp:
            lam = ca.SX.sym("lam", nlp.ng)
            lag = nlp.f + ca.dot(lam, nlp.g)
            h = ca.hessian(lag, nlp.x)[0]
            dense = ca.densify
            fns: tuple[ca.Function, ...] = (
                ca.Function(f"{nlp.name}_sqp_all", [nlp.x, nlp.p, lam],
                            [dense(nlp.f), dense(nlp.g), dense(ca.gradient(nlp.f, nlp.x)),
                             dense(ca.jacobian(nlp.g, nlp.x)), dense(h)]),
            )
            if jit:
                from sbtv.solvers.jit import compiled_many

                fns = tuple(compiled_many(list(fns)))
            per_nlp[jit] = fns
        return per_nlp[jit]


@dataclass
class _Workspace:
    """What one thread keeps per NLP between SQP solves: QP back-ends by name and
    evaluation buffers by ``jit``."""

    backends: dict[str, Any] = field(default_factory=dict)
    buffers: dict[bool, tuple[_Buffered, ...]] = field(default_factory=dict)


_THREAD = threading.local()
"""``_THREAD.workspaces``: this thread's :class:`_Workspace` per NLP (weakly keyed)."""


def _thread_workspace(nlp: NLP) -> _Workspace:
    """This thread's workspace for ``nlp`` (created on first use)."""
    spaces = getattr(_THREAD, "workspaces", None)
    if spaces is None:
        spaces = _THREAD.workspaces = weakref.WeakKeyDictionary()
    if nlp not in spaces:
        spaces[nlp] = _Workspace()
    return spaces[nlp]


class SQP:
    """The SQP solver bound to one NLP (functions built once)."""

    def __init__(self, nlp: NLP, settings: SQPSettings) -> None:
        self.nlp = nlp
        self.s = settings
        ws = _thread_workspace(nlp)
        # the back-end lives with the NLP and the thread: adapters that keep solver objects
        # (OSQP's) reuse them across solves of the same NLP, and those objects are not safe
        # to share between threads (a Dask worker may run several)
        if settings.qp not in ws.backends:
            ws.backends[settings.qp] = qp_backend(settings.qp)
        self.backend = ws.backends[settings.qp]
        self.jac_pattern = nlp.jacobian_pattern()
        # evaluation buffers are per thread too: threads sharing them overwrite each other's
        # inputs between writing and evaluating
        if settings.jit not in ws.buffers:
            ws.buffers[settings.jit] = tuple(_Buffered(f) for f in
                                             _sqp_functions(nlp, settings.jit))
        (self.f_all,) = ws.buffers[settings.jit]

    # ------------------------------------------------------------------ pieces
    @staticmethod
    def convexify(h: np.ndarray, floor_rel: float = EIG_FLOOR_REL) -> np.ndarray:
        """Eigenvalue modification B = V diag(max(|w|, delta)) V^T (``h`` symmetric, as
        CasADi's Hessian is; only its lower triangle is read)."""
        w, v = np.linalg.eigh(h)  # 13 us against scipy.linalg.eigh's 27 at n = 19 here
        delta = max(EIG_FLOOR_ABS, floor_rel * float(np.max(np.abs(w), initial=0.0)))
        return (v * np.maximum(np.abs(w), delta)) @ v.T

    @staticmethod
    def _rows(b: dict[str, np.ndarray], pattern: np.ndarray) -> dict[str, np.ndarray]:
        """Per-solve row bookkeeping of the QP: equality rows (lbg == ubg), inequality
        rows (one finite side at least), their bounds with +-inf for missing ones, and
        the variable bounds likewise."""
        lbg, ubg = b["lbg"], b["ubg"]
        eq = lbg == ubg
        inq = ~eq & ((lbg > -INF) | (ubg < INF))
        return {"eq": eq, "inq": inq, "b_eq": lbg[eq],
                "A_pattern": np.vstack([pattern[eq], pattern[inq]]),
                "l_in": np.where(lbg[inq] > -INF, lbg[inq], -np.inf),
                "u_in": np.where(ubg[inq] < INF, ubg[inq], np.inf),
                "lbx": np.where(b["lbx"] > -INF, b["lbx"], -np.inf),
                "ubx": np.where(b["ubx"] < INF, b["ubx"], np.inf)}

    @staticmethod
    def _qp_data(B: np.ndarray, gf: np.ndarray, g: np.ndarray, J: np.ndarray,
                 x: np.ndarray, rows: dict[str, np.ndarray]) -> QPData:
        """The QP at x: constraints linearised, bounds shifted by x, step box STEP_CAP."""
        eq, inq = rows["eq"], rows["inq"]
        gi = g[inq]
        return QPData(B=B, q=gf, A_eq=J[eq], b_eq=rows["b_eq"] - g[eq], A_in=J[inq],
                      l_in=rows["l_in"] - gi, u_in=rows["u_in"] - gi,
                      l_box=np.maximum(rows["lbx"] - x, -STEP_CAP),
                      u_box=np.minimum(rows["ubx"] - x, STEP_CAP),
                      A_pattern=rows["A_pattern"])

    def _elastic(self, data: QPData, nu: float) -> QPResult:
        """Sl1QP: slacks v, w >= 0 on every row, penalty rho * sum(v + w)."""
        n, me, mi = data.n, data.b_eq.size, data.l_in.size
        m = me + mi
        rho = max(ELASTIC_PENALTY, nu)
        B = np.zeros((n + 2 * m, n + 2 * m))
        B[:n, :n] = data.B
        B[n:, n:] = np.eye(2 * m) * ELASTIC_SLACK_CURVATURE
        q = np.concatenate([data.q, np.full(2 * m, rho)])
        eye = np.eye(m)
        Aeq = np.hstack([data.A_eq, eye[:me], -eye[:me]]) if me else np.zeros((0, n + 2 * m))
        Ain = np.hstack([data.A_in, eye[me:], -eye[me:]]) if mi else np.zeros((0, n + 2 * m))
        bp = np.zeros((n + 2 * m, n + 2 * m), bool)
        bp[:n, :n] = True if data.B_pattern is None else data.B_pattern
        ap = None
        if data.A_pattern is not None:
            ap = np.hstack([data.A_pattern, np.eye(m, dtype=bool), np.eye(m, dtype=bool)])
        el = QPData(B=B, q=q, A_eq=Aeq, b_eq=data.b_eq, A_in=Ain, l_in=data.l_in,
                    u_in=data.u_in, l_box=np.concatenate([data.l_box, np.zeros(2 * m)]),
                    u_box=np.concatenate([data.u_box, np.full(2 * m, np.inf)]),
                    B_pattern=bp | np.eye(n + 2 * m, dtype=bool), A_pattern=ap,
                    accept=data.accept)
        res = self.backend.solve(el)
        out = QPResult(d=res.d[:n], y=res.y, z=res.z, z_box=res.z_box[:n], found=res.found,
                       status=res.status, iterations=res.iterations, time=res.time,
                       primal_residual=res.primal_residual, dual_residual=res.dual_residual,
                       extras={"elastic": True})
        return out

    # ------------------------------------------------------------------ main loop
    def solve(self, x0: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
              lam_g0: np.ndarray | None, lam_x0: np.ndarray | None, name: str) -> SolveResult:
        """Run the SQP from ``x0`` (see module docstring)."""
        s = self.s
        t_start = time.perf_counter()
        nx, ng = self.nlp.nx, self.nlp.ng
        lbx, ubx, lbg, ubg = b["lbx"], b["ubx"], b["lbg"], b["ubg"]
        x = np.clip(np.asarray(x0, float), lbx, ubx)
        lam_g = np.zeros(ng) if lam_g0 is None else np.asarray(lam_g0, float).copy()
        lam_x = np.zeros(nx) if lam_x0 is None else np.asarray(lam_x0, float).copy()
        if lam_g0 is None and ng:
            lam_g = self._least_squares_multipliers(x, p, b)
        f, g, gf, J, H = self._eval_all(x, p, lam_g)
        nu = 1.0
        B_bfgs = np.eye(nx)
        warm: QPResult | None = None
        log: list[dict[str, float]] = []
        cap_streak = infeas_streak = stall_retries = 0
        tau = TAU_MIN  # the first model is damped (see TAU_MIN)
        hist: list[tuple[float, float]] = []
        kkt_of = KKTEvaluator(b["lbx"], b["ubx"], b["lbg"], b["ubg"])
        rows = self._rows(b, self.jac_pattern)
        no_ub, no_lb = ubx >= INF, lbx <= -INF
        eq, inq = rows["eq"], rows["inq"]
        term = TerminationCondition.ITERATION_LIMIT
        key = "iteration_limit"
        it = 0
        if s.verbosity >= 1:
            print(f"{'iter':>4} {'objective':>14} {'primal':>9} {'stat':>9} {'compl':>9} "
                  f"{'alpha':>8} {'penalty':>9} {'qp it':>6}  flags")
        for it in range(s.max_iter + 1):
            kkt = kkt_of(x, g, gf, J, lam_g, lam_x)
            if (kkt.primal <= s.tol_primal and kkt.stationarity <= s.tol_stationarity
                    and kkt.complementarity <= s.tol_complementarity):
                term, key = TerminationCondition.CONVERGED, "converged"
                break
            if it == s.max_iter:
                break
            if time.perf_counter() - t_start > s.max_time:
                term, key = TerminationCondition.TIME_LIMIT, "time_limit"
                break
            B = self.convexify(H, s.eig_floor_rel) if s.hessian == "exact" else B_bfgs
            if tau > 0:
                B = B + tau * np.eye(nx)
            data = self._qp_data(B, gf, g, J, x, rows)
            if s.qp_forcing > 0:
                data.accept = min(QP_LOOSE, max(QP_ACCEPT, s.qp_forcing * max(
                    kkt.primal, kkt.stationarity, kkt.complementarity)))
            qp = self.backend.solve(data, warm)
            flags = ""
            if not qp.ok:
                first = qp
                if s.inexact_first and first.usable_inexact:
                    qp, flags = first, "i"
                else:
                    qp = self._elastic(data, nu)
                    flags += "e"
                if not qp.ok and "i" not in flags:
                    # an inexact but primal-feasible direction is still worth a line search
                    for cand, flag in ((first, "i"), (qp, "i")):
                        if cand.usable_inexact:
                            qp, flags = cand, flags.replace("e", "") + flag
                            break
                    else:
                        term, key = TerminationCondition.NUMERICAL_ERROR, "numerical_error"
                        break
            warm = qp if "e" not in flags and "i" not in flags else None
            d = qp.d
            lam_qp = np.zeros(ng)
            lam_qp[eq] = qp.y
            lam_qp[inq] = qp.z
            lamx_qp = qp.z_box.copy()  # a multiplier on the step cap is no bound's
            lamx_qp[np.where(lamx_qp > 0, no_ub, no_lb)] = 0.0
            # step-cap bookkeeping: an unbounded objective drives d to the cap
            d_max = float(np.abs(d).max(initial=0.0))
            capped = d_max >= 0.999 * STEP_CAP
            cap_streak = cap_streak + 1 if capped else 0
            if cap_streak >= UNBOUNDED_STREAK:
                term, key = TerminationCondition.UNBOUNDED, "unbounded"
                break
            # penalty (N&W Thm 18.2) and merit
            if "e" in flags:
                # Sl1QP: the merit takes the elastic QP's own penalty (its multipliers are
                # bounded by it and carry no information on nu)
                nu = max(nu, ELASTIC_PENALTY)
            else:
                nu = max(nu, PENALTY_FACTOR * float(np.max(np.abs(lam_qp), initial=0.0)))
            viol0 = _merit_viol(g, lbg, ubg)
            phi0 = f + nu * viol0
            hist.append((f, viol0))
            del hist[:-s.nonmonotone]
            phi_ref = max(fj + nu * vj for fj, vj in hist)
            # directional derivative of the l1 merit along d (N&W 18.29), with the
            # violation the linearisation keeps (nonzero only for an elastic step)
            reduction = viol0 - _merit_viol(g + J @ d, lbg, ubg)
            dd = float(gf @ d) - nu * reduction
            alpha, accepted, x_new = 1.0, False, x
            # trial points are evaluated with derivatives and the multipliers they would
            # get (lam + alpha (lam_QP - lam)): the accepted one's evaluation is the next
            # iteration's, which saves a separate f, g evaluation (38 of 46 us here)
            new_ev = None
            if d_max <= 1e-14 * max(1.0, float(np.abs(x).max())):
                accepted, x_new = True, x  # zero step: only the multipliers move
            while not accepted and alpha >= MIN_STEP:
                xt = np.clip(x + alpha * d, lbx, ubx)
                ev = self._eval_all(xt, p, lam_g + alpha * (lam_qp - lam_g))
                phit = ev[0] + nu * _merit_viol(ev[1], lbg, ubg)
                if phit <= phi_ref + ARMIJO * alpha * min(dd, 0.0) or (
                        dd > -1e-14 and phit <= phi0 + 1e-14 * max(1.0, abs(phi0))):
                    accepted, x_new, new_ev = True, xt, ev
                    break
                if alpha == 1.0 and s.soc and ng:
                    gt = ev[1]
                    if s.soc_method == "qp":
                        xs = self._second_order_correction(data, eq, inq, d, gt, g, J, x, b,
                                                           warm)
                    else:
                        xs = self._soc_least_squares(g + J @ d, eq, inq, d, gt, J, x, b)
                    if xs is not None:
                        evs = self._eval_all(xs, p, lam_qp)
                        if evs[0] + nu * _merit_viol(evs[1], lbg, ubg) <= (
                                phi_ref + ARMIJO * min(dd, 0.0)):
                            accepted, x_new, new_ev = True, xs, evs
                            flags += "s"
                            break
                alpha *= BACKTRACK
            if not accepted:
                # recovery: more model curvature (a shorter, better-conditioned step) and
                # the same iteration again, before giving up as stalled
                stall_retries += 1
                if stall_retries > STALL_RETRIES:
                    term, key = TerminationCondition.STALLED, "stalled"
                    break
                tau = max(TAU_MIN, tau) * TAU_STALL
                warm = None
                continue
            stall_retries = 0
            # a stationary point of the violation: even the elastic QP cannot reduce it
            if ("e" in flags and "i" not in flags and viol0 > s.tol_primal
                    and reduction <= INFEASIBLE_REDUCTION * max(1.0, viol0)):
                infeas_streak += 1
                tau = max(TAU_MIN, tau) * TAU_STALL  # look further before concluding
            else:
                infeas_streak = 0
            # Levenberg-type damping of the model: short steps -> more curvature
            if alpha < 1.0 and s.damp_after_backtrack:
                tau = max(TAU_MIN, tau * TAU_UP)
            else:
                tau = tau / TAU_DOWN if tau > TAU_MIN else 0.0
            step = x_new - x
            lam_g = lam_g + alpha * (lam_qp - lam_g)
            lam_x = lam_x + alpha * (lamx_qp - lam_x)
            gl_old = None
            if s.hessian == "bfgs":
                gl_old = gf + J.T @ lam_g
            x = x_new
            f, g, gf, J, H = new_ev if new_ev is not None else self._eval_all(x, p, lam_g)
            if s.hessian == "bfgs" and gl_old is not None:
                B_bfgs = _damped_bfgs(B_bfgs, step, gf + J.T @ lam_g - gl_old)
            row = {"iter": it, "f": f, "primal": kkt.primal, "stationarity": kkt.stationarity,
                   "complementarity": kkt.complementarity, "alpha": alpha, "penalty": nu,
                   "qp_iterations": qp.iterations, "qp_time": qp.time,
                   "soc": float("s" in flags), "elastic": float("e" in flags)}
            log.append(row)
            if s.verbosity >= 1:
                print(f"{it:4d} {f:14.7e} {kkt.primal:9.2e} {kkt.stationarity:9.2e} "
                      f"{kkt.complementarity:9.2e} {alpha:8.2e} {nu:9.2e} {qp.iterations:6d}"
                      f"  {flags}")
            if infeas_streak >= INFEASIBLE_STREAK:
                term, key = TerminationCondition.INFEASIBLE, "infeasible"
                break
            if not float(np.abs(x).max()) <= DIVERGENCE:  # also catches nan
                term, key = TerminationCondition.UNBOUNDED, "diverging"
                break
        kkt = kkt_of(x, g, gf, J, lam_g, lam_x)
        if term is TerminationCondition.CONVERGED:
            status = SolutionStatus.OPTIMAL
        elif term in (TerminationCondition.INFEASIBLE,):
            status = SolutionStatus.INFEASIBLE
        elif term is TerminationCondition.UNBOUNDED:
            status = SolutionStatus.NO_SOLUTION
        else:
            status = (SolutionStatus.FEASIBLE if kkt.primal <= s.tol_primal
                      else SolutionStatus.INFEASIBLE)
        return SolveResult(solver=name, x=x, lam_g=lam_g, lam_x=lam_x, f=float(f),
                           termination=term, status=status, iterations=it, build_time=0.0,
                           solve_time=time.perf_counter() - t_start, kkt=kkt,
                           message=MESSAGES[key], log=log)

    def _least_squares_multipliers(self, x: np.ndarray, p: np.ndarray,
                                   b: dict[str, np.ndarray]) -> np.ndarray:
        """Initial equality multipliers min ||grad f + J_eq^T lam|| (a cold start with
        lam = 0 gives the Hessian of f alone, which is zero for a linear objective),
        through the damped Gram solve of the second-order correction."""
        _, _, gf, J, _ = self._eval_all(x, p, np.zeros(self.nlp.ng))
        lam = np.zeros(self.nlp.ng)
        eq = b["lbg"] == b["ubg"]
        if eq.any():
            sol = _damped_min_norm(J[eq].T, -gf)
            lam[eq] = np.clip(sol, -LS_MULTIPLIER_CAP, LS_MULTIPLIER_CAP)
        return lam

    @staticmethod
    def _soc_least_squares(g_lin: np.ndarray, eq: np.ndarray, inq: np.ndarray,
                           d: np.ndarray, g_trial: np.ndarray, J: np.ndarray, x: np.ndarray,
                           b: dict[str, np.ndarray]) -> np.ndarray | None:
        """Minimum-norm second-order correction (N&W eq. 15.36): ``d_s`` solves
        ``J_A d_s = -c_A(x + d)`` in the least-squares sense over the free variables, with
        A the equality rows and the inequality rows active at the QP step (their
        linearisation ``g_lin = g + J d`` within ACTIVE_TOL of a bound); the variables at a
        bound after the step stay fixed. Activity is read off the primal values: the QP
        back-ends' multipliers of inactive rows are small but not zero, and counting those
        rows made the system overdetermined (on 131 cold QSS points 17 of 297 corrections
        were accepted that way, measured here)."""
        lbg, ubg = b["lbg"], b["ubg"]
        up = inq & (g_lin >= ubg - ACTIVE_TOL)
        lo = inq & ~up & (g_lin <= lbg + ACTIVE_TOL)
        rows = np.flatnonzero(eq | up | lo)
        if rows.size == 0:
            return None
        target = np.where(up, ubg, lbg)[rows]
        xd = x + d
        free = np.flatnonzero((xd > b["lbx"] + ACTIVE_TOL) & (xd < b["ubx"] - ACTIVE_TOL))
        if free.size == 0:
            return None
        ds = np.zeros_like(d)
        ds[free] = _damped_min_norm(J[np.ix_(rows, free)], -(g_trial[rows] - target))
        return np.clip(xd + ds, b["lbx"], b["ubx"])

    def _second_order_correction(self, data: QPData, eq: np.ndarray, inq: np.ndarray,
                                 d: np.ndarray, g_trial: np.ndarray, g: np.ndarray,
                                 J: np.ndarray, x: np.ndarray, b: dict[str, np.ndarray],
                                 warm: QPResult | None) -> np.ndarray | None:
        """Re-solve the QP with the constraints evaluated at x + d (N&W §18.3)."""
        shift = g_trial - J @ d  # linearisation through (x + d, g(x + d))
        lbg, ubg = b["lbg"], b["ubg"]
        soc = QPData(B=data.B, q=data.q, A_eq=data.A_eq, b_eq=lbg[eq] - shift[eq],
                     A_in=data.A_in,
                     l_in=np.where(lbg[inq] > -INF, lbg[inq] - shift[inq], -np.inf),
                     u_in=np.where(ubg[inq] < INF, ubg[inq] - shift[inq], np.inf),
                     l_box=data.l_box, u_box=data.u_box)
        res = self.backend.solve(soc, warm)
        if not res.ok:
            return None
        return np.clip(x + res.d, b["lbx"], b["ubx"])

    def _eval_all(self, x: np.ndarray, p: np.ndarray, lam: np.ndarray
                  ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        f, g, gf, J, H = self.f_all(x, p, lam)
        return float(f[0, 0]), g.ravel(), gf.ravel(), J, H


def _damped_min_norm(a: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The least-squares, minimum-norm solution of ``a s = r`` with Tikhonov damping
    SOC_DAMPING * (1 + largest diagonal of the Gram matrix), through the smaller of the two
    Gram systems: ``s = a^T (a a^T + eps I)^-1 r`` or ``(a^T a + eps I)^-1 a^T r``. The
    damping keeps nearly dependent rows from producing a huge correction. Inside the SQP
    this took 44 us per correction against 110 us for ``scipy.linalg.lstsq`` (gelsy, whose
    wrapper adds a LAPACK workspace query), line-profiled on 131 cold QSS points here."""
    m, n = a.shape
    gram = a @ a.T if m <= n else a.T @ a
    diag = gram.reshape(-1)[::gram.shape[0] + 1]  # a view: matmul results are contiguous
    diag += SOC_DAMPING * (1.0 + float(diag.max()))
    if m <= n:
        return a.T @ np.linalg.solve(gram, r)
    return np.linalg.solve(gram, a.T @ r)


def _damped_bfgs(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Powell-damped BFGS update (N&W Procedure 18.2); keeps B positive definite."""
    bs = B @ s
    sbs = float(s @ bs)
    if sbs <= 1e-16:
        return B
    sy = float(s @ y)
    theta = 1.0 if sy >= BFGS_DAMPING * sbs else (1 - BFGS_DAMPING) * sbs / (sbs - sy)
    r = theta * y + (1 - theta) * bs
    return B - np.outer(bs, bs) / sbs + np.outer(r, r) / float(s @ r)


def make_sqp_solver(qp: str) -> Any:
    """A registry entry ``solve(nlp, x0, p, bounds, ...)`` for the SQP with back-end ``qp``."""

    def solve_sqp(nlp: NLP, x0: np.ndarray, p: np.ndarray, bounds: dict[str, np.ndarray],
                  lam_g0: np.ndarray | None = None, lam_x0: np.ndarray | None = None,
                  options: dict[str, Any] | None = None, name: str = f"sqp-{qp}"
                  ) -> SolveResult:
        opts = dict(options or {})
        unknown = set(opts) - set(SQPSettings.__dataclass_fields__)
        if unknown:
            raise SolverError(f"unknown SQP options {sorted(unknown)}; known: "
                              f"{sorted(SQPSettings.__dataclass_fields__)}")
        settings = SQPSettings(qp=qp, **{k: v for k, v in opts.items() if k != "qp"})
        t0 = time.perf_counter()
        solver = SQP(nlp, settings)
        build = time.perf_counter() - t0
        res = solver.solve(x0, p, bounds, lam_g0, lam_x0, name)
        res.build_time = build
        return res

    return solve_sqp
