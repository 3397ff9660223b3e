"""SQP and IPOPT agree on the QSS points of the default vehicle."""

import numpy as np
import pytest

import sbtv


@pytest.fixture(scope="module")
def pairs(default_envelope):
    return {mode: {s: default_envelope(mode, s) for s in ("ipopt", "sqp-proxqp", "sqp-osqp")}
            for mode in ("sbw", "sbtv")}


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
@pytest.mark.parametrize("solver", ["sqp-proxqp", "sqp-osqp"])
def test_sqp_matches_ipopt_on_envelope_points(pairs, mode, solver):
    ref = [p for p in pairs[mode]["ipopt"].points if p.success and p.ax_target is not None]
    got = pairs[mode][solver]
    compared = 0
    for p in got.points:
        if not p.success or p.ax_target is None:
            continue
        # the grids agree up to the solvers' accuracy on a_x,min and a_x,max
        r = min(ref, key=lambda q: abs(q.ax_target - p.ax_target))
        if abs(r.ax_target - p.ax_target) > 1e-6:
            continue
        assert p.ay == pytest.approx(r.ay, rel=1e-6, abs=1e-6), (p.kind, p.ax_target)
        assert p.kkt_max < 1e-5
        compared += 1
    assert compared >= 8
    # characteristic points are the same point
    for kind in ("ax_min", "ax_max", "ay_at_ax0", "ay_max"):
        a = next(q for q in got.points if q.kind == kind)
        b = next(q for q in pairs[mode]["ipopt"].points if q.kind == kind)
        if a.success:
            assert (a.ax, a.ay) == pytest.approx((b.ax, b.ay), rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("solver", ["sqp-proxqp", "sqp-osqp"])
def test_sqp_solves_every_point_and_gives_ipopts_pi(pairs, solver):
    for mode in ("sbw", "sbtv"):
        env = pairs[mode][solver]
        assert env.complete
        assert env.pi == pytest.approx(pairs[mode]["ipopt"].pi, rel=1e-6)


@pytest.mark.parametrize("solver", ["ipopt", "casadi-sqpmethod"])
def test_nlpsol_compiled_oracle_matches_interpreted(solver):
    """IPOPT and sqpmethod on compiled derivatives (the default, see NLP.oracle) take the
    same iterates as on CasADi's interpreted ones: same iterations, same solution."""
    import numpy as np

    from sbtv.api import get_problem, resolve_vehicle
    from sbtv.solvers import solve

    veh = resolve_vehicle("x5_e70_sbtv")
    prob = get_problem(veh)
    nlp = prob.full.nlp
    assert set(nlp.oracle(True)) == {"grad_f", "jac_g", "hess_lag"} and nlp.oracle(False) == {}
    assert set(nlp.oracle(True, "sqpmethod")) == {"jac_fg", "hess_lag"}
    design = prob.model.design_state(50 / 3.6, veh)
    x0 = prob.full.x0({"state": design})
    p = prob.full.p(prob.params(veh, 50 / 3.6, 1.0))
    res = [solve(nlp, x0, p, solver=solver, options={"jit": j}) for j in (True, False)]
    assert res[0].iterations == res[1].iterations
    np.testing.assert_allclose(res[0].x, res[1].x, rtol=1e-9, atol=1e-9)
    # the objective and constraint callbacks too: compiled (an MX call of the compiled fg
    # part, through nlpsol's cache) with jit, CasADi's interpreted SX ones without
    from sbtv.solvers.base import _NLPSOL_SOLVERS

    plugin = "ipopt" if solver == "ipopt" else "sqpmethod"
    built = {k.split(":")[1]: v for k, v in _NLPSOL_SOLVERS[nlp].items()
             if k.startswith(plugin + ":")}
    for name in ("nlp_f", "nlp_g") if solver == "ipopt" else ("nlp_fg",):
        assert built["jit=True"].get_function(name).class_name() == "MXFunction"
        assert built["jit=False"].get_function(name).class_name() == "SXFunction"


@pytest.mark.parametrize("solver", ["sqp-osqp", "sqp-proxqp"])
def test_a_solve_does_not_depend_on_what_ran_before(solver):
    """The same cold solve gives the same result after 40 other solves of the same NLP (the
    OSQP adapter used to carry ADMM state and grown patterns between solves): bit for bit
    with OSQP; with ProxSuite to 1e-12, because ProxSuite is not bit-reproducible even
    between two identical solves in a row (measured 2026-12-22: 8 back-to-back solves of this
    point differ by up to 1.5e-14, and the bit-for-bit version of this test failed 3 runs in
    6 on the code before that day)."""
    from sbtv.api import get_problem, resolve_vehicle
    from sbtv.solvers import solve

    veh = resolve_vehicle("x5_e70_sbtv")
    env = sbtv.envelope(veh, mode="combined", speed_kph=90, mu=0.8, slip_limits="off")
    pts = [p for p in env.points if p.full_model]
    prob = get_problem(veh)
    cold = prob.full.x0({"state": prob.model.design_state(env.speed, veh)})

    def run(pt):
        inst = pt.solution.instance
        return solve(prob.full.nlp, inst.bounds.clip(cold), inst.p, solver=solver,
                     bounds=inst.bounds.as_dict())

    first = run(pts[0])
    for pt in (pts[1:] * 3)[:40]:
        run(pt)
    again = run(pts[0])
    assert again.iterations == first.iterations and again.status == first.status
    if solver == "sqp-osqp":
        np.testing.assert_array_equal(again.x, first.x)
    else:
        np.testing.assert_allclose(again.x, first.x, rtol=1e-12, atol=1e-12)


def test_the_watchdog_ends_a_crawl_along_a_curved_slip_limit():
    """A max-a_y point of the ``tight`` preset nobody tuned on (stress seed 6308, SbW,
    21 km/h, mu 0.25; docs/solver-tuning.md): from the envelope's warm start the full QP
    steps go towards IPOPT's optimum 0.8 away, but the slip limits' curvature makes the merit
    reject them, so the SQP creeps along the boundary with steps of 1e-2 until the progress
    window ends it. The watchdog, switched on by that stall, takes them whole and the solve
    converges to IPOPT's optimum (IPOPT: 5 iterations)."""
    from sbtv.solvers import solve
    from sbtv.study.compare import collect_stress_points

    pts, _, _ = collect_stress_points(1, 6308)
    [pt] = [p for p in pts if p.point_id == "s6308_000_03"]
    inst = pt.instance
    b = inst.bounds.as_dict()

    def run(solver, **options):
        return solve(pt.nlp, inst.x0, inst.p, solver=solver, lam_g0=inst.lam_g0,
                     lam_x0=inst.lam_x0, bounds=b, options=options or None)

    ipopt = run("ipopt")
    assert ipopt.success
    crawl = run("sqp-daqp", watchdog=False)
    assert not crawl.success and crawl.termination.value == "stalled"
    assert crawl.f > ipopt.f + 5e-4  # stopped well short of the optimum
    res = run("sqp-daqp")
    assert res.success and res.kkt.max() <= 1e-6
    assert res.f == pytest.approx(ipopt.f, abs=1e-7)
