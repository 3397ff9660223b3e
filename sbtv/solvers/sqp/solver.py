"""The SQP solver object and its loop (the algorithm: :mod:`sbtv.solvers.sqp`)."""

from __future__ import annotations

import copy
import threading
import time
import weakref
from dataclasses import dataclass, field, replace
from typing import Any

import casadi as ca
import numpy as np

from sbtv.buffered import in_place
from sbtv.errors import SolverError
from sbtv.solvers.base import (
    NLP,
    KKTEvaluator,
    KKTResiduals,
    SolutionStatus,
    SolveResult,
    TerminationCondition,
)
from sbtv.solvers.qp import QP_ACCEPT, QPResult, qp_backend, reset_backend
from sbtv.solvers.sqp.damping import Damping
from sbtv.solvers.sqp.direction import (
    QPRows,
    Step,
    StepKind,
    choose_step,
    step_cap,
    violation_reduction,
)
from sbtv.solvers.sqp.linalg import (
    convexify,
    damped_bfgs,
    damped_min_norm,
    merit_violation,
)
from sbtv.solvers.sqp.linesearch import (
    Evaluation,
    LineSearchResult,
    NonmonotoneReference,
    Penalty,
    directional_derivative,
    line_search,
    soc_least_squares,
    soc_qp,
)
from sbtv.solvers.sqp.report import IterationReport
from sbtv.solvers.sqp.settings import (
    ARMIJO,
    BUDGET_AFTER,
    BUDGET_ITERATIONS,
    DIVERGENCE,
    INFEASIBLE_REDUCTION,
    INFEASIBLE_STREAK,
    LS_MULTIPLIER_CAP,
    MAX_PENALTY_RAISES,
    MESSAGES,
    MIN_BUDGET,
    PENALTY_RAISE,
    PROGRESS_FACTOR,
    QP_LOOSE,
    STALL_RETRIES,
    TERMINATIONS,
    UNBOUNDED_STREAK,
    WATCHDOG_STEPS,
    SQPSettings,
)

_FUNCTIONS: weakref.WeakKeyDictionary[NLP, dict[bool, tuple[ca.Function, ...]]] = (
    weakref.WeakKeyDictionary())
"""The SQP's evaluation Functions per NLP (weakly), keyed by ``jit``: built (and compiled)
once per NLP and shared by every thread."""
_FUNCTIONS_LOCK = threading.Lock()


def _sqp_functions(nlp: NLP, jit: bool) -> tuple[ca.Function, ...]:
    """``(x, p, lam) -> (f, g, grad f, jac g, hess L)`` and ``(x, p) -> (f, g)`` (the line
    search's trial points) of ``nlp``, dense, built once.

    With ``jit`` the first is composed (MX) from the compiled IPOPT oracle the KKT
    verification needs anyway (:meth:`NLP.oracle`: ``grad_f``, ``jac_g`` and the upper
    triangle ``hess_lag`` at ``lam_f = 1``, mirrored, ``H = U + U^T - diag U``), so a
    structure compiles its Hessian once, not twice: a separately compiled all-in-one
    Function was the largest compilation of every structure (26 s and 1 GB of gcc for the
    default full problem, against the oracle's 9 s + 19 s; benchmarks/compile.py).
    """
    with _FUNCTIONS_LOCK:
        per_nlp = _FUNCTIONS.setdefault(nlp, {})
        if jit not in per_nlp:
            dense = ca.densify
            if jit:
                fg = nlp.compiled_parts()["fg"]  # compiled with the oracle
                oracle = nlp.oracle(True, "ipopt")
                xm, pm = ca.MX.sym("x", nlp.nx), ca.MX.sym("p", nlp.p.numel())
                lm = ca.MX.sym("lam", nlp.ng)
                f, gf = oracle["grad_f"](xm, pm)
                g, jg = oracle["jac_g"](xm, pm)
                hu = oracle["hess_lag"](xm, pm, 1.0, lm)
                hm = hu + hu.T - ca.diag(ca.diag(hu))
                every = ca.Function(f"{nlp.name}_sqp_all", [xm, pm, lm],
                                    [dense(f), dense(g), dense(gf), dense(jg), dense(hm)])
            else:
                fg = ca.Function(f"{nlp.name}_sqp_fg", [nlp.x, nlp.p],
                                 [dense(nlp.f), dense(nlp.g)])
                lam = ca.SX.sym("lam", nlp.ng)
                h = ca.hessian(nlp.f + ca.dot(lam, nlp.g), nlp.x)[0]
                every = ca.Function(f"{nlp.name}_sqp_all", [nlp.x, nlp.p, lam],
                                    [dense(nlp.f), dense(nlp.g),
                                     dense(ca.gradient(nlp.f, nlp.x)),
                                     dense(ca.jacobian(nlp.g, nlp.x)), dense(h)])
            per_nlp[jit] = (every, fg)
        return per_nlp[jit]


@dataclass
class _Workspace:
    """What one thread keeps per NLP between SQP solves: QP back-ends by name (the
    evaluation buffers: :func:`sbtv.buffered.in_place`)."""

    backends: dict[str, Any] = field(default_factory=dict)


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


_RESTORED = ("x", "lam_g", "lam_x", "f", "g", "gf", "J", "H", "warm", "cap_streak",
             "infeas_streak", "stall_retries", "raises")
"""The :class:`SQPState` fields a failed watchdog puts back (arrays are never changed in
place, so references suffice), besides copies of its penalty, damping and reference."""


@dataclass
class Watch:
    """A relaxed step of the watchdog (``SQPSettings.watchdog``): the point before it, which
    the solve returns to unless one of the next WATCHDOG_STEPS iterates reaches

        phi(x) <= f_k + nu viol_k + ARMIJO min(gfd - nu reduction, 0)

    the Armijo condition the full step failed at x_k, at the current penalty nu (N&W
    Algorithm 15.2; the merit and its directional derivative: N&W 18.27-18.29)."""

    state: dict[str, Any]
    f: float
    viol: float
    gfd: float
    """grad f^T d at x_k."""
    reduction: float
    """viol(g) - viol(g + J d) at x_k."""
    steps: int = 0

    def target(self, nu: float) -> float:
        """The merit an iterate must reach at penalty ``nu``."""
        return self.f + nu * self.viol + ARMIJO * min(self.gfd - nu * self.reduction, 0.0)


@dataclass
class SQPState:
    """One solve's iterate and bookkeeping, updated in place by every iteration (as scipy's
    trust-constr hands its state to a callback): what an iteration reads and writes, what
    a callback (``SQPSettings.callback``) sees and what the result is made of."""

    x: np.ndarray
    """The iterate (scaled units)."""
    lam_g: np.ndarray
    lam_x: np.ndarray
    """Multipliers (CasADi signs)."""
    f: float
    g: np.ndarray
    gf: np.ndarray
    J: np.ndarray
    H: np.ndarray
    """f, g, grad f, jac g and the Hessian of the Lagrangian at x (one evaluation)."""
    penalty: Penalty
    damping: Damping
    reference: NonmonotoneReference
    B_bfgs: np.ndarray
    """The damped BFGS approximation (``hessian="bfgs"``)."""
    budget: float
    """Time limit of the solve (s), scaled to its iterations after BUDGET_AFTER."""
    iteration: int = 0
    kkt: KKTResiduals | None = None
    """The scaled KKT residuals at x (computed at the top of each iteration)."""
    warm: QPResult | None = None
    """The last exact QP's solution, the next QP's warm start."""
    log: list[dict[str, float]] = field(default_factory=list)
    """One row per accepted step (the iteration table)."""
    best: list[float] = field(default_factory=list)
    """The best KKT residual so far, per iteration (stall detection)."""
    cap_streak: int = 0
    infeas_streak: int = 0
    stall_retries: int = 0
    raises: int = 0
    """Capped steps in a row, non-reducing elastic steps in a row, retries of a failed line
    search, penalty raises."""
    watch: Watch | None = None
    """The watchdog's relaxed step being tried (``SQPSettings.watchdog``), or None."""
    watch_on: bool = False
    """The watchdog is on: the progress window ran out once (``SQPSettings.watchdog``)."""
    watch_blocked: bool = False
    """The watchdog just went back: this iteration takes the backtracked step."""
    watchdog: dict[str, int] = field(default_factory=lambda: {"tried": 0, "failed": 0})
    """Relaxed steps taken and those the solve went back from."""


@dataclass(frozen=True)
class _Solve:
    """What stays fixed during one solve: parameters, bounds and their bookkeeping."""

    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    kkt_of: KKTEvaluator
    rows: QPRows
    t_start: float
    report: IterationReport
    t_cpu: float = 0.0
    """This thread's CPU time at the start (``time.thread_time``): the scaled budget's
    clock."""


class SQP:
    """The SQP solver bound to one NLP (functions built once per NLP, QP back-end and
    evaluation buffers once per NLP and thread)."""

    def __init__(self, nlp: NLP, settings: SQPSettings) -> None:
        self.nlp = nlp
        self.s = settings
        ws = _thread_workspace(nlp)
        # the back-end lives with the NLP and the thread (its objects are not safe to share
        # between threads; a Dask worker may run several); it is reset at the start of
        # every solve, so only its set-up is reused, never its state
        if settings.qp not in ws.backends:
            ws.backends[settings.qp] = qp_backend(settings.qp)
        self.backend = ws.backends[settings.qp]
        self.jac_pattern = nlp.jacobian_pattern()
        self.f_all = in_place(nlp, f"sqp:jit={settings.jit}",
                              lambda: _sqp_functions(nlp, settings.jit)[0])
        self.f_g = in_place(nlp, f"sqp-fg:jit={settings.jit}",
                            lambda: _sqp_functions(nlp, settings.jit)[1])

    def evaluate(self, x: np.ndarray, p: np.ndarray, lam: np.ndarray) -> Evaluation:
        """(f, g, grad f, jac g, hess L) at x with constraint multipliers ``lam``."""
        f, g, gf, J, H = self.f_all(x, p, lam)
        return float(f[0, 0]), g.ravel(), gf.ravel(), J, H

    def trial(self, x: np.ndarray, p: np.ndarray) -> tuple[float, np.ndarray]:
        """(f, g) at a trial point of the line search."""
        f, g = self.f_g(x, p)
        return float(f[0, 0]), g.ravel()

    def least_squares_multipliers(self, x: np.ndarray, p: np.ndarray, lbg: np.ndarray,
                                  ubg: np.ndarray) -> np.ndarray:
        """Initial equality multipliers min ||grad f + J_eq^T lam|| (a cold start with
        lam = 0 gives the Hessian of f alone, which is zero for a linear objective),
        through the damped Gram solve of the second-order correction, capped at
        LS_MULTIPLIER_CAP."""
        _, _, gf, J, _ = self.evaluate(x, p, np.zeros(self.nlp.ng))
        lam = np.zeros(self.nlp.ng)
        eq = lbg == ubg
        if eq.any():
            sol = damped_min_norm(J[eq].T, -gf)
            lam[eq] = np.clip(sol, -LS_MULTIPLIER_CAP, LS_MULTIPLIER_CAP)
        return lam

    def solve(self, x0: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
              lam_g0: np.ndarray | None, lam_x0: np.ndarray | None, name: str) -> SolveResult:
        """Run the SQP from ``x0`` (see :mod:`sbtv.solvers.sqp`): one :meth:`iterate` per
        iteration on an :class:`SQPState`, until :meth:`stop` or an iteration names a
        termination key; ``SQPSettings.callback`` sees the state after every accepted
        step (a true return ends the solve)."""
        st, sv = self.start(x0, p, b, lam_g0, lam_x0)
        key = "iteration_limit"
        callback = self.s.callback
        for st.iteration in range(self.s.max_iter + 1):
            st.kkt = sv.kkt_of(st.x, st.g, st.gf, st.J, st.lam_g, st.lam_x)
            stop = self.stop(st, sv)
            if stop is not None:
                key = stop
                break
            logged = len(st.log)
            stop = self.iterate(st, sv)
            if stop is not None:
                key = stop
                break
            if callback is not None and len(st.log) > logged and callback(st):
                key = "callback"
                break
        return self.result(st, sv, key, name)

    def initial_point(self, x0: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
                      lam_g0: np.ndarray | None, lam_x0: np.ndarray | None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, lam_g, lam_x) a solve starts from: ``x0`` clipped into the bounds, the
        multipliers given (copied) or zero, least-squares equality ones when ``lam_g0`` is
        None (:meth:`least_squares_multipliers`)."""
        nx, ng = self.nlp.nx, self.nlp.ng
        x = np.clip(np.asarray(x0, float), b["lbx"], b["ubx"])
        lam_x = np.zeros(nx) if lam_x0 is None else np.asarray(lam_x0, float).copy()
        if lam_g0 is not None:
            lam_g = np.asarray(lam_g0, float).copy()
        elif ng:
            lam_g = self.least_squares_multipliers(x, p, b["lbg"], b["ubg"])
        else:
            lam_g = np.zeros(0)
        return x, lam_g, lam_x

    def start(self, x0: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
              lam_g0: np.ndarray | None, lam_x0: np.ndarray | None
              ) -> tuple[SQPState, _Solve]:
        """The state at ``x0`` (multipliers given, or least-squares equality ones) and the
        solve's fixed data."""
        s = self.s
        t_start, t_cpu = time.perf_counter(), time.thread_time()
        reset_backend(self.backend)  # no state from earlier solves (module docstring)
        nx = self.nlp.nx
        lbx, ubx, lbg, ubg = b["lbx"], b["ubx"], b["lbg"], b["ubg"]
        x, lam_g, lam_x = self.initial_point(x0, p, b, lam_g0, lam_x0)
        f, g, gf, J, H = self.evaluate(x, p, lam_g)
        st = SQPState(x=x, lam_g=lam_g, lam_x=lam_x, f=f, g=g, gf=gf, J=J, H=H,
                      penalty=Penalty(), damping=Damping(s.damp_after_backtrack),
                      reference=NonmonotoneReference(s.nonmonotone), B_bfgs=np.eye(nx),
                      budget=s.max_time)
        sv = _Solve(p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg,
                    kkt_of=KKTEvaluator(lbx, ubx, lbg, ubg),
                    rows=QPRows.of(lbx, ubx, lbg, ubg, self.jac_pattern), t_start=t_start,
                    report=IterationReport(s.verbosity), t_cpu=t_cpu)
        sv.report.start()
        return st, sv

    def stop(self, st: SQPState, sv: _Solve) -> str | None:
        """The termination key before an iteration (converged, the iteration or time
        limit, no progress over the window), or None to iterate."""
        s, kkt = self.s, st.kkt
        assert kkt is not None
        if self._converged(kkt):
            return "converged"
        if st.iteration == s.max_iter:
            return "iteration_limit"
        # the scaled budget counts this thread's CPU time: wall time ended solves whose
        # process was descheduled for 50 ms (a loaded machine, another worker), so a point's
        # status depended on the load; max_time stays the wall-clock cap
        cpu = time.thread_time() - sv.t_cpu
        if st.iteration == BUDGET_AFTER:  # a time limit scaled to this problem's iterations
            st.budget = min(s.max_time,
                            max(MIN_BUDGET, BUDGET_ITERATIONS * cpu / st.iteration))
        if cpu > st.budget or time.perf_counter() - sv.t_start > s.max_time:
            return "time_limit"
        st.best.append(min(kkt.max(), st.best[-1]) if st.best else kkt.max())
        if (s.progress_window and len(st.best) > s.progress_window
                and st.best[-1] > PROGRESS_FACTOR * st.best[-1 - s.progress_window]):
            if s.watchdog and not st.watch_on:
                # a stall: once per solve, the watchdog and a new window before giving up
                st.watch_on = True
                st.best.clear()
                return None
            return "no_progress"
        return None

    def iterate(self, st: SQPState, sv: _Solve) -> str | None:
        """One iteration on ``st``: the QP step, the line search, the new iterate and its
        evaluation (or, after a failed line search, more damping for the same iteration
        again). Returns a termination key, or None to go on."""
        s, ng = self.s, self.nlp.ng
        p, lbx, ubx, lbg, ubg, rows = sv.p, sv.lbx, sv.ubx, sv.lbg, sv.ubg, sv.rows
        x, g, J, kkt = st.x, st.g, st.J, st.kkt
        assert kkt is not None
        B = convexify(st.H, s.eig_floor_rel) if s.hessian == "exact" else st.B_bfgs
        cap = step_cap(x)
        data = rows.qp(st.damping.apply(B), st.gf, g, J, x, cap)
        if s.qp_forcing > 0:
            data.accept = min(QP_LOOSE, max(QP_ACCEPT, s.qp_forcing * kkt.max()))
        step = choose_step(self.backend, data, st.warm, st.penalty.nu, s.inexact_first, rows,
                           ng)
        if step is None:
            # the objective fell along capped steps and the QP of a yet larger cap fails:
            # the same evidence of an unbounded objective
            return ("unbounded" if st.cap_streak >= UNBOUNDED_STREAK - 1
                    else "numerical_error")
        warm = st.warm = step.qp if step.kind is StepKind.EXACT else None
        # an unbounded objective drives the step to its cap
        capped = step.max_abs >= 0.999 * cap
        nu = st.penalty.update(step)
        viol0 = merit_violation(g, lbg, ubg)
        phi0 = st.f + nu * viol0
        st.reference.push(st.f, viol0)
        dd, reduction = directional_derivative(st.gf, step.d, g, J, lbg, ubg, nu, viol0)
        correct = None
        if s.soc and ng:

            def correct(g_trial: np.ndarray, d: np.ndarray = step.d, g: np.ndarray = g,
                        data: Any = data, warm: QPResult | None = warm,
                        x: np.ndarray = x, J: np.ndarray = J) -> np.ndarray | None:
                """The second-order corrected point for g(x + d) = ``g_trial``."""
                if s.soc_method == "qp":
                    return soc_qp(self.backend, data, rows, d, g_trial, J, x, lbx, ubx,
                                  lbg, ubg, warm)
                return soc_least_squares(g + J @ d, rows, d, g_trial, J, x, lbx, ubx,
                                         lbg, ubg)

        ls = line_search(x, step, nu, phi0, st.reference.reference(nu), dd, lbx, ubx,
                         lbg, ubg, lambda xt: self.trial(xt, p), correct)
        if s.watchdog:
            watched = self._watchdog(st, sv, step, ls, nu, viol0, reduction)
            if watched is None:
                return None  # back at the point before the relaxed step
            ls = watched
        if not ls.accepted:
            # recovery: more model curvature (a shorter, better-conditioned step) and the
            # same iteration again, before giving up as stalled
            st.stall_retries += 1
            if st.stall_retries > STALL_RETRIES:
                if self._raise_penalty(st.penalty, st.raises, rows, g, J, x, lbg, ubg):
                    st.raises += 1
                    st.stall_retries = 0
                    st.warm = None
                    return None
                return "stalled"
            st.damping.stall()
            st.warm = None
            return None
        st.stall_retries = 0
        # a stationary point of the violation: even the elastic QP cannot reduce it
        if (step.kind is StepKind.ELASTIC and viol0 > s.tol_primal
                and reduction <= INFEASIBLE_REDUCTION * max(1.0, viol0)):
            st.infeas_streak += 1
            st.damping.stall()  # look further before concluding
        else:
            st.infeas_streak = 0
        alpha = ls.alpha
        f_before = st.f
        st.damping.after_step(alpha)
        move = ls.x - x
        st.lam_g = st.lam_g + alpha * (step.lam_g - st.lam_g)
        st.lam_x = st.lam_x + alpha * (step.lam_x - st.lam_x)
        gl_old = st.gf + J.T @ st.lam_g if s.hessian == "bfgs" else None
        st.x = ls.x
        st.f, st.g, st.gf, st.J, st.H = self.evaluate(st.x, p, st.lam_g)
        if gl_old is not None:
            st.B_bfgs = damped_bfgs(st.B_bfgs, move, st.gf + st.J.T @ st.lam_g - gl_old)
        # unbounded below: capped steps in a row that keep lowering the objective
        st.cap_streak = st.cap_streak + 1 if capped and st.f < f_before else 0
        row = {"iter": st.iteration, "f": st.f, "primal": kkt.primal,
               "stationarity": kkt.stationarity, "complementarity": kkt.complementarity,
               "alpha": alpha, "penalty": nu, "qp_iterations": step.qp.iterations,
               "qp_time": step.qp.time, "soc": float(ls.soc),
               "elastic": float(step.kind is StepKind.ELASTIC)}
        st.log.append(row)
        sv.report.iteration(row, step.kind.value + (" +soc" if ls.soc else ""))
        if st.cap_streak >= UNBOUNDED_STREAK:
            return "unbounded"
        if st.infeas_streak >= INFEASIBLE_STREAK:
            if self._raise_penalty(st.penalty, st.raises, rows, st.g, st.J, st.x, lbg, ubg):
                st.raises += 1
                st.infeas_streak = 0
            else:
                return "infeasible"
        if not float(np.abs(st.x).max()) <= DIVERGENCE:  # also catches nan
            return "diverging"
        return None

    def _watchdog(self, st: SQPState, sv: _Solve, step: Step, ls: LineSearchResult,
                  nu: float, viol0: float, reduction: float) -> LineSearchResult | None:
        """The watchdog (``SQPSettings.watchdog``, :class:`Watch`) on this iteration's line
        search ``ls``: the step to take (``ls`` itself, or the full step when it starts a
        relaxed one), or None after putting the state back to the point before the relaxed
        step (the next iteration then takes the backtracked step)."""
        w = st.watch
        if w is not None:
            w.steps += 1
            if ls.accepted:
                ft, gt = self.trial(ls.x, sv.p)
                if ft + nu * merit_violation(gt, sv.lbg, sv.ubg) <= w.target(nu):
                    st.watch = None  # the relaxed step paid off
                    return ls
            if ls.accepted and w.steps < WATCHDOG_STEPS:
                return ls
            st.watch = None
            st.watchdog["failed"] += 1
            for k, v in w.state.items():
                setattr(st, k, v)
            st.watch_blocked = True
            return None
        blocked, st.watch_blocked = st.watch_blocked, False
        gfd = float(st.gf @ step.d)
        if (not st.watch_on or blocked or not ls.accepted or ls.alpha >= 1.0 or ls.soc
                or step.kind is not StepKind.EXACT or gfd >= -nu * reduction):
            return ls
        state = {k: getattr(st, k) for k in _RESTORED}
        state.update(penalty=copy.deepcopy(st.penalty), damping=copy.deepcopy(st.damping),
                     reference=copy.deepcopy(st.reference))
        st.watch = Watch(state=state, f=st.f, viol=viol0, gfd=gfd, reduction=reduction)
        st.watchdog["tried"] += 1
        return replace(ls, alpha=1.0, x=np.clip(st.x + step.d, sv.lbx, sv.ubx))

    def result(self, st: SQPState, sv: _Solve, key: str, name: str) -> SolveResult:
        """The solve's result from its last state and termination key."""
        term = TERMINATIONS[key]
        kkt = sv.kkt_of(st.x, st.g, st.gf, st.J, st.lam_g, st.lam_x)
        return SolveResult(solver=name, x=st.x, lam_g=st.lam_g, lam_x=st.lam_x, f=float(st.f),
                           termination=term, status=self._status(term, kkt),
                           iterations=st.iteration, build_time=0.0,
                           solve_time=time.perf_counter() - sv.t_start, kkt=kkt,
                           message=MESSAGES[key], log=st.log)

    def _raise_penalty(self, penalty: Penalty, raises: int, rows: QPRows, g: np.ndarray,
                       J: np.ndarray, x: np.ndarray, lbg: np.ndarray, ubg: np.ndarray) -> bool:
        """Before ending as infeasible (or stalled at an infeasible point): if a pure
        feasibility step still reduces the violation, the point is not a stationary point
        of the violation but of f + nu viol with nu too small; raise nu and go on (at most
        MAX_PENALTY_RAISES times). Returns whether it did."""
        viol = merit_violation(g, lbg, ubg)
        if raises >= MAX_PENALTY_RAISES or viol <= self.s.tol_primal:
            return False
        red = violation_reduction(self.backend, rows, g, J, x, step_cap(x), lbg, ubg)
        if red <= INFEASIBLE_REDUCTION * max(1.0, viol):
            return False
        penalty.raise_(PENALTY_RAISE)
        return True

    def _converged(self, kkt: KKTResiduals) -> bool:
        s = self.s
        return (kkt.primal <= s.tol_primal and kkt.stationarity <= s.tol_stationarity
                and kkt.complementarity <= s.tol_complementarity)

    def _status(self, term: TerminationCondition, kkt: KKTResiduals) -> SolutionStatus:
        """What the final point is, given why the loop ended."""
        if term is TerminationCondition.CONVERGED:
            return SolutionStatus.OPTIMAL
        if term is TerminationCondition.INFEASIBLE:
            return SolutionStatus.INFEASIBLE
        if term is TerminationCondition.UNBOUNDED:
            return SolutionStatus.NO_SOLUTION
        return (SolutionStatus.FEASIBLE if kkt.primal <= self.s.tol_primal
                else SolutionStatus.INFEASIBLE)


def _lean_applies(nlp: NLP, s: SQPSettings) -> bool:
    """Whether the compiled lean path may take the solve first (:mod:`.lean`;
    ``SBTV_SQP_LEAN=0`` in the environment switches it off, as the benchmarks' A/B does)."""
    import os

    return (s.lean and s.qp == "daqp" and s.hessian == "exact" and s.jit
            and s.callback is None and s.verbosity == 0 and nlp.ng > 0
            and os.environ.get("SBTV_SQP_LEAN", "1") != "0")


def _solve_lean(solver: SQP, x: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
                lam_g: np.ndarray, lam_x: np.ndarray, name: str, t_start: float
                ) -> SolveResult | None:
    """The lean path's result from the start (x, lam_g, lam_x) of :meth:`SQP.initial_point`
    (computed from ``t_start`` on) when it converged, with the C loop's KKT residuals at its
    last evaluation, else None (counted in :data:`.lean.STATS` and :data:`.lean.HANDED`)
    for the Python SQP."""
    from sbtv.solvers.sqp.lean import (  # the module, not the package
        HANDED,
        REASONS,
        STATS,
        lean_problem,
    )

    lp = lean_problem(solver.nlp)
    if lp is None:
        return None
    code, x, lam_g, lam_x, r, evaluation = lp.solve(x, p, b, lam_g, lam_x, solver.s)
    if code != 0:
        STATS["fallback"] += 1
        why = REASONS.get(code, f"code {code}")
        HANDED[why] = HANDED.get(why, 0) + 1
        return None
    STATS["lean"] += 1
    # the C loop's own residuals at its last evaluation (KKTEvaluator's definition, there at
    # that point); sbtv.solvers.verify recomputes them from that evaluation in any case
    kkt = KKTResiduals(primal=float(r.primal), stationarity=float(r.stationarity),
                       complementarity=float(r.complementarity))
    term = TERMINATIONS["converged"]
    return SolveResult(solver=name, x=x, lam_g=lam_g, lam_x=lam_x, f=float(r.f),
                       termination=term, status=solver._status(term, kkt),
                       iterations=int(r.iterations), build_time=0.0,
                       solve_time=time.perf_counter() - t_start, kkt=kkt,
                       message=MESSAGES["converged"] + " (compiled lean path)", log=[],
                       evaluation=evaluation)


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
        if _lean_applies(nlp, settings):
            t_start = time.perf_counter()
            # one start for both paths: a hand-over does not compute its multipliers again
            x0, lam_g0, lam_x0 = solver.initial_point(x0, p, bounds, lam_g0, lam_x0)
            res = _solve_lean(solver, x0, p, bounds, lam_g0, lam_x0, name, t_start)
            if res is not None:
                res.build_time = build
                return res
        res = solver.solve(x0, p, bounds, lam_g0, lam_x0, name)
        res.build_time = build
        return res

    return solve_sqp
