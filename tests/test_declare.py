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
    sol = prob.solve(prob.x0(), prob.p(), prob.bounds())
    assert sol.success
    np.testing.assert_allclose(sol.x["x"], [1.0, 4.74299963, 3.82114998, 1.37940829],
                               rtol=1e-6)
    assert sol.objective == pytest.approx(17.0140173, rel=1e-7)
    assert sol.value("sphere") == pytest.approx(40.0, rel=1e-9)
    assert "product" in sol.active and "x" not in sol.active
    assert prob.g_labels[prob.g_index["sphere"]] == "sphere"
    assert prob.x_labels[prob.x_index["x[2]"]] == "x[2]"


def test_blocks_switch_rows_without_recompiling():
    m = Model("blk")
    x = m.variable("x", lb=-10, ub=10)
    a = m.parameter("a", default=2.0)
    with m.block("floor"):
        m.at_least("above_a", x - a, 0.0)
    m.minimize(x**2)
    prob = m.compile()
    on = prob.solve(prob.x0(), prob.p(), prob.bounds(["floor"]))
    off = prob.solve(prob.x0(), prob.p(), prob.bounds([]))
    assert on.value("x") == pytest.approx(2.0, abs=1e-7) and on.active == ["above_a"]
    assert off.value("x") == pytest.approx(0.0, abs=1e-7) and off.active == []
    moved = prob.solve(prob.x0(), prob.p({"a": 3.0}), prob.bounds(["floor"]))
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
        sol = prob.solve(prob.x0(), prob.p(), prob.bounds())
        assert sol.value("x") == pytest.approx(7.0, rel=1e-9)
        assert sol.objective == pytest.approx(-16.0, rel=1e-7)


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
