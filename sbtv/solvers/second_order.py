"""The second-order part of a verified solution: a KKT point is a local minimum only if the
Lagrangian's curvature is not negative along the directions the constraints leave free.

At a first-order point x* with multipliers (CasADi signs: L = f + lam_g . g + lam_x . x),
the second-order necessary condition (Nocedal & Wright, *Numerical Optimization*, 2nd ed.,
Theorem 12.5) asks

    d^T H d >= 0   for every d in the critical cone C(x*),   H = hess_x L(x*, lam),

    C = { d :  grad c_i . d = 0  for the equalities and the strongly active bounds
                                  (|lam_i| > 0),
               grad c_i . d >= 0 (lower) / <= 0 (upper) for the weakly active ones }.

The check here is *sound*, never refusing a local minimum: with Z a basis of the null space
of the strongly active rows' gradients A, an eigenvector v of the reduced Hessian Z^T H Z
with eigenvalue below -tau gives d = Z v; if d or -d also satisfies every weakly active
row's inequality (it is in C), the point is a stationary point that is *not* a local
minimum (a saddle or a maximum), and :func:`negative_curvature` says so. When negative
curvature exists only along directions that leave C (possible with two or more weakly
active rows), the cone test would need a copositivity check, which is not attempted: the
point passes, as it did before this check.

Tolerances: a row is active within ``KKT_TOL * max(1, |bound|)`` of its bound, strongly
active when its multiplier exceeds ``MULTIPLIER_TOL`` (scaled like the stationarity, by
``max(1, |grad f|_inf)``); curvature counts as negative below ``-CURVATURE_TOL * max(1,
|H|_max)`` (1e-3 of the Hessian's scale, see :data:`CURVATURE_TOL`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sbtv.solvers.base import INF, KKT_TOL

MULTIPLIER_TOL = 1e-6
"""A multiplier above this (relative to ``max(1, |grad f|_inf)``) makes its row strongly
active (its gradient direction is then fixed in the critical cone)."""
CURVATURE_TOL = KKT_TOL ** 0.5
"""Curvature (an eigenvalue of the reduced Hessian) below ``-CURVATURE_TOL * max(1,
|H|_max)`` is negative: 1e-3 of the Hessian's scale, the square root of the first-order
tolerance. A maximum or a saddle worth the name (-2 for min -x^2) is far below it; nearly
flat directions are not refused: at two points IPOPT solves of the all-in architecture's
velocity-frame envelope (100 km/h, redundant wheel torques) the reduced Hessian had
-1.0e-5 and -8.6e-6, a gain of ~5e-6 in the scaled objective over a unit scaled step, and a
tolerance of 1e-6 made that envelope incomplete (the fresh-clone CI run of 2026-12-22)."""


def _active(v: np.ndarray, lb: np.ndarray, ub: np.ndarray, lam: np.ndarray, lam_tol: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(strong, weak, sign) of rows with values ``v``: strongly active rows (equalities,
    or at a bound with a multiplier above ``lam_tol``), weakly active ones (at a bound, with
    a multiplier below it), and each weak row's feasible side (+1: the direction must not
    decrease the row, at its lower bound; -1: not increase it)."""
    tol_l = KKT_TOL * np.maximum(1.0, np.abs(lb))
    tol_u = KKT_TOL * np.maximum(1.0, np.abs(ub))
    at_lb = (lb > -INF) & (v - lb <= tol_l)
    at_ub = (ub < INF) & (ub - v <= tol_u)
    eq = at_lb & at_ub
    big = np.abs(lam) > lam_tol
    strong = eq | ((at_lb | at_ub) & big)
    weak = (at_lb | at_ub) & ~strong
    sign = np.where(at_lb, 1.0, -1.0)
    return strong, weak, sign


def negative_curvature(x: np.ndarray, g: np.ndarray, grad_f: np.ndarray, jac_g: np.ndarray,
                       hess: Callable[[], np.ndarray], lam_g: np.ndarray, lam_x: np.ndarray,
                       lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray, ubg: np.ndarray
                       ) -> str:
    """Why the first-order point is not a local minimum, or "" when the sound check finds
    nothing (see the module docstring).

    Parameters
    ----------
    x, g : numpy.ndarray
        The point and g(x).
    grad_f, jac_g : numpy.ndarray
        grad f(x) (nx,) and the dense jac g(x) (ng, nx).
    hess : callable
        Returns the dense, symmetric Hessian of the Lagrangian f + lam_g . g (nx, nx);
        called only when the active constraints leave a free direction (at most QSS
        points they fix every one, and the Hessian is not evaluated).
    lam_g, lam_x : numpy.ndarray
        Multipliers (CasADi signs).
    lbx, ubx, lbg, ubg : numpy.ndarray
        The solve's bounds (``±INF`` for none).
    """
    nx = x.size
    lam_tol = MULTIPLIER_TOL * max(1.0, float(np.abs(grad_f).max(initial=0.0)))
    sx, wx, sgx = _active(x, lbx, ubx, lam_x, lam_tol)
    sg, wg, sgg = _active(g, lbg, ubg, lam_g, lam_tol)
    eye = np.eye(nx)

    def rank(s: np.ndarray) -> int:
        return int((s > 1e-10 * max(1.0, float(s[0]))).sum()) if s.size else 0

    # A = [jac_g[strong]; the unit rows of the strongly active bounds]: its null space is
    # d = 0 on those bounds' variables and the null space of jac_g[strong]'s other columns
    # (rank A = #bounds + rank of those columns), so only that smaller block is decomposed
    free = ~sx
    A = jac_g[sg][:, free]
    n_free = int(free.sum())
    if n_free == 0 or (A.shape[0] >= n_free
                       and rank(np.linalg.svd(A, compute_uv=False)) == n_free):
        return ""  # the active constraints fix every direction (singular values alone)
    if A.shape[0]:
        _, s, vt = np.linalg.svd(A, full_matrices=True)
        null = vt[rank(s):].T
    else:
        null = np.eye(n_free)
    # not empty: a full column rank A returned above, so rank(s) < n_free here
    Z = np.zeros((nx, null.shape[1]))
    Z[free] = null
    H = hess()
    scale = max(1.0, float(np.abs(H).max(initial=0.0)))
    w, V = np.linalg.eigh(Z.T @ H @ Z)
    W = np.vstack([jac_g[wg] * sgg[wg, None], eye[wx] * sgx[wx, None]])
    ok = 1e-9 * max(1.0, float(np.abs(W).max(initial=0.0)))
    for k in np.flatnonzero(w < -CURVATURE_TOL * scale):
        slack = W @ (Z @ V[:, k])
        if np.all(slack >= -ok) or np.all(-slack >= -ok):
            return (f"a stationary point, not a local minimum: curvature {w[k]:.3g} of the "
                    f"Lagrangian along a direction the active constraints leave free "
                    f"(reduced Hessian of {Z.shape[1]} free directions)")
    return ""
