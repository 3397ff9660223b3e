"""``success`` means verified: no solver's result is OPTIMAL unless the scaled KKT residuals
recomputed by sbtv hold, and inconsistent data is refused before any solver runs."""

import casadi as ca
import numpy as np
import pytest

from sbtv.errors import ProblemError
from sbtv.solvers import (
    INF,
    KKT_TOL,
    NLP,
    SolutionStatus,
    SolveResult,
    TerminationCondition,
    available_solvers,
    register,
    solve,
)
from sbtv.solvers.base import KKTResiduals

ALL = [s for s in available_solvers() if not s.startswith("fake")]


def _nlp(name, n, f, g=None, lbg=(), ubg=(), lbx=None, ubx=None):
    x = ca.SX.sym("x", n)
    gg = ca.vertcat(*g(x)) if g else ca.SX(0, 1)
    return NLP(x=x, p=ca.SX(0, 1), f=f(x), g=gg,
               lbx=np.full(n, -INF) if lbx is None else np.asarray(lbx, float),
               ubx=np.full(n, INF) if ubx is None else np.asarray(ubx, float),
               lbg=np.asarray(lbg, float), ubg=np.asarray(ubg, float), name=name)


def degenerate_problems():
    """(name, nlp, x0): small NLPs where a back-end may claim more than holds."""
    return [
        # complementarity: min x0 + x1 s.t. x0 * x1 = 0, x >= 0 (MPCC-like, no strict
        # complementarity at the origin)
        ("complementarity",
         _nlp("compl", 2, lambda x: x[0] + x[1], lambda x: [x[0] * x[1]], [0.0], [0.0],
              lbx=[0, 0]), np.array([1.0, 1.0])),
        # LICQ fails: the only feasible point of x^2 <= 0 has a zero constraint gradient
        ("licq", _nlp("licq", 1, lambda x: x[0], lambda x: [x[0] ** 2], [-INF], [0.0]),
         np.array([0.5])),
        # unbounded below, with no KKT point anywhere (a saddle would pass a first-order
        # check: -x0 - x1^2 on x0 - x1 <= 1 has one at (0.5, -0.5))
        ("unbounded", _nlp("unb", 2, lambda x: -x[0] - 2 * x[1] + 0.1 * x[0] * x[1],
                           lambda x: [x[0] - x[1]], [-INF], [1.0], lbx=[0, 0]),
         np.array([0.0, 0.0])),
        # infeasible: x >= 1 and x <= 0
        ("infeasible", _nlp("inf", 1, lambda x: x[0] ** 2, lambda x: [x[0], x[0]],
                            [1.0, -INF], [INF, 0.0]), np.array([0.5])),
        # duplicated equality rows
        ("duplicated", _nlp("dup", 2, lambda x: x[0] ** 2 + x[1] ** 2,
                            lambda x: [x[0] + x[1] - 1, x[0] + x[1] - 1, 2 * x[0] + 2 * x[1] - 2],
                            [0, 0, 0], [0, 0, 0]), np.array([3.0, -1.0])),
    ]


@pytest.mark.parametrize("solver", ALL)
@pytest.mark.parametrize("case", degenerate_problems(), ids=lambda c: c[0])
def test_no_success_without_kkt(case, solver):
    name, nlp, x0 = case
    res = solve(nlp, x0, np.zeros(0), solver=solver)
    kkt = nlp.kkt(res.x, np.zeros(0), res.lam_g, res.lam_x, nlp.lbx, nlp.ubx, nlp.lbg,
                  nlp.ubg)
    if res.success:
        assert kkt.max() <= KKT_TOL, (solver, name, kkt, res.message)
    if name in ("unbounded", "infeasible"):
        assert not res.success, (solver, name, res.message)
    if name == "duplicated" and res.success:
        np.testing.assert_allclose(res.x, [0.5, 0.5], atol=1e-6)


def _fake(nlp, x0, p, b, lam_g0=None, lam_x0=None, options=None, name="fake"):
    """A back-end that claims optimality at its starting point, whatever it is."""
    return SolveResult(solver=name, x=np.asarray(x0, float), lam_g=np.zeros(nlp.ng),
                       lam_x=np.zeros(nlp.nx), f=0.0, termination=TerminationCondition.CONVERGED,
                       status=SolutionStatus.OPTIMAL, iterations=0, build_time=0.0,
                       solve_time=0.0, kkt=KKTResiduals(0.0, 0.0, 0.0), message="optimal")


def test_a_back_ends_claim_is_recomputed():
    register("fake-optimal", _fake)
    nlp = _nlp("q", 1, lambda x: (x[0] - 2) ** 2, lambda x: [x[0]], [-INF], [1.0])
    bad = solve(nlp, [0.0], np.zeros(0), solver="fake-optimal")   # stationarity fails
    assert bad.status is SolutionStatus.FEASIBLE and not bad.success
    assert "not verified" in bad.message and "stationarity" in bad.message
    assert bad.kkt.stationarity > KKT_TOL
    infeasible = solve(nlp, [3.0], np.zeros(0), solver="fake-optimal")  # g = 3 > 1
    assert infeasible.status is SolutionStatus.NO_SOLUTION
    assert "primal" in infeasible.message
    good = solve(_nlp("z", 1, lambda x: x[0] ** 2), [0.0], np.zeros(0), solver="fake-optimal")
    assert good.success


@pytest.mark.parametrize("solver", ALL)
@pytest.mark.parametrize("what", ["lbx>ubx", "lbg>ubg", "nan x0", "nan bound", "nan p",
                                  "shape"])
def test_inconsistent_data_refused_before_any_solver_runs(solver, what):
    x = ca.SX.sym("x", 2)
    p = ca.SX.sym("p")
    nlp = NLP(x=x, p=p, f=ca.sumsqr(x - p), g=x[0] + x[1], lbx=np.full(2, -INF),
              ubx=np.full(2, INF), lbg=np.zeros(1), ubg=np.ones(1), name="bad")
    x0, pv = np.zeros(2), np.ones(1)
    b = {"lbx": nlp.lbx.copy(), "ubx": nlp.ubx.copy(), "lbg": nlp.lbg.copy(),
         "ubg": nlp.ubg.copy()}
    expect = {"lbx>ubx": "lbx\\[1\\] = 2 > ubx\\[1\\] = 1", "lbg>ubg": "lbg\\[0\\]",
              "nan x0": "x0\\[0\\]", "nan bound": "ubg\\[0\\]", "nan p": "p\\[0\\]",
              "shape": "x0 has shape"}[what]
    if what == "lbx>ubx":
        b["lbx"][1], b["ubx"][1] = 2.0, 1.0
    elif what == "lbg>ubg":
        b["lbg"][0], b["ubg"][0] = 1.0, 0.0
    elif what == "nan x0":
        x0[0] = np.nan
    elif what == "nan bound":
        b["ubg"][0] = np.nan
    elif what == "nan p":
        pv[0] = np.nan
    else:
        x0 = np.zeros(3)
    with pytest.raises(ProblemError, match=expect):
        solve(nlp, x0, pv, solver=solver, bounds=b)


# ---------------------------------------------------------------- second order (issue #28)
def test_a_stationary_maximum_is_not_a_success():
    """min -x^2 s.t. x >= 0 from x0 = 0: x = 0 is a KKT point (grad f = 0, lam = 0) and
    a local maximum. CasADi's sqpmethod reported success there; verification now refuses
    it (the second-order necessary condition fails along d = +1, which the weakly active
    bound leaves free)."""
    nlp = _nlp("negquad", 1, lambda x: -x[0] ** 2, lbx=[0.0])
    for solver in ("casadi-sqpmethod", "sqp-daqp"):
        res = solve(nlp, np.array([0.0]), np.zeros(0), solver=solver)
        assert res.x[0] == 0.0 and res.kkt.max() <= KKT_TOL       # first order holds
        assert not res.success and res.status is SolutionStatus.FEASIBLE, solver
        assert "not a local minimum" in res.message


def _check(nlp, x, lam_g, lam_x):
    from sbtv.solvers.second_order import negative_curvature

    x = np.asarray(x, float)
    g, gf, jg = nlp.values(x, np.zeros(0))
    return negative_curvature(x, g, gf, jg,
                              lambda: nlp.hessian(x, np.zeros(0), np.asarray(lam_g, float)),
                              np.asarray(lam_g, float),
                              np.asarray(lam_x, float), nlp.lbx, nlp.ubx, nlp.lbg, nlp.ubg)


def test_the_second_order_check_on_known_points():
    """Minima pass, saddles and maxima are named, with the constraints' curvature signed as
    CasADi's multipliers are (L = f + lam_g . g + lam_x . x)."""
    # the minimum of x^2 on x >= 0, and -x^2 held by a strongly active bound x <= 1
    assert _check(_nlp("q", 1, lambda x: x[0] ** 2, lbx=[0.0]), [0.0], [], [0.0]) == ""
    assert _check(_nlp("q", 1, lambda x: -x[0] ** 2, ubx=[1.0]), [1.0], [], [2.0]) == ""
    # an equality fixes x entirely: no free direction
    assert _check(_nlp("q", 1, lambda x: -x[0] ** 2, lbx=[0.0], ubx=[0.0]), [0.0], [],
                  [0.0]) == ""
    # x1 x2 on x1 = x2 (f = x1^2 there: a minimum) and on x1 = -x2 (-x1^2: a maximum)
    on = _nlp("s", 2, lambda x: x[0] * x[1], lambda x: [x[0] - x[1]], [0.0], [0.0])
    assert _check(on, [0.0, 0.0], [0.0], [0.0, 0.0]) == ""
    off = _nlp("s", 2, lambda x: x[0] * x[1], lambda x: [x[0] + x[1]], [0.0], [0.0])
    assert "not a local minimum" in _check(off, [0.0, 0.0], [0.0], [0.0, 0.0])
    # a nonlinear constraint's curvature: min -x2 on the unit disc at (0, 1) is a minimum
    # (lam = +1/2 on the active upper bound, H = 2 lam I); min x2 outside the disc at
    # (0, 1) is not (lam = -1/2 on the lower bound, H = -I along the circle)
    disc = _nlp("d", 2, lambda x: -x[1], lambda x: [x[0] ** 2 + x[1] ** 2], [-INF], [1.0])
    assert _check(disc, [0.0, 1.0], [0.5], [0.0, 0.0]) == ""
    out = _nlp("d", 2, lambda x: x[1], lambda x: [x[0] ** 2 + x[1] ** 2], [1.0], [INF])
    assert "not a local minimum" in _check(out, [0.0, 1.0], [-0.5], [0.0, 0.0])


def test_the_second_order_check_with_a_bound_and_a_row_through_the_same_variable():
    """-x0^2 + x1 x2 at (1, 0, 0) with x0 <= 1 strongly active (lam_x0 = 2) and one
    equality through x0, x1 and x2: the bound fixes x0 (its -2 curvature does not count)
    and the row leaves one direction in (x1, x2): (1, 1) on x0 + x1 - x2 = 1 (x1 x2 = t^2,
    a minimum), (1, -1) on x0 + x1 + x2 = 1 (-t^2, not one). The null space is taken of the
    row's columns outside the bound's variable, embedded back (``negative_curvature``)."""
    f = lambda x: -x[0] ** 2 + x[1] * x[2]  # noqa: E731
    on = _nlp("b", 3, f, lambda x: [x[0] + x[1] - x[2]], [1.0], [1.0], ubx=[1.0, INF, INF])
    off = _nlp("b", 3, f, lambda x: [x[0] + x[1] + x[2]], [1.0], [1.0], ubx=[1.0, INF, INF])
    assert _check(on, [1.0, 0.0, 0.0], [0.0], [2.0, 0.0, 0.0]) == ""
    why = _check(off, [1.0, 0.0, 0.0], [0.0], [2.0, 0.0, 0.0])
    assert "not a local minimum" in why and "1 free directions" in why
    # the check alone (not a KKT point then): with lam_x0 = 0 the bound is only weakly
    # active, x0 is free too and -x0^2 is flagged
    assert "not a local minimum" in _check(on, [1.0, 0.0, 0.0], [0.0], [0.0, 0.0, 0.0])


def test_the_second_order_check_never_refuses_a_cone_minimum():
    """x1^2 + x2^2 + 6 x1 x2 on x >= 0 has a local minimum at the origin with both bounds
    weakly active; its Hessian's negative curvature (-4 along (1, -1)) leaves the cone
    both ways, so the (sound, not complete) check passes the point."""
    nlp = _nlp("cone", 2, lambda x: x[0] ** 2 + x[1] ** 2 + 6 * x[0] * x[1], lbx=[0.0, 0.0])
    assert _check(nlp, [0.0, 0.0], [], [0.0, 0.0]) == ""
    res = solve(nlp, np.zeros(2), np.zeros(0), solver="sqp-daqp")
    assert res.success, res.message
