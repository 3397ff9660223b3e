"""Custom SQP: published optima and KKT on HS problems for every back-end, Maratos,
inconsistent linearisations, infeasible and unbounded problems, the registry."""

import casadi as ca
import numpy as np
import pytest
from hs_problems import RefProblem, _make, hs_problems, maratos

from sbtv.errors import SolverError
from sbtv.solvers import (
    INF,
    NLP,
    SolutionStatus,
    TerminationCondition,
    available_solvers,
    solve,
)
from sbtv.solvers.qp import installed_qp_backends
from sbtv.solvers.sqp.settings import BUDGET_AFTER, MIN_BUDGET

SQP_SOLVERS = [f"sqp-{qp}" for qp in installed_qp_backends()]
KKT_TOL = 1e-6


def test_registry_names_every_installed_backend():
    import qpsolvers

    names = available_solvers()
    assert {"ipopt", "casadi-sqpmethod", "sqp-osqp", "sqp-proxqp"} <= set(names)
    # one SQP per QP solver qpsolvers finds installed (asked of qpsolvers itself, not of
    # the function the registry was built from), and each of them actually solves
    assert {n for n in names if n.startswith("sqp-")} == {
        f"sqp-{q}" for q in qpsolvers.available_solvers}
    for name in (n for n in names if n.startswith("sqp-")):
        assert solve(maratos().nlp, [1.0, 0.0], np.zeros(0), solver=name).success, name
    with pytest.raises(SolverError, match=r"unknown solver 'sqp-gurobi'.*available: .*sqp-osqp"):
        solve(maratos().nlp, [1.0, 0.0], np.zeros(0), solver="sqp-gurobi")


@pytest.mark.parametrize("solver", SQP_SOLVERS + ["ipopt"])
@pytest.mark.parametrize("prob", hs_problems(), ids=lambda p: p.name)
def test_hock_schittkowski(prob: RefProblem, solver):
    res = solve(prob.nlp, prob.x0, np.zeros(0), solver=solver)
    assert res.status is SolutionStatus.OPTIMAL, (res.message, res.kkt)
    assert res.f == pytest.approx(prob.f_opt, rel=1e-6, abs=1e-6)
    if prob.x_opt is not None:
        # at a weakly active bound (zero multiplier) the error in x goes as the square
        # root of the objective error, so an interior-point x sits ~sqrt(tol) inside
        atol = 1e-4 if prob.name == "weakly_active" else 2e-5
        np.testing.assert_allclose(res.x, prob.x_opt, atol=atol)
    b = {"lbx": prob.nlp.lbx, "ubx": prob.nlp.ubx, "lbg": prob.nlp.lbg, "ubg": prob.nlp.ubg}
    kkt = prob.nlp.kkt(res.x, np.zeros(0), res.lam_g, res.lam_x, **b)  # recomputed here
    assert kkt.max() <= KKT_TOL


@pytest.mark.parametrize("soc_method", ["least_squares", "qp"])
@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_maratos_full_steps_with_second_order_correction(solver, soc_method):
    pr = maratos()
    # start near x* = (1, 0) with the optimal multiplier (CasADi sign: lam = -3/2)
    res = solve(pr.nlp, pr.x0, np.zeros(0), solver=solver, lam_g0=np.array([-1.5]),
                lam_x0=np.zeros(2), options={"soc_method": soc_method})
    assert res.success and res.f == pytest.approx(-1.0, abs=1e-9)
    assert all(row["alpha"] == 1.0 for row in res.log)      # never backtracked
    assert any(row["soc"] for row in res.log)              # thanks to the correction
    assert res.iterations <= 8
    off = solve(pr.nlp, pr.x0, np.zeros(0), solver=solver, lam_g0=np.array([-1.5]),
                lam_x0=np.zeros(2), options={"soc": False, "nonmonotone": 1})
    assert any(row["alpha"] < 1.0 for row in off.log)       # the Maratos effect itself


@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_the_watchdog_takes_the_full_steps_the_maratos_effect_rejects(solver):
    """N&W §15.6: without the second-order correction and with a monotone merit, every full
    step is rejected and the solve crawls (backtracked to 1/4); with a progress window of
    two iterations it ends ``stalled``. With the watchdog, the window's end switches it on:
    it takes the rejected full step and accepts where the next iterations lead, since they
    reach the sufficient decrease the full step had to give; full steps from then on, the
    solution (1, 0), and no return to the point before the relaxed step."""
    pr = maratos()
    seen = []

    def spy(st):
        seen.append(dict(st.watchdog))
        return False

    def run(watchdog):
        return solve(pr.nlp, pr.x0, np.zeros(0), solver=solver, lam_g0=np.array([-1.5]),
                     lam_x0=np.zeros(2), options={"soc": False, "nonmonotone": 1,
                                                  "progress_window": 2, "callback": spy,
                                                  "watchdog": watchdog})

    off = run(False)
    assert not off.success and off.termination.value == "stalled"
    assert seen[-1] == {"tried": 0, "failed": 0}
    seen.clear()
    res = run(True)
    # f = 2 c(x) - x1: f within 2 tol_primal (1e-8) of -1 at a verified point
    assert res.success and res.f == pytest.approx(-1.0, abs=2e-8)
    np.testing.assert_allclose(res.x, [1.0, 0.0], atol=1e-8)
    assert seen[-1] == {"tried": 1, "failed": 0}
    first = next(k for k, d in enumerate(seen) if d["tried"])
    assert [row["alpha"] for row in res.log[:2]] == [0.25, 0.25]  # the crawl before it
    assert all(row["alpha"] == 1.0 for row in res.log[first:])


def _square_bound_problem():
    # min x^2  s.t.  x^2 >= 4,  0 <= x <= 10: at x0 = 0.1 the linearisation asks for
    # d >= 19.95 while the bound allows d <= 9.9 -> inconsistent QP
    return _make("inconsistent", 1, lambda x: x[0] ** 2, [("ge", lambda x: x[0] ** 2 - 4)],
                 [0.1], 4.0, [2.0], lbx=[0.0], ubx=[10.0])


@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_inconsistent_linearisation_recovers(solver):
    pr = _square_bound_problem()
    res = solve(pr.nlp, pr.x0, np.zeros(0), solver=solver)
    assert res.success and res.x[0] == pytest.approx(2.0, abs=1e-7)
    assert res.log[0]["elastic"] == 1.0
    # the elastic QP and the merit share one penalty (Sl1QP): the elastic multipliers,
    # which sit at that penalty, must not raise it further (they had raised it 1.5-fold
    # per elastic step, and 15-fold with the slacks at 10 nu)
    from sbtv.solvers.sqp.settings import ELASTIC_PENALTY

    assert max(row["penalty"] for row in res.log) == ELASTIC_PENALTY


@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_infeasible_problem_ends_infeasible(solver):
    pr = _make("infeasible", 1, lambda x: x[0] ** 2, [("ge", lambda x: -x[0] ** 2 - 1)],
               [1.0], 0.0)
    res = solve(pr.nlp, pr.x0, np.zeros(0), solver=solver)
    assert res.termination is TerminationCondition.INFEASIBLE
    assert res.status is SolutionStatus.INFEASIBLE and not res.success


@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_unbounded_problem_has_clear_status(solver):
    x = ca.SX.sym("x")
    nlp = NLP(x=x, p=ca.SX(0, 1), f=-x, g=ca.SX(0, 1), lbx=np.zeros(1), ubx=np.full(1, INF),
              lbg=np.zeros(0), ubg=np.zeros(0), name="unbounded")
    res = solve(nlp, [1.0], np.zeros(0), solver=solver)
    assert res.termination is TerminationCondition.UNBOUNDED
    assert res.status is SolutionStatus.NO_SOLUTION and "unbounded" in res.message


def test_bfgs_option_solves_hs071():
    pr = next(p for p in hs_problems() if p.name == "hs071")
    res = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-osqp", options={"hessian": "bfgs"})
    assert res.success and res.f == pytest.approx(pr.f_opt, rel=1e-6)


def test_a_callback_sees_every_step_and_can_stop_the_solve():
    """The loop's state object (SQPState), updated by each iteration, goes to the callback
    after every accepted step, as scipy's trust-constr passes its state; a true return ends
    the solve there, saying so."""
    pr = next(p for p in hs_problems() if p.name == "hs071")
    seen = []

    def watch(state):
        seen.append((state.iteration, state.f, state.x.copy(), state.kkt.max()))
        return False

    res = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-daqp", options={"callback": watch})
    plain = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-daqp")
    assert res.success and len(seen) == len(res.log) == len(plain.log)
    assert [s[0] for s in seen] == [row["iter"] for row in res.log]
    assert [s[1] for s in seen] == [row["f"] for row in res.log]
    np.testing.assert_array_equal(seen[-1][2], res.x)   # the last step's iterate is the result
    np.testing.assert_array_equal(res.x, plain.x)       # watching changes nothing
    stopped = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-daqp",
                    options={"callback": lambda state: len(state.log) >= 2})
    assert not stopped.success and len(stopped.log) == 2
    assert stopped.message.startswith("stopped by the callback")


def test_a_paused_process_does_not_end_a_solve():
    """The scaled time budget counts the solve's own CPU time: a solve whose process is
    paused (descheduled on a loaded machine, simulated by sleeping 0.1 s in the callback
    after each step once the budget is set, twice the smallest budget) converges to the
    same point, where a wall-clock budget ended it as a time limit (HS 26 by sqp-quadprog
    failed so once in the full suite)."""
    import time

    pr = next(p for p in hs_problems() if p.name == "hs071")
    plain = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-daqp")
    assert len(plain.log) > BUDGET_AFTER  # the budget is set, then the pauses come

    def pause(state):  # once the budget is set from the first iterations' cost
        if state.iteration >= BUDGET_AFTER:
            time.sleep(2 * MIN_BUDGET)

    paused = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-daqp",
                   options={"callback": pause})
    assert paused.success and paused.termination == plain.termination
    assert paused.solve_time > 2 * MIN_BUDGET
    np.testing.assert_array_equal(paused.x, plain.x)


def test_unknown_option_is_named():
    with pytest.raises(SolverError, match="unknown SQP options \\['max_iters'\\]"):
        solve(maratos().nlp, [1.0, 0.0], np.zeros(0), solver="sqp-osqp",
              options={"max_iters": 3})


def test_iteration_table_is_logged_with_one_row_per_iteration(caplog):
    pr = next(p for p in hs_problems() if p.name == "hs014")
    with caplog.at_level("INFO", logger="sbtv.solvers.sqp"):
        res = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-osqp", options={"verbosity": 1})
    lines = [r.getMessage() for r in caplog.records if r.name == "sbtv.solvers.sqp"]
    assert lines[0].split()[:3] == ["iter", "objective", "primal"]
    assert len(lines) == 1 + len(res.log)  # a header, then every iteration
    for row, line in zip(res.log, lines[1:], strict=True):
        assert int(line.split()[0]) == row["iter"]
        assert float(line.split()[1]) == pytest.approx(row["f"], rel=1e-6)
        assert line.split()[-1] in {"exact", "inexact", "elastic", "+soc"}
    caplog.clear()
    solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-osqp")  # verbosity 0: silent
    assert not [r for r in caplog.records if r.name == "sbtv.solvers.sqp"]


def test_jit_twin_matches_interpreted(tmp_path, monkeypatch):
    """The compiled, cached Function gives the interpreted one's numbers; no compiler ->
    clean fallback with the reason recorded."""
    import sbtv.solvers.jit as jit

    monkeypatch.setenv("SBTV_CACHE", str(tmp_path))
    monkeypatch.setattr(jit, "MIN_INSTRUCTIONS", 0)
    x = ca.SX.sym("x", 3)
    fn = ca.Function("tiny", [x], [ca.sin(x[0]) * x[1] + x[2] ** 3, ca.jacobian(x * x[0], x)])
    comp = jit.compiled(fn)
    assert comp is not fn and list(tmp_path.glob("tiny_*.so"))
    for v in ([0.1, 2.0, -1.0], [3.0, -0.5, 0.25]):
        for a, b in zip(comp(v), fn(v), strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-14)
    monkeypatch.setattr(jit.shutil, "which", lambda name: None)
    assert jit.compiled(fn) is fn and "no C compiler" in jit.LAST_FALLBACK["tiny"]


def test_kkt_residuals_follow_their_definition():
    """KKTEvaluator (the SQP's per-solve residuals, and NLP.kkt) against the definition of
    KKTResiduals written out component by component: bound violation, scaled stationarity,
    |lam| x distance to the bound the multiplier's sign names (1e3 |lam| without one)."""
    from sbtv.solvers.base import KKTEvaluator

    pr = next(p for p in hs_problems() if p.name == "hs071")
    nlp = pr.nlp
    rng = np.random.default_rng(3)
    for _ in range(20):
        b = {"lbx": np.where(rng.random(nlp.nx) < 0.3, -INF, rng.normal(size=nlp.nx)),
             "ubx": np.where(rng.random(nlp.nx) < 0.3, INF, 2 + rng.normal(size=nlp.nx)),
             "lbg": np.where(rng.random(nlp.ng) < 0.3, -INF, rng.normal(size=nlp.ng)),
             "ubg": np.where(rng.random(nlp.ng) < 0.3, INF, 30 + rng.normal(size=nlp.ng))}
        x = rng.normal(size=nlp.nx) * 2
        lam_g = rng.normal(size=nlp.ng) * (rng.random(nlp.ng) < 0.6)
        lam_x = rng.normal(size=nlp.nx) * (rng.random(nlp.nx) < 0.6)
        f, g, gf, J = (np.asarray(v, float) for v in nlp.derivatives()(x, np.zeros(0)))
        g, gf = g.ravel(), gf.ravel()
        prim, comp = 0.0, 0.0
        for v, lam, lb, ub in ((x, lam_x, b["lbx"], b["ubx"]), (g, lam_g, b["lbg"], b["ubg"])):
            for vi, li, lo, up in zip(v, lam, lb, ub, strict=True):
                prim = max(prim, lo - vi, vi - up)
                if li > 0:
                    comp = max(comp, li * abs(up - vi) if up < INF else 1e3 * li)
                elif li < 0:
                    comp = max(comp, -li * abs(vi - lo) if lo > -INF else -1e3 * li)
        stat = np.max(np.abs(gf + J.T @ lam_g + lam_x)) / max(1.0, np.max(np.abs(gf)))
        for got in (KKTEvaluator(**b)(x, g, gf, J, lam_g, lam_x),
                    nlp.kkt(x, np.zeros(0), lam_g, lam_x, **b)):
            assert got.primal == pytest.approx(prim, rel=1e-12, abs=1e-14)
            assert got.stationarity == pytest.approx(stat, rel=1e-12, abs=1e-14)
            assert got.complementarity == pytest.approx(comp, rel=1e-12, abs=1e-14)


def test_jit_switch_off_by_environment(tmp_path, monkeypatch):
    """SBTV_JIT=0 keeps every Function interpreted and says why."""
    import sbtv.solvers.jit as jit

    monkeypatch.setenv("SBTV_CACHE", str(tmp_path))
    monkeypatch.setenv("SBTV_JIT", "0")
    monkeypatch.setattr(jit, "MIN_INSTRUCTIONS", 0)
    x = ca.SX.sym("x", 2)
    fn = ca.Function("tiny_off", [x], [x[0] * x[1]])
    assert jit.compiled(fn) is fn and jit.LAST_FALLBACK["tiny_off"] == "SBTV_JIT=0"
    assert not list(tmp_path.glob("*.so"))


def test_threads_do_not_share_osqp_solver_objects():
    """Solves of one NLP in several threads at once give the serial solve's answer: each
    thread has its own QP back-end (OSQP objects are not safe to share) and its own
    evaluation buffers (shared ones let threads overwrite each other's inputs: x off by
    up to 3e-2 before they were per thread)."""
    from concurrent.futures import ThreadPoolExecutor

    pr = next(p for p in hs_problems() if p.name == "hs071")
    ref = solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-osqp")
    with ThreadPoolExecutor(4) as ex:
        out = list(ex.map(lambda _: solve(pr.nlp, pr.x0, np.zeros(0), solver="sqp-osqp"),
                          range(16)))
    for r in out:
        assert r.success and r.f == pytest.approx(ref.f, rel=1e-12)
        np.testing.assert_allclose(r.x, ref.x, atol=1e-9)


def test_jit_unwritable_cache_falls_back(tmp_path, monkeypatch):
    """A cache directory that cannot be created is a clean fallback with its reason."""
    import sbtv.solvers.jit as jit

    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("SBTV_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(jit, "MIN_INSTRUCTIONS", 0)
    x = ca.SX.sym("x", 2)
    fn = ca.Function("tiny_ro", [x], [x[0] * x[1]])
    assert jit.compiled(fn) is fn
    assert "Error" in jit.LAST_FALLBACK["tiny_ro"]


def test_second_order_correction_solve_is_the_minimum_norm_least_squares_solution():
    """_damped_min_norm matches numpy's least-squares (minimum-norm) solution on under- and
    overdetermined systems, and stays bounded when two rows are almost dependent (where
    the undamped minimum-norm solution is of order 1 / 1e-14)."""
    from sbtv.solvers.sqp.linalg import damped_min_norm as _damped_min_norm

    rng = np.random.default_rng(3)
    for m, n in ((5, 9), (9, 5), (7, 7)):
        a, r = rng.normal(size=(m, n)), rng.normal(size=m)
        # the damping 1e-10 * (1 + max diag) perturbs by about that times cond(gram)
        np.testing.assert_allclose(_damped_min_norm(a, r),
                                   np.linalg.lstsq(a, r, rcond=None)[0], rtol=1e-5, atol=1e-9)
    a = rng.normal(size=(4, 8))
    a[3] = a[2] + 1e-14 * rng.normal(size=8)
    r = rng.normal(size=4)  # rows 2 and 3 ask for different values: inconsistent
    s = _damped_min_norm(a, r)
    assert np.all(np.isfinite(s)) and np.abs(s).max() < 1e6
    np.testing.assert_allclose((a @ s)[:2], r[:2], atol=1e-6)


def test_two_processes_compile_a_function_once(tmp_path):
    """Workers of one machine starting cold compile each Function once: the second waits
    on the cache's compile lock and loads the first one's library."""
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import logging, sys, time
        logging.basicConfig(level=logging.INFO, format="%(message)s")
        import casadi as ca
        from sbtv.solvers import jit
        jit.MIN_INSTRUCTIONS = 0
        x = ca.SX.sym("x", 3)
        fn = ca.Function("twice_compiled", [x], [ca.sin(x[0]) * x[1] + x[2] ** 3])
        out = jit.compiled(fn)
        print("EXTERNAL" if out is not fn else "FALLBACK " + str(jit.LAST_FALLBACK))
        """)
    env = {**__import__("os").environ, "SBTV_CACHE": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=300)[0] for p in procs]
    assert all("EXTERNAL" in o for o in outs), outs
    assert sum(o.count("compiling 1 function(s)") for o in outs) == 1, outs
    assert sum(o.count("compiled twice_compiled (1 of 1)") for o in outs) == 1, outs


@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_an_infeasible_pair_of_rows_ends_infeasible_at_once(solver):
    """x >= 1 and x <= 0: the QP acceptance used to scale the primal residual by the 1e6 step
    cap, so the infeasible QP passed as a usable step and the solve ran 500 iterations."""
    x = ca.SX.sym("x")
    nlp = NLP(x=x, p=ca.SX(0, 1), f=x**2, g=ca.vertcat(x, x), lbx=np.full(1, -INF),
              ubx=np.full(1, INF), lbg=np.array([1.0, -INF]), ubg=np.array([INF, 0.0]),
              name="infeasible_pair")
    res = solve(nlp, [0.5], np.zeros(0), solver=solver)
    assert res.termination is TerminationCondition.INFEASIBLE
    assert res.iterations <= 20


@pytest.mark.parametrize("solver", SQP_SOLVERS)
def test_a_far_optimum_is_not_unbounded(solver):
    """min (x - 1e7)^2: the step cap grows with |x|; three capped steps no longer mean
    unbounded."""
    x = ca.SX.sym("x")
    nlp = NLP(x=x, p=ca.SX(0, 1), f=(x - 1e7) ** 2, g=ca.SX(0, 1), lbx=np.full(1, -INF),
              ubx=np.full(1, INF), lbg=np.zeros(0), ubg=np.zeros(0), name="far_optimum")
    res = solve(nlp, [0.0], np.zeros(0), solver=solver)
    assert res.success and res.x[0] == pytest.approx(1e7, rel=1e-9)
