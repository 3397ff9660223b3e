"""Declarative layer: known optima, name maps, blocks, scaling, errors."""

import numpy as np
import pytest

from sbtv.errors import ProblemError
from sbtv.problem.declare import Model
from sbtv.solvers import INF


def _hs71_like():
    # min x0 x3 (x0+x1+x2) + x2  s.t. x0x1x2x3 >= 25, sum x^2 = 40, 1 <= x <= 5  (HS 71)
    m = Model("hs71")
    x = m.variable("x", 4, lb=1, ub=5, init=[1, 5, 5, 1], scale=[1, 2, 2, 1])
    m.at_least("product", x[0] * x[1] * x[2] * x[3], 25.0, scale=10.0)
    m.equal("sphere", x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + x[3] ** 2, 40.0, scale=10.0)
    m.minimize(x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2])
    return m.compile()


def test_known_optimum_and_readback_by_name():
    prob = _hs71_like()
    sol = prob.solve()
    assert sol.success
    np.testing.assert_allclose(sol.x["x"], [1.0, 4.74299963, 3.82114998, 1.37940829],
                               rtol=1e-6)
    assert sol.objective == pytest.approx(17.0140173, rel=1e-7)
    assert sol.value("sphere") == pytest.approx(40.0, rel=1e-9)
    assert "product" in sol.active and "x" not in sol.active
    assert prob.g_labels[prob.g_index["sphere"]] == "sphere"
    assert prob.x_labels[prob.x_index["x[2]"]] == "x[2]"
    assert sol["x.x[1]"] == pytest.approx(4.74299963, rel=1e-6)
    assert sol["x"].shape == (4,)
    assert sol.is_active("product") and not sol.is_active("x.x[1]")
    with pytest.raises(ProblemError, match="no variable, constraint or entry 'y'"):
        sol["y"]


@pytest.mark.parametrize("solver", ["ipopt", "sqp-daqp", "sqp-osqp"])
def test_the_rows_read_back_are_g_at_the_solution(solver):
    """A solution's constraint values come from the verification's g(x, p) (no second
    evaluation): equal to g evaluated afresh at the returned x, by every solver; the active
    set read from them is the rows at a bound with the bound's multiplier sign."""
    prob = _hs71_like()
    sol = prob.solve(solver=solver)
    assert sol.success and sol.result.g is not None
    fresh = prob.eval_g(sol.result.x, sol.instance.p)
    for name, value in fresh.items():
        np.testing.assert_allclose(sol.g[name], value, rtol=1e-12, atol=1e-12)
    assert sol.active == ["product"] and sol.active_bounds == ["x[0]"]


def test_blocks_switch_rows_without_recompiling():
    m = Model("blk")
    x = m.variable("x", lb=-10, ub=10)
    a = m.parameter("a", default=2.0)
    with m.block("floor"):
        m.at_least("above_a", x - a, 0.0)
    m.minimize(x**2)
    prob = m.compile()
    on = prob.solve(None, None, prob.bounds(["floor"]))
    off = prob.solve(None, None, prob.bounds([]))
    assert on.value("x") == pytest.approx(2.0, abs=1e-7) and on.active == ["above_a"]
    assert off.value("x") == pytest.approx(0.0, abs=1e-7) and off.active == []
    moved = prob.solve(on, {"a": 3.0}, blocks=["floor"])
    assert moved.value("x") == pytest.approx(3.0, abs=1e-7)
    with pytest.raises(ProblemError, match="unknown blocks"):
        prob.bounds(["flor"])


def test_scaling_is_invisible_to_the_user():
    for scale in (1e-3, 1.0, 1e3):
        m = Model("sc")
        x = m.variable("x", lb=0, ub=INF, scale=scale, init=5.0)
        m.equal("c", x - 7.0, 0.0, scale=scale)
        m.maximize(-((x - 3.0) ** 2), scale=scale)
        prob = m.compile()
        sol = prob.solve({"x": 5.0})
        assert sol.value("x") == pytest.approx(7.0, rel=1e-9)
        assert sol.objective == pytest.approx(-16.0, rel=1e-7)
        # the physical multiplier of c = x - 7 = 0 for min (x - 3)^2 is -(2 (x - 3)) = -8
        # whatever the scales (CasADi signs: grad f + lam grad c = 0)
        assert sol.dual("c") == pytest.approx(-8.0, rel=1e-6)
        assert prob.sense == -1.0 and prob.objective_scale == scale


def test_declaration_errors():
    m = Model("err")
    m.variable("x")
    with pytest.raises(ProblemError, match="declared twice"):
        m.variable("x")
    with pytest.raises(ProblemError, match="scale must be positive"):
        m.variable("y", scale=0.0)
    with pytest.raises(ProblemError, match="no objective"):
        m.compile()
    import casadi as ca

    m.minimize(ca.SX.sym("stray") ** 2)
    with pytest.raises(ProblemError, match="undeclared symbols"):
        m.compile()
    with pytest.raises(ProblemError, match="cannot be an expression"):
        m.at_most("c", m.variables["x"].phys, m.parameter("q"))


def _parametric():
    # min (x - a)^2 + (y - 2)^2  s.t.  x + y <= b, x >= 0: at b < a + 2 the row is active,
    # x* = (a - 2 + b) / 2, y* = (b - a + 2) / 2
    m = Model("par")
    x = m.variable("x", lb=0.0, scale=2.0)
    y = m.variable("y", scale=0.5)
    a = m.parameter("a", default=1.0)
    b = m.parameter("b", default=1.0)
    m.at_most("budget", x + y - b, 0.0, scale=3.0)
    m.output("x_plus_2y", x + 2 * y)
    m.minimize((x - a) ** 2 + (y - 2) ** 2, scale=4.0)
    return m.compile()


def test_warm_start_from_a_solution_and_named_parameters():
    prob = _parametric()
    cold = prob.solve({"x": 0.5}, {"a": 2.0, "b": 2.0})
    assert cold.success and cold["x"] == pytest.approx(1.0, rel=1e-6)  # IPOPT's accuracy
    warm = prob.solve(cold, {"a": 2.0, "b": 2.0})
    assert warm.success and warm.result.iterations <= cold.result.iterations
    np.testing.assert_array_equal(warm.instance.x0, cold.result.x)
    assert warm.instance.lam_g0 is not None
    assert prob.solve(cold, {"a": 2.0, "b": 2.0}, duals=False).instance.lam_g0 is None
    other = _hs71_like()
    with pytest.raises(ProblemError, match="a start from problem 'par'"):
        other.solve(cold)
    twin = _parametric()  # the same declaration compiled again accepts the start
    assert twin.solve(cold, {"a": 2.0, "b": 2.0}).success
    with pytest.raises(ProblemError, match="unknown parameter 'c'"):
        prob.solve(None, {"c": 1.0})


def test_sensitivity_api_matches_finite_differences():
    prob = _parametric()
    a, b = 2.0, 2.0
    sol = prob.solve(None, {"a": a, "b": b}, prob.bounds())
    ia, ib = prob.parameter_index("a"), prob.parameter_index("b")
    # b enters the row itself, so the IFT needs no bound rate
    d = prob.solution_sensitivity(sol, [ia, ib])["x_plus_2y"]
    # x* + 2 y* = (a - 2 + b) / 2 + (b - a + 2) = (3 b - a + 2) / 2
    np.testing.assert_allclose(d, [-0.5, 1.5], rtol=1e-8)
    # the envelope theorem: d f*/d b = dL/db = -lam_budget (f* = (x*-a)^2 + (y*-2)^2)
    dl = prob.lagrangian_parameter_jacobian(sol.result.x, sol.instance.p, sol.result.lam_g)
    h = 1e-2  # f*(b) is quadratic on this active set: the central difference is exact
    fp = prob.solve(sol, {"a": a, "b": b + h}).objective
    fm = prob.solve(sol, {"a": a, "b": b - h}).objective
    fd = (fp - fm) / (2 * h)
    assert prob.sense * prob.objective_scale * dl[ib] == pytest.approx(fd, rel=1e-5)
    assert prob.physical_objective(sol.result.f) == pytest.approx(sol.objective)


def test_the_module_docstring_example_runs_as_written():
    import textwrap

    import sbtv.problem.declare as d

    doc = d.__doc__
    ns = {"Model": d.Model}
    exec(textwrap.dedent(doc[doc.index("    m = Model"):doc.index("Blocks switch")]), ns)
    sol = ns["sol"]
    # min (x - 3)^2 with x <= 2 active: x = 2, multiplier 2 (x - 3) -> +2 at the upper bound
    assert sol["x"] == pytest.approx(2.0, abs=1e-6) and sol.active == ["ceiling"]
    assert sol.dual("ceiling") == pytest.approx(2.0, rel=1e-6) and ns["again"].success
