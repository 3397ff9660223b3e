"""The SQP's compiled lean path (sbtv/solvers/sqp/lean.py): the same points as the Python
SQP, every unusual solve handed to it and counted, nothing lost where it cannot run."""

from __future__ import annotations

import numpy as np
import pytest

import sbtv
from sbtv.problem.envelope import EnvelopeSettings
from sbtv.solvers.sqp import lean


@pytest.fixture(scope="module")
def vehicle():
    return sbtv.load_vehicle("x5_e70_sbtv")


def _envelope(vehicle, mode, use_lean, **kw):
    st = EnvelopeSettings(solver="sqp-daqp", solver_options={"lean": use_lean},
                          fallback_solver="none", **kw)
    return sbtv.envelope(vehicle, mode, settings=st)


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_lean_path_gives_the_python_sqps_points(vehicle, mode):
    """Point for point the same verified optimum as the Python SQP (scaled x within 1e-6,
    PI within 1e-9), most points finished in C; the only hand-overs are QPs DAQP does not
    solve (an inconsistent linearisation: the Python SQP's elastic mode), none for the
    iteration limit or a failed line search (the C loop has the Python SQP's damping,
    retries, nonmonotone reference and second-order correction)."""
    if lean.module() is None:
        pytest.skip(f"no lean path here: {lean.UNAVAILABLE}")
    ref = _envelope(vehicle, mode, False)
    lean.reset_stats()
    got = _envelope(vehicle, mode, True)
    assert lean.STATS["lean"] >= 0.8 * len(got.points)
    assert set(lean.HANDED) <= {"QP not solved"}, lean.HANDED
    assert [p.success for p in got.points] == [p.success for p in ref.points]
    for a, b in zip(got.points, ref.points, strict=True):
        if a.success:
            assert np.abs(a.x_scaled - b.x_scaled).max() < 1e-6, a.kind
            assert a.solution.result.kkt.max() <= 1e-6
    assert got.pi == pytest.approx(ref.pi, rel=1e-9)
    lean_points = [p for p in got.points if "lean path" in p.message]
    assert lean_points and all(p.success for p in lean_points)


def test_an_unusual_solve_is_handed_to_the_python_sqp(vehicle):
    """What the lean path does not finish, the Python SQP solves again from the same start,
    and the hand-over is counted: a budget of 2 iterations from the design state (the lean
    path cannot converge in it) returns the Python SQP's own iteration-limit result; the
    straight-running start of an a_x = 0 point, which the lean path hands over here, is
    solved by the Python SQP."""
    if lean.module() is None:
        pytest.skip(f"no lean path here: {lean.UNAVAILABLE}")
    from sbtv.api import get_problem
    from sbtv.problem.envelope import EnvelopeComputer

    prob = get_problem(vehicle)
    start = {"state": prob.model.design_state(50 / 3.6, vehicle)}

    def computer(**options):
        return EnvelopeComputer(prob, vehicle, "sbtv", 50 / 3.6, 1.0, "off", EnvelopeSettings(
            solver="sqp-daqp", fallback_solver="none", stability=False,
            solver_options=options))

    lean.reset_stats()
    p = computer(max_iter=2).solve_full(-6.0, start, "grid")
    assert lean.STATS == {"lean": 0, "fallback": 1}
    assert not p.success and p.termination == "iteration_limit"
    assert "lean path" not in p.message
    lean.reset_stats()
    p = computer().solve_full(0.0, start, "grid")
    assert lean.STATS["lean"] + lean.STATS["fallback"] == 1
    assert p.success and p.solution.result.kkt.max() <= 1e-6


def test_without_the_module_the_python_sqp_solves(vehicle, monkeypatch):
    """A machine where the lean path cannot be built: the same envelope, by the Python SQP
    alone, and the reason kept."""
    monkeypatch.setattr(lean, "_MODULE", [])
    monkeypatch.setitem(lean.UNAVAILABLE, "module", "RuntimeError: no C compiler on PATH")
    monkeypatch.setattr(lean, "_PROBLEMS", lean.weakref.WeakKeyDictionary())
    lean.reset_stats()
    env = _envelope(vehicle, "sbw", True, stability=False)
    assert env.complete and lean.STATS == {"lean": 0, "fallback": 0}
    assert not any("lean path" in p.message for p in env.points)


def test_small_nlps_stay_on_the_python_path():
    """An NLP whose derivative Functions are too small to compile (a textbook problem) is
    not compiled for the lean path: the Python SQP is as fast on it."""
    import casadi as ca

    from sbtv.solvers import solve
    from sbtv.solvers.base import NLP

    x = ca.SX.sym("x", 2)
    nlp = NLP(x=x, p=ca.SX(0, 1), f=(x[0] - 1) ** 2 + (x[1] - 2) ** 2, g=x[0] + x[1],
              lbx=np.full(2, -10.0), ubx=np.full(2, 10.0), lbg=np.array([-1e20]),
              ubg=np.array([2.0]), name="tiny_lean")
    lean.reset_stats()
    res = solve(nlp, np.zeros(2), np.zeros(0), solver="sqp-daqp")
    assert res.success
    np.testing.assert_allclose(res.x, [0.5, 1.5], atol=1e-6)
    assert lean.STATS == {"lean": 0, "fallback": 0}


def test_a_cache_it_cannot_be_built_in_is_a_logged_fallback(tmp_path, monkeypatch, caplog):
    """No installed module and none can be built (its cache directory cannot be
    created): the reason is kept and logged once (a second call neither retries nor logs
    again)."""
    import logging

    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("SBTV_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(lean, "_MODULE", [])
    monkeypatch.setattr(lean, "UNAVAILABLE", {})
    monkeypatch.setattr(lean, "_installed", lambda: None)
    monkeypatch.setattr(lean, "_PROBLEMS", lean.weakref.WeakKeyDictionary())
    with caplog.at_level(logging.WARNING, logger="sbtv.solvers.sqp.lean"):
        assert lean.module() is None
        assert lean.module() is None
    assert "Error" in lean.UNAVAILABLE["module"]
    assert len([r for r in caplog.records if "lean path is not available" in r.message]) == 1


def _fresh_module_state(monkeypatch, tmp_path):
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path / "cache"))
    for name, empty in (("_MODULE", []), ("UNAVAILABLE", {}), ("ORIGIN", {})):
        monkeypatch.setattr(lean, name, empty)


def test_pip_install_built_the_module_and_it_is_the_one_in_use(monkeypatch, tmp_path):
    """``pip install`` compiled ``lean.c`` (setup.py, DAQP's headers from the build
    environment's CasADi) and stamped it with the key of this source and of the DAQP
    headers of the CasADi that runs here, so it is loaded without a first-use build (CI
    installs with a compiler; a machine without one skips)."""
    from sbtv.solvers.jit import c_compiler

    if c_compiler() is None:
        pytest.skip("no C compiler: pip install could not build the module")
    path = lean._installed()
    assert path is not None, "pip install did not build sbtv/solvers/sqp/_lean*.so"
    _fresh_module_state(monkeypatch, tmp_path)
    assert lean.module() is not None
    assert lean.ORIGIN["module"] == f"installed {path}"
    assert not (tmp_path / "cache").exists()  # nothing was compiled


def test_an_installed_module_of_another_stamp_is_not_used(monkeypatch, tmp_path):
    """The installed module's stamp no longer matches (``lean.c`` edited in an editable
    install, or another CasADi than at build time): it is not used; the module is built
    on first use under the new key."""
    from sbtv.solvers.jit import c_compiler

    if c_compiler() is None or lean._installed() is None:
        pytest.skip("no compiler or no installed module")
    key = "0123456789abcdef0123"
    monkeypatch.setattr(lean, "lean_key", lambda casadi_dir: key)
    _fresh_module_state(monkeypatch, tmp_path)
    assert lean._load(lean._installed(), key) is None
    mod = lean.module()
    assert mod is not None
    built = tmp_path / "cache" / f"sbtv_lean_sqp_{key}.so"
    assert lean.ORIGIN["module"] == f"cache {built}" and built.exists()
    assert mod[0].sbtv_lean_key().decode() == key


@pytest.fixture
def c_runs(monkeypatch):
    """What each C loop run returned (code, x, lam_g, lam_x, result, evaluation), with
    every NLP's Functions compiled however small (the lean path calls compiled ones only)."""
    if lean.module() is None:
        pytest.skip(f"no lean path here: {lean.UNAVAILABLE}")
    from sbtv.solvers import jit

    monkeypatch.setattr(jit, "MIN_INSTRUCTIONS", 0)
    runs: list = []
    original = lean.LeanProblem.solve

    def spy(self, *args):
        out = original(self, *args)
        runs.append(out)
        return out

    monkeypatch.setattr(lean.LeanProblem, "solve", spy)
    return runs


@pytest.mark.parametrize("theta", [0.1, 0.3])
def test_the_c_loop_takes_the_python_sqps_iterations_on_the_maratos_problem(theta, c_runs):
    """N&W Example 15.4, min 2 (x1^2 + x2^2 - 1) - x1 s.t. x1^2 + x2^2 = 1 from
    (cos theta, sin theta), where the full SQP step raises the l1 merit (the Maratos
    effect): the C loop (its Functions compiled although small) takes the Python SQP's
    iterations to the same point (1, 0), with and without the second-order correction, and
    the correction is what shortens the solve."""
    import casadi as ca

    from sbtv.solvers import solve
    from sbtv.solvers.base import NLP

    x = ca.SX.sym("x", 2)
    nlp = NLP(x=x, p=ca.SX(0, 1), f=2 * (x[0] ** 2 + x[1] ** 2 - 1) - x[0],
              g=x[0] ** 2 + x[1] ** 2 - 1, lbx=np.full(2, -10.0), ubx=np.full(2, 10.0),
              lbg=np.zeros(1), ubg=np.zeros(1), name=f"maratos_lean_{int(theta * 10)}")
    x0 = np.array([np.cos(theta), np.sin(theta)])
    iterations = {}
    for soc in (True, False):
        c_runs.clear()
        lean.reset_stats()
        c = solve(nlp, x0, np.zeros(0), solver="sqp-daqp", options={"soc": soc})
        assert lean.STATS == {"lean": 1, "fallback": 0} and len(c_runs) == 1
        assert (c_runs[0][4].soc_steps > 0) == soc
        py = solve(nlp, x0, np.zeros(0), solver="sqp-daqp", options={"soc": soc, "lean": False})
        assert c.success and py.success
        assert c.iterations == py.iterations
        np.testing.assert_allclose(c.x, [1.0, 0.0], atol=1e-8)
        np.testing.assert_allclose(c.x, py.x, atol=1e-9)
        # grad f + J^T lam = 0 (CasADi's sign): (3, 0) + lam (2, 0) = 0
        np.testing.assert_allclose(c.lam_g, [-1.5], atol=1e-7)
        iterations[soc] = c.iterations
    assert iterations[True] < iterations[False]


@pytest.mark.parametrize("x0, elastic", [((0.0, 0.0), 1), ((1e-3, 0.0), 3)])
def test_an_inconsistent_linearisation_takes_elastic_steps_in_c(x0, elastic, c_runs):
    """min (x1 - 2)^2 + x2^2 s.t. x1^2 + x2^2 = 1, x1 x2 <= 0.5: at (0, 0) the equality's
    Jacobian row is zero against a right-hand side of 1 (DAQP reports that QP solved; the
    recomputed residuals do not pass, as the Python SQP's check), at (1e-3, 0) the step it
    asks for is beyond the cap. The C loop takes the Python SQP's elastic steps (Sl1QP,
    whose slack hint makes CasADi's DAQP refuse the zero row's dependent start: retried
    without) and its iterations to (1, 0), with no hand-over."""
    import casadi as ca

    from sbtv.solvers import solve
    from sbtv.solvers.base import NLP

    x = ca.SX.sym("x", 2)
    nlp = NLP(x=x, p=ca.SX(0, 1), f=(x[0] - 2) ** 2 + x[1] ** 2,
              g=ca.vertcat(x[0] ** 2 + x[1] ** 2, x[0] * x[1]), lbx=np.full(2, -10.0),
              ubx=np.full(2, 10.0), lbg=np.array([1.0, -1e20]), ubg=np.array([1.0, 0.5]),
              name=f"elastic_lean_{elastic}")
    lean.reset_stats()
    c = solve(nlp, np.array(x0), np.zeros(0), solver="sqp-daqp")
    assert lean.STATS == {"lean": 1, "fallback": 0}
    assert c_runs[0][4].elastic_steps == elastic
    py = solve(nlp, np.array(x0), np.zeros(0), solver="sqp-daqp", options={"lean": False})
    assert sum(row["elastic"] for row in py.log) == elastic
    assert c.success and py.success and c.iterations == py.iterations
    np.testing.assert_allclose(c.x, [1.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(c.x, py.x, atol=1e-9)


def test_the_verification_reuses_the_c_loops_last_evaluation(monkeypatch, c_runs):
    """A point the C loop converged at is verified from the C loop's own evaluation of it
    (g, grad f, jac g and the Lagrangian's Hessian at the returned multipliers): the KKT
    residuals and the second-order check are recomputed, nothing is evaluated again, the
    evaluation is not kept with the result, and it equals a fresh evaluation."""
    import casadi as ca

    from sbtv.solvers import solve
    from sbtv.solvers.base import NLP, kkt_residuals

    x = ca.SX.sym("x", 3)
    nlp = NLP(x=x, p=ca.SX.sym("p", 1), f=(x[0] - 1) ** 2 + x[1] ** 4 + x[0] * x[2],
              g=ca.vertcat(ca.sin(x[0]) * x[1] + x[2] ** 2, x[0] + x[1] * x[2]),
              lbx=np.full(3, -5.0), ubx=np.full(3, 5.0), lbg=np.array([1.0, -1e20]),
              ubg=np.array([1.0, 2.0]), name="verify_from_lean")
    fresh_values, fresh_hessian = nlp.values, nlp.hessian
    calls = []
    monkeypatch.setattr(nlp, "values", lambda *a: calls.append("values") or fresh_values(*a))
    monkeypatch.setattr(nlp, "hessian", lambda *a: calls.append("hess") or fresh_hessian(*a))
    p = np.array([0.5])
    lean.reset_stats()
    res = solve(nlp, np.array([0.5, 1.0, 0.5]), p, solver="sqp-daqp")
    assert lean.STATS == {"lean": 1, "fallback": 0} and res.success
    assert calls == [] and res.evaluation is None
    g, gf, jg, hess = c_runs[0][5]
    for a, b in zip((g, gf, jg), fresh_values(res.x, p), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(hess, fresh_hessian(res.x, p, res.lam_g), rtol=1e-12,
                               atol=1e-12)
    b = {"lbx": nlp.lbx, "ubx": nlp.ubx, "lbg": nlp.lbg, "ubg": nlp.ubg}
    again = kkt_residuals(fresh_values(res.x, p), res.x, res.lam_g, res.lam_x, **b)
    assert again.max() == pytest.approx(res.kkt.max(), abs=1e-12)
