"""QP subproblems of the SQP and their back-ends.

The SQP poses every subproblem in CasADi's two-sided form and multiplier
convention (:class:`QPData`):

    min 1/2 d^T B d + q^T d   s.t.  A_eq d = b_eq,  l_in <= A_in d <= u_in,
                                    l_box <= d <= u_box,
    stationarity  B d + q + A_eq^T y + A_in^T z + z_box = 0,

with z, z_box > 0 at an upper and < 0 at a lower bound.

Back-ends:

* every solver of ``qpsolvers`` (one call of :func:`qpsolvers.solve_problem` per
  QP). qpsolvers' own convention is ``P x + q + A^T y + G^T z + z_box = 0`` with
  ``z >= 0`` for ``G x <= h`` and ``z_box < 0`` at an active lower bound, so the
  two-sided rows are split into ``A_in d <= u`` and ``-A_in d <= -l`` and
  ``z = z_upper - z_lower``; y and z_box carry over unchanged (checked by
  ``tests/test_qp.py``);
* ``proxqp`` directly through ``proxsuite.proxqp.dense.QP``, because qpsolvers
  cannot set ProxSuite's infeasibility threshold ``eps_primal_inf`` (at its
  default 1e-4 it declared feasible SQP subproblems infeasible here) nor pass a
  dual warm start to the object API. It uses the same two-sided form natively;
* ``osqp`` directly through ``osqp.OSQP`` (:class:`OsqpDirect`), because qpsolvers sets
  OSQP up from scratch for every QP and warm-starts the primal only; the adapter keeps
  one solver object per QP shape (numeric updates), warm-starts primal and dual, and
  stages its tolerances. ``proxqp-qpsolvers`` and ``osqp-qpsolvers`` are the plain
  qpsolvers paths, against which ``tests/test_qp.py`` checks both adapters.

qpsolvers' :class:`qpsolvers.Problem` / :class:`qpsolvers.Solution` are the exchange
format: :meth:`QPData.to_problem` and :meth:`QPResult.from_solution` /
:meth:`QPResult.to_solution` convert losslessly (tested), the SQP keeps the two-sided
form internally because its bookkeeping (SOC, elastic rows, multiplier updates) is
row by row.

Every result's residuals are recomputed here (qpsolvers returns ``x`` even when
``found`` is False): a QP counts as solved only if they are small.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbtv.errors import SolverError

QP_TOL = 1e-8
"""Back-end stopping tolerance (absolute and relative) inside the SQP."""
QP_ACCEPT = 1e-6
"""Largest relative primal/dual residual at which a QP solution is used."""
QP_INEXACT = 1e-1
"""Largest relative dual residual of an inexact QP solution still tried as a search
direction (first-order back-ends that stop at their iteration cap, e.g. OSQP). The merit
line search vets the step and termination still needs the full KKT tolerance. On 50 QSS
points (SbTV and combined, 100 km/h) OSQP solved 44/50 warm and cold at 1e-2 and 46/50 at 1e-1
(measured here)."""
OSQP_EPS = 1e-6
"""OSQP's ADMM tolerance before polishing on the qpsolvers path (QpsolversBackend)."""
OSQP_MAX_ITER = 50000
"""OSQP iteration cap on the qpsolvers path: ADMM needed up to ~14000 iterations on QSS
subproblems at OSQP_EPS."""
OSQP_STAGES = ((1e-3, 500), (1e-5, 2000), (1e-7, 5000))
"""(eps_abs = eps_rel, iteration cap) of the direct adapter's stages: ADMM stops early at
a loose tolerance and polishing recovers the exact active-set solution; only if that
fails our residual check does ADMM go on, from where it stopped, to the next tolerance.
On 450 QSS subproblems (SQP iterates of cold and warm solves) one stage at 1e-6 and
50000 iterations solved 425 with mean / median 1903 / 100 ADMM iterations; these
stages with rho fixed at 0.1 solved 437 with 209 / 20 (measured here)."""
OSQP_RESCUE_ITER = 5000
"""Iteration cap of the direct adapter's rescue solve (adaptive rho, see OsqpDirect)."""
PROXQP_EPS_ABS = 1e-10
"""ProxQP's absolute tolerance: at QP_TOL its multipliers limited the SQP's stationarity to
~2e-6 on HS 40 and 71 (measured); ProxQP has no polishing step like OSQP's."""
PROXQP_EPS_PRIMAL_INF = 1e-9
"""ProxSuite infeasibility threshold: the default 1e-4 declared feasible SQP subproblems
infeasible; at 1e-12 an infeasible QP ran to the iteration cap (15 M inner iterations, 32 s,
measured here) instead of being detected."""
PROXQP_MAX_ITER = 200
"""ProxQP outer- and inner-iteration caps (they multiply; a feasible SQP subproblem here
needs < 100 iterations in all)."""


@dataclass
class QPData:
    """One QP subproblem in two-sided form (see module docstring)."""

    B: np.ndarray
    q: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    A_in: np.ndarray
    l_in: np.ndarray
    u_in: np.ndarray
    l_box: np.ndarray
    u_box: np.ndarray
    B_pattern: np.ndarray | None = None
    """Optional boolean mask of the entries of B that may be nonzero in this and later QPs
    of the same shape (sparse back-ends keep one pattern; None: dense)."""
    A_pattern: np.ndarray | None = None
    """Likewise for ``[A_eq; A_in]`` (None: the nonzeros of this QP)."""
    accept: float = QP_ACCEPT
    """Relative primal and dual residual at which a solution of this QP is accepted
    (:attr:`QPResult.ok`); the SQP loosens it far from a solution (inexact SQP)."""
    _rhs_scale: float | None = field(default=None, init=False, repr=False, compare=False)

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.q.size

    def residuals(self, d: np.ndarray, y: np.ndarray, z: np.ndarray, z_box: np.ndarray
                  ) -> tuple[float, float]:
        """Relative primal and dual residuals of a primal-dual point: the largest
        constraint violation over max(1, largest finite |right-hand side|), and the
        largest stationarity residual over max(1, |q|_inf)."""
        r = self.B @ d + self.q + z_box
        prim = float(np.maximum(self.l_box - d, d - self.u_box).max(initial=0.0))
        if self.b_eq.size:
            prim = max(prim, float(np.abs(self.A_eq @ d - self.b_eq).max()))
            r += self.A_eq.T @ y
        if self.l_in.size:
            ad = self.A_in @ d
            prim = max(prim, float(np.maximum(self.l_in - ad, ad - self.u_in).max()))
            r += self.A_in.T @ z
        return max(prim, 0.0) / self.rhs_scale(), float(np.abs(r).max(initial=0.0)) / max(
            1.0, float(np.abs(self.q).max(initial=0.0)))

    def to_problem(self, sparse: bool = False) -> Any:
        """This QP as a :class:`qpsolvers.Problem` (one-sided rows ``G d <= h``: the
        finite upper sides of A_in, then the negated finite lower sides); ``sparse``
        gives scipy CSC matrices. :meth:`QPResult.from_solution` maps its
        :class:`qpsolvers.Solution` back."""
        from qpsolvers import Problem

        keep_u = self.u_in < np.inf
        keep_l = self.l_in > -np.inf
        G = h = None
        if keep_u.any() or keep_l.any():
            G = np.vstack([self.A_in[keep_u], -self.A_in[keep_l]])
            h = np.concatenate([self.u_in[keep_u], -self.l_in[keep_l]])
        A = self.A_eq if self.b_eq.size else None
        b = self.b_eq if self.b_eq.size else None
        P = self.B
        if sparse:
            import scipy.sparse as sp

            P = sp.csc_matrix(P)
            G = None if G is None else sp.csc_matrix(G)
            A = None if A is None else sp.csc_matrix(A)
        return Problem(P, self.q, G, h, A, b, self.l_box, self.u_box)

    def rhs_scale(self) -> float:
        """max(1, largest finite |b_eq|, |l_in|, |u_in|, |l_box|, |u_box|), computed once
        (the data are not changed after construction)."""
        if self._rhs_scale is None:
            v = np.abs(np.concatenate([self.b_eq, self.l_in, self.u_in, self.l_box,
                                       self.u_box]))
            self._rhs_scale = max(1.0, float(v[v < np.inf].max(initial=0.0)))
        return self._rhs_scale


@dataclass
class QPResult:
    """A QP solution in the two-sided convention."""

    d: np.ndarray
    y: np.ndarray
    z: np.ndarray
    z_box: np.ndarray
    found: bool
    status: str
    iterations: int
    time: float
    primal_residual: float = np.inf
    dual_residual: float = np.inf
    extras: dict[str, Any] = field(default_factory=dict)
    accept: float = QP_ACCEPT
    """The accepting residual of the QP solved (:attr:`QPData.accept`)."""

    @classmethod
    def from_solution(cls, data: QPData, sol: Any, elapsed: float) -> QPResult:
        """The two-sided result of a :class:`qpsolvers.Solution` of ``data.to_problem()``:
        ``z = z_upper - z_lower`` row by row; y and z_box carry over (same signs), with
        the residuals recomputed."""
        n, me, mi = data.n, data.b_eq.size, data.l_in.size
        d = np.asarray(sol.x, float) if sol.x is not None else np.full(n, np.nan)
        y = np.asarray(sol.y, float) if sol.y is not None and me else np.zeros(me)
        z = np.zeros(mi)
        if sol.z is not None and mi:
            keep_u, keep_l = data.u_in < np.inf, data.l_in > -np.inf
            zz = np.asarray(sol.z, float)
            nu = int(keep_u.sum())
            z[keep_u] += zz[:nu]
            z[keep_l] -= zz[nu:]
        z_box = np.asarray(sol.z_box, float) if sol.z_box is not None else np.zeros(n)
        extras = sol.extras if isinstance(sol.extras, dict) else {}
        info = extras.get("info")
        iters = int(getattr(info, "iter", 0) or 0)
        status = str(getattr(info, "status", "found" if sol.found else "not found"))
        return _finish(data, cls(d, y, z, z_box, bool(sol.found), status, iters, elapsed))

    def to_solution(self, data: QPData) -> Any:
        """This result as a :class:`qpsolvers.Solution` of ``data.to_problem()`` (the
        inverse of :meth:`from_solution`), e.g. to hand a direct adapter's answer to
        qpsolvers tooling."""
        from qpsolvers import Solution

        keep_u, keep_l = data.u_in < np.inf, data.l_in > -np.inf
        sol = Solution(data.to_problem())
        sol.found = self.found
        sol.x = self.d
        sol.y = self.y if data.b_eq.size else np.zeros(0)
        sol.z = np.concatenate([np.maximum(self.z[keep_u], 0.0),
                                np.maximum(-self.z[keep_l], 0.0)])
        sol.z_box = self.z_box
        sol.extras = {"status": self.status, "iterations": self.iterations}
        return sol

    @property
    def ok(self) -> bool:
        """Usable: finite, and residuals below the QP's :attr:`accept` (default
        :data:`QP_ACCEPT`)."""
        return bool(np.all(np.isfinite(self.d)) and self.primal_residual <= self.accept
                    and self.dual_residual <= self.accept)

    @property
    def usable_inexact(self) -> bool:
        """Primal-feasible (to QP_ACCEPT) but with a dual residual up to QP_INEXACT: good
        enough as a search direction, which the merit line search then vets."""
        return bool(np.all(np.isfinite(self.d)) and self.primal_residual <= QP_ACCEPT
                    and self.dual_residual <= QP_INEXACT)


def _finish(data: QPData, res: QPResult) -> QPResult:
    """Record the residuals of a result (left at inf when it has non-finite entries)."""
    res.accept = data.accept
    prim, dual = data.residuals(res.d, res.y, res.z, res.z_box)
    if np.isfinite(prim) and np.isfinite(dual):
        res.primal_residual, res.dual_residual = prim, dual
    return res


class QpsolversBackend:
    """Any qpsolvers back-end through :func:`qpsolvers.solve_problem`."""

    SETTINGS: dict[str, dict[str, Any]] = {
        # OSQP inside SQP: solution polishing recovers an exact active-set solution
        # once ADMM has found the active set; at eps 1e-8 ADMM ran into the iteration cap
        # on QSS subproblems (20000 iterations, dual residual 3e-2), at 1e-6 + polishing
        # it solved them to 1e-16 (measured here)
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


class ProxqpDirect:
    """ProxSuite's dense ProxQP object, with its infeasibility threshold and a dual warm
    start. The box rows are appended to the inequality rows: ProxQP's own box
    constraints (``box_constraints=True``) took the same time here but their multipliers
    cannot be warm-started (proxsuite 0.8 accepts only the general rows' z)."""

    name = "proxqp"
    BIG = 1e20
    """What ProxQP reads as an infinite bound."""

    def __init__(self) -> None:
        import proxsuite

        self._px = proxsuite.proxqp
        self._dense = proxsuite.proxqp.dense.QP
        self._solved = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        self._warm = proxsuite.proxqp.InitialGuess.WARM_START
        self._eye: dict[int, np.ndarray] = {}

    def solve(self, data: QPData, warm: QPResult | None = None) -> QPResult:
        """Solve one QP."""
        n, n_eq, m_in = data.n, data.b_eq.size, data.l_in.size
        big = self.BIG
        qp = self._dense(n, n_eq, m_in + n)
        st = qp.settings
        st.eps_abs = PROXQP_EPS_ABS
        st.eps_rel = 0.0
        st.eps_primal_inf = PROXQP_EPS_PRIMAL_INF
        st.eps_dual_inf = PROXQP_EPS_PRIMAL_INF
        st.max_iter = PROXQP_MAX_ITER
        st.max_iter_in = PROXQP_MAX_ITER
        st.verbose = False
        t0 = time.perf_counter()
        eye = self._eye.get(n)
        if eye is None:
            eye = self._eye[n] = np.eye(n)
        C = np.vstack([data.A_in, eye]) if m_in else eye
        qp.init(data.B, data.q, data.A_eq if n_eq else None, data.b_eq if n_eq else None, C,
                np.maximum(np.concatenate([data.l_in, data.l_box]), -big),
                np.minimum(np.concatenate([data.u_in, data.u_box]), big))
        if warm is not None and warm.d.size == n and np.all(np.isfinite(warm.d)):
            st.initial_guess = self._warm
            zw = np.concatenate([warm.z, warm.z_box]) if warm.z.size == m_in else None
            qp.solve(warm.d, warm.y if warm.y.size == n_eq else None, zw)
        else:
            qp.solve()
        elapsed = time.perf_counter() - t0
        r = qp.results
        info = r.info
        zz = r.z
        return _finish(data, QPResult(r.x, r.y if n_eq else np.zeros(0), zz[:m_in], zz[m_in:],
                                      info.status == self._solved,
                                      str(info.status).split(".")[-1], int(info.iter),
                                      elapsed))


class _Pattern:
    """A CSC sparsity pattern that only grows: the nonzeros seen so far (plus ``always``)
    within ``region`` (entries outside it are ignored: the lower triangle for OSQP's
    upper-triangular P, so the symmetric B is read without a ``numpy.triu`` copy), with
    the gather index that fills its data array from a dense matrix."""

    def __init__(self, dense: np.ndarray, always: np.ndarray,
                 region: np.ndarray | None = None) -> None:
        self.shape = dense.shape
        self.region = np.ones(self.shape, bool) if region is None else region
        self.mask = ((dense != 0) | always) & self.region
        self._index()

    def _index(self) -> None:
        idx = np.flatnonzero(self.mask.ravel(order="F"))  # CSC order of the entries
        self.rows, self.cols = idx % self.shape[0], idx // self.shape[0]
        self.take = self.rows * self.shape[1] + self.cols  # their C-order positions
        self.outside = np.flatnonzero((self.region & ~self.mask).ravel())

    def covers(self, dense: np.ndarray) -> bool:
        """Whether every nonzero of ``dense`` in the region lies in the pattern."""
        return not dense.reshape(-1)[self.outside].any()

    def grow(self, dense: np.ndarray) -> None:
        """Add the nonzeros of ``dense`` in the region."""
        self.mask |= (dense != 0) & self.region
        self._index()

    def csc(self, dense: np.ndarray) -> Any:
        """The scipy CSC matrix on this pattern (explicit zeros kept)."""
        import scipy.sparse as sp

        indptr = np.searchsorted(self.cols, np.arange(self.shape[1] + 1))
        return sp.csc_matrix((self.data(dense), self.rows, indptr), shape=self.shape)

    def data(self, dense: np.ndarray) -> np.ndarray:
        """The data array of ``dense`` on this pattern."""
        return dense.reshape(-1)[self.take]


class OsqpDirect:
    """OSQP's own object, kept between the QPs of one SQP solve.

    qpsolvers builds a new OSQP object per call: converting the dense matrices to scipy
    CSC took 220 us and OSQP's setup (scaling, ordering, factorisation) 70 us per QSS
    subproblem, against ~1.5 us per ADMM iteration (measured here). Here each matrix
    keeps a pattern (:class:`_Pattern`: the nonzeros seen so far, plus the diagonal of
    B, which the SQP's damping changes), so that a later QP of the same shape whose
    nonzeros fit is only a numeric :meth:`osqp.OSQP.update` (OSQP keeps its ordering and
    symbolic factorisation); a nonzero outside the pattern grows it and sets the solver
    up again. The SQP passes the structural patterns (:attr:`QPData.B_pattern`,
    :attr:`QPData.A_pattern`: entries of the constraint Jacobian that are zero at one
    iterate and not at the next forced a new setup in 2 of 3 QPs otherwise). The
    adapter is kept with the NLP (:class:`sbtv.solvers.sqp.SQP`), so later solves of the
    same NLP reuse the solver objects too. The warm start passes primal and dual values;
    without one the iterate is reset to zero (OSQP would otherwise start from its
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
        # rho fixed at OSQP's default 0.1: adaptive rho solved fewer of the 450 QPs above
        # (427 against 437) and needed 2.5x the mean iterations (measured here)
        "adaptive_rho": False, "rho": 0.1,
    }
    STAGES = OSQP_STAGES

    def __init__(self) -> None:
        import osqp  # noqa: F401  (fail here if the extra is missing)

        self._solvers: dict[tuple[int, int, int], tuple[Any, _Pattern, _Pattern]] = {}
        self._stage: dict[tuple[int, int, int], int] = {}  # the stage a solver is set to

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
                pp, pa = _Pattern(P, bp & upper, upper), _Pattern(A, ap)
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
            return _finish(data, QPResult(x, y[:me], y[me:m], y[m:], bool(solved),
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


def qp_backend(name: str) -> QpsolversBackend | ProxqpDirect | OsqpDirect:
    """A QP back-end by name (``proxqp`` and ``osqp`` are the direct adapters,
    ``proxqp-qpsolvers`` and ``osqp-qpsolvers`` the plain qpsolvers paths, any other
    qpsolvers name goes through qpsolvers)."""
    import qpsolvers

    if name == "proxqp":
        if "proxqp" not in qpsolvers.available_solvers:
            raise SolverError("QP back-end 'proxqp' needs proxsuite: pip install proxsuite")
        return ProxqpDirect()
    if name == "osqp":
        if "osqp" not in qpsolvers.available_solvers:
            raise SolverError("QP back-end 'osqp' needs osqp: pip install osqp")
        return OsqpDirect()
    base = name.removesuffix("-qpsolvers")
    if base not in qpsolvers.available_solvers:
        raise SolverError(f"QP back-end '{base}' is not installed; qpsolvers has "
                          f"{sorted(qpsolvers.available_solvers)} (pip install "
                          f"'qpsolvers[{base}]')")
    return QpsolversBackend(base)


def installed_qp_backends() -> list[str]:
    """qpsolvers back-ends installed here that accept dense QPs with box bounds."""
    import qpsolvers

    return sorted(qpsolvers.available_solvers)
