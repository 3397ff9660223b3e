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
  dual warm start to the object API. It uses the same two-sided form natively.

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
"""OSQP's ADMM tolerance before polishing (see QpsolversBackend.SETTINGS)."""
OSQP_MAX_ITER = 50000
"""OSQP iteration cap: ADMM needed up to ~14000 iterations on QSS subproblems."""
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

    @property
    def n(self) -> int:
        """Number of variables."""
        return self.q.size

    def residuals(self, d: np.ndarray, y: np.ndarray, z: np.ndarray, z_box: np.ndarray
                  ) -> tuple[float, float]:
        """Relative primal and dual residuals of a primal-dual QP point."""
        prim = 0.0
        if self.b_eq.size:
            prim = max(prim, float(np.max(np.abs(self.A_eq @ d - self.b_eq))))
        if self.l_in.size:
            ad = self.A_in @ d
            prim = max(prim, float(np.max(np.maximum(self.l_in - ad, ad - self.u_in),
                                          initial=0.0)))
        prim = max(prim, float(np.max(np.maximum(self.l_box - d, d - self.u_box),
                                      initial=0.0)))
        r = self.B @ d + self.q + z_box
        if self.b_eq.size:
            r = r + self.A_eq.T @ y
        if self.l_in.size:
            r = r + self.A_in.T @ z
        scale = max(1.0, float(np.max(np.abs(self.q), initial=0.0)))
        rhs = [np.abs(v[np.isfinite(v)]) for v in (self.b_eq, self.l_in, self.u_in,
                                                    self.l_box, self.u_box)]
        rhs_scale = max([1.0] + [float(np.max(v)) for v in rhs if v.size])
        return prim / rhs_scale, float(np.max(np.abs(r), initial=0.0)) / scale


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

    @property
    def ok(self) -> bool:
        """Usable: finite, and residuals below :data:`QP_ACCEPT`."""
        return bool(np.all(np.isfinite(self.d)) and self.primal_residual <= QP_ACCEPT
                    and self.dual_residual <= QP_ACCEPT)

    @property
    def usable_inexact(self) -> bool:
        """Primal-feasible (to QP_ACCEPT) but with a dual residual up to QP_INEXACT: good
        enough as a search direction, which the merit line search then vets."""
        return bool(np.all(np.isfinite(self.d)) and self.primal_residual <= QP_ACCEPT
                    and self.dual_residual <= QP_INEXACT)


def _finish(data: QPData, res: QPResult) -> QPResult:
    if np.all(np.isfinite(res.d)) and np.all(np.isfinite(res.z)) and np.all(
            np.isfinite(res.z_box)) and np.all(np.isfinite(res.y)):
        res.primal_residual, res.dual_residual = data.residuals(res.d, res.y, res.z, res.z_box)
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
        from qpsolvers import Problem, solve_problem

        keep_u = data.u_in < np.inf
        keep_l = data.l_in > -np.inf
        G = np.vstack([data.A_in[keep_u], -data.A_in[keep_l]]) if data.l_in.size else None
        h = np.concatenate([data.u_in[keep_u], -data.l_in[keep_l]]) if data.l_in.size else None
        if G is not None and G.shape[0] == 0:
            G = h = None
        A = data.A_eq if data.b_eq.size else None
        b = data.b_eq if data.b_eq.size else None
        P = data.B
        if self.name in _sparse_first():
            import scipy.sparse as sp

            P = sp.csc_matrix(P)
            G = None if G is None else sp.csc_matrix(G)
            A = None if A is None else sp.csc_matrix(A)
        prob = Problem(P, data.q, G, h, A, b, data.l_box, data.u_box)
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
        elapsed = time.perf_counter() - t0
        n = data.n
        d = np.asarray(sol.x, float) if sol.x is not None else np.full(n, np.nan)
        y = np.asarray(sol.y, float) if sol.y is not None and data.b_eq.size else np.zeros(
            data.b_eq.size)
        z = np.zeros(data.l_in.size)
        if G is not None and sol.z is not None:
            zz = np.asarray(sol.z, float)
            nu = int(keep_u.sum())
            z[keep_u] += zz[:nu]
            z[keep_l] -= zz[nu:]
        z_box = np.asarray(sol.z_box, float) if sol.z_box is not None else np.zeros(n)
        extras = sol.extras if isinstance(sol.extras, dict) else {}
        info = extras.get("info")
        iters = int(getattr(info, "iter", 0) or 0)
        status = str(getattr(info, "status", "found" if sol.found else "not found"))
        return _finish(data, QPResult(d, y, z, z_box, bool(sol.found), status, iters, elapsed))


def _sparse_first() -> set[str]:
    """qpsolvers back-ends that take only sparse matrices (they warn on dense ones)."""
    return {"osqp", "scs", "clarabel", "qpalm", "gurobi", "mosek", "highs"}


class ProxqpDirect:
    """ProxSuite's dense ProxQP object, with its infeasibility threshold and a dual warm start."""

    name = "proxqp"

    def __init__(self) -> None:
        import proxsuite  # noqa: F401  (fail here if the extra is missing)

    def solve(self, data: QPData, warm: QPResult | None = None) -> QPResult:
        """Solve one QP (box rows appended to the inequality rows)."""
        import proxsuite

        n = data.n
        C = np.vstack([data.A_in, np.eye(n)]) if data.l_in.size else np.eye(n)
        lo = np.concatenate([data.l_in, data.l_box])
        up = np.concatenate([data.u_in, data.u_box])
        big = 1e20
        lo = np.where(np.isfinite(lo), lo, -big)
        up = np.where(np.isfinite(up), up, big)
        n_eq = data.b_eq.size
        qp = proxsuite.proxqp.dense.QP(n, n_eq, C.shape[0])
        st = qp.settings
        st.eps_abs = PROXQP_EPS_ABS
        st.eps_rel = 0.0
        st.eps_primal_inf = PROXQP_EPS_PRIMAL_INF
        st.eps_dual_inf = PROXQP_EPS_PRIMAL_INF
        st.max_iter = PROXQP_MAX_ITER
        st.max_iter_in = PROXQP_MAX_ITER
        st.verbose = False
        A = data.A_eq if n_eq else None
        b = data.b_eq if n_eq else None
        t0 = time.perf_counter()
        qp.init(data.B, data.q, A, b, C, lo, up)
        if warm is not None and np.all(np.isfinite(warm.d)):
            st.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
            zw = np.concatenate([warm.z, warm.z_box]) if warm.z.size == data.l_in.size else None
            yw = warm.y if warm.y.size == n_eq else None
            qp.solve(warm.d, yw, zw)
        else:
            qp.solve()
        elapsed = time.perf_counter() - t0
        r = qp.results
        status = str(r.info.status).split(".")[-1]
        found = r.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
        zz = np.asarray(r.z, float)
        m_in = data.l_in.size
        return _finish(data, QPResult(np.asarray(r.x, float), np.asarray(r.y, float)
                                      if n_eq else np.zeros(0), zz[:m_in], zz[m_in:], found,
                                      status, int(r.info.iter), elapsed))


def qp_backend(name: str) -> QpsolversBackend | ProxqpDirect:
    """A QP back-end by name (``proxqp`` is the direct adapter, ``proxqp-qpsolvers``
    the plain qpsolvers path, any other qpsolvers name goes through qpsolvers)."""
    import qpsolvers

    if name == "proxqp":
        if "proxqp" not in qpsolvers.available_solvers:
            raise SolverError("QP back-end 'proxqp' needs proxsuite: pip install proxsuite")
        return ProxqpDirect()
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
