"""ProxSuite's dense ProxQP object, direct (see :class:`ProxqpDirect`)."""

from __future__ import annotations

import time

import numpy as np

from sbtv.solvers.qp.data import QPData, QPResult, finish_result

PROXQP_EPS_ABS = 1e-10
"""ProxQP's absolute tolerance: at QP_TOL its multipliers limited the SQP's stationarity to
~2e-6 on HS 40 and 71; ProxQP has no polishing step like OSQP's."""
PROXQP_EPS_PRIMAL_INF = 1e-9
"""ProxSuite's infeasibility threshold: its default 1e-4 declared feasible SQP subproblems
infeasible, 1e-12 ran an infeasible QP to the iteration cap (docs/solver-tuning.md)."""
PROXQP_MAX_ITER = 50
"""ProxQP outer- and inner-iteration caps (they multiply; a feasible SQP subproblem here
needs < 100 iterations in all). At 200 a degenerate combined-mode subproblem ran for tens of
milliseconds before failing (docs/solver-tuning.md)."""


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
        return finish_result(data, QPResult(r.x, r.y if n_eq else np.zeros(0), zz[:m_in], zz[m_in:],
                                      info.status == self._solved,
                                      str(info.status).split(".")[-1], int(info.iter),
                                      elapsed))
