"""Performance envelope and steering characteristic on the default vehicle (IPOPT)."""

import numpy as np
import pytest
from helpers import write_study

import sbtv
from sbtv.errors import ConfigError
from sbtv.model.tyre import load_dependence
from sbtv.problem.envelope import EnvelopeSettings, envelope_area
from sbtv.problem.steering import fit_steering_index
from sbtv.ratings import NEUTRAL_SI, critical_speed, steering_word


@pytest.fixture(scope="module")
def envs(default_envelope):
    return {mode: default_envelope(mode) for mode in ("sbw", "sbtv", "combined")}


def _mu_peak(vehicle):
    """Largest friction coefficient the tyre set gives at any load (it falls with load)."""
    tp = vehicle.front.tyre
    loads = np.linspace(0.05, 2.5, 200) * tp.fz_nom
    return max(max(load_dependence(tp, fz, 1.0).fxm, load_dependence(tp, fz, 1.0).fym) / fz
               for fz in loads)


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_envelope_points_physical(envs, vehicle, mode):
    env = envs[mode]
    assert len(env.points) >= 15
    for p in env.points:
        assert p.success or (p.status and p.message)   # a failure keeps its status
    assert env.complete
    mu_g = _mu_peak(vehicle) * vehicle.gravity
    for p in env.solved:
        assert p.ay >= -1e-6
        assert np.hypot(p.ax, p.ay) <= mu_g
        assert p.kkt_max < 1e-5
    kinds = {p.kind for p in env.points}
    assert {"ax_min", "ax_max", "ay_at_ax0", "ay_max", "grid"} <= kinds
    assert env.ay_max >= env.ay_at_ax0 - 1e-9
    assert 0 < env.pi_acc < env.pi


def test_sbtv_loses_performance_against_sbw(envs):
    assert envs["sbtv"].pi < 0.9 * envs["sbw"].pi
    assert envs["sbtv"].ay_max < envs["sbw"].ay_max


def test_combined_contains_both_single_modes(envs):
    comb = {round(p.ax_target, 9): p for p in envs["combined"].points
            if p.ax_target is not None and p.success}
    compared = 0
    for mode in ("sbw", "sbtv"):
        for p in envs[mode].solved:
            if p.ax_target is None or round(p.ax_target, 9) not in comb:
                continue
            assert comb[round(p.ax_target, 9)].ay >= p.ay - 1e-5, (mode, p.ax_target)
            compared += 1
        assert envs["combined"].ay_max >= envs[mode].ay_max - 1e-5
        assert envs["combined"].pi >= envs[mode].pi - 1e-3
    assert compared >= 15


def test_lower_friction_and_tighter_slips_shrink_the_envelope(envs):
    base = envs["sbw"]
    wet = sbtv.envelope(mode="sbw", speed_kph=50, mu=0.66)
    tight = sbtv.envelope(mode="sbw", speed_kph=50, mu=1.0, slip_limits="tight")
    free = sbtv.envelope(mode="sbw", speed_kph=50, mu=1.0, slip_limits="off")
    for env in (wet, tight, free):
        assert env.complete
    assert wet.pi < base.pi and wet.ay_max < base.ay_max
    assert tight.pi < base.pi and tight.ay_max < base.ay_max
    assert free.pi >= base.pi - 1e-6


def test_area_routine_exact_on_known_shapes():
    assert envelope_area([0, 1, 2], [0, 1, 0]) == pytest.approx(1.0)          # triangle
    # trapezoid, given out of order (the routine sorts by a_x)
    assert envelope_area([1, -1, 0, 2], [3, 0, 3, 0]) == pytest.approx(6.0)
    theta = np.linspace(np.pi, 0, 2001)                 # half disc of radius 2: the
    ax, ay = 2 * np.cos(theta), 2 * np.sin(theta)       # inscribed half-polygon's area
    n = len(theta) - 1
    poly = 0.5 * n * 4 * np.sin(np.pi / n)
    assert envelope_area(ax, ay) == pytest.approx(poly, rel=1e-12)
    assert np.isnan(envelope_area([1.0], [2.0]))  # no area, which is not an area of zero


def test_torque_limited_points_have_the_torque_row_active(envs, vehicle):
    tmax = vehicle.powertrain.motor_torque_max
    found = 0
    for env in envs.values():
        for p in env.solved:
            if "T" in p.border:
                torques = [p.inputs["motor_torque_left"], p.inputs["motor_torque_right"]]
                assert max(abs(t) for t in torques) == pytest.approx(tmax, rel=1e-6)
                assert any(r.startswith("T") for r in p.active_rows)
                found += 1
    assert found >= 3
    # the accelerating end is torque-limited at 50 km/h (thesis fig. 5.7)
    assert "T" in next(p for p in envs["sbw"].points if p.kind == "ax_max").border
    # every point except the free-rolling ones names a criterion
    named = sum(1 for p in envs["sbw"].solved if p.border)
    assert named == len(envs["sbw"].solved)


def test_failed_points_are_recorded_not_dropped():
    # no fallback: every kind of point has one now, and the SQP solves them all
    st = EnvelopeSettings(solver_options={"ipopt.max_iter": 3}, n_initial=5, max_points=10,
                          fallback_solver="none")
    env = sbtv.envelope(mode="sbw", settings=st)
    assert env.failed
    for p in env.failed:
        assert not p.success and p.status != "optimal" and p.message
    assert not env.complete


def test_bad_arguments_fail_before_work():
    with pytest.raises(ConfigError, match="mode.*one of"):
        sbtv.envelope(mode="steer-by-magic")
    with pytest.raises(ConfigError, match="speed_kph"):
        sbtv.envelope(speed_kph=0.0)
    with pytest.raises(ConfigError, match="slip_limits"):
        sbtv.envelope(slip_limits="loose")
    with pytest.raises(ConfigError, match="max_points"):
        sbtv.envelope(settings=EnvelopeSettings(n_initial=20, max_points=10))
    with pytest.raises(ConfigError, match="refine_tol.*positive"):
        sbtv.envelope(settings=EnvelopeSettings(refine_tol=0.0))


def test_steering_index_signs_and_critical_speed(envs, vehicle):
    sbw = sbtv.steering_characteristic(mode="sbw", envelope_result=envs["sbw"])
    tv = sbtv.steering_characteristic(mode="sbtv", envelope_result=envs["sbtv"])
    assert sbw.complete and tv.complete
    assert sbw.steering_index > 0 and sbw.word == "understeer"   # thesis fig. 7.3
    assert tv.steering_index < 0 and tv.word == "oversteer"      # oversteer in SbTV
    assert np.isnan(sbw.critical_speed)    # none: NaN, never inf
    assert tv.critical_speed == pytest.approx(np.sqrt(vehicle.wheelbase / -tv.steering_index))
    lo, hi = tv.fit_range
    assert lo >= -1e-6 and hi <= 0.5 * max(p.ay for p in tv.points) + 1e-9
    assert tv.fit_points >= 3
    # the linearisation at a_y -> 0 has the same sign and order as the fit
    assert sbw.steering_index_linear > 0 and tv.steering_index_linear < 0


def test_steering_index_follows_the_weight_distribution():
    """Moving the CoG forward makes a SbW vehicle more understeering (single-track theory)."""
    si = []
    for cog_x in (1.25, 1.4665, 1.70):
        sc = sbtv.steering_characteristic(mode="sbw", overrides={"chassis.cog_x": cog_x},
                                          n_points=8)
        assert sc.complete
        si.append(sc.steering_index)
    assert si[0] > si[1] > si[2]


def test_fit_and_critical_speed_helpers():
    ay = np.linspace(0, 8, 9)
    da = -0.004 * ay + 0.0005 * np.maximum(ay - 4, 0) ** 2
    si, icpt, rng, n = fit_steering_index(ay, da, 0.5)
    assert si == pytest.approx(-0.004) and icpt == pytest.approx(0.0, abs=1e-12)
    assert rng == (0.0, 4.0) and n == 5
    assert critical_speed(-0.004, 2.933) == pytest.approx(np.sqrt(2.933 / 0.004))
    assert np.isnan(critical_speed(0.001, 2.933))          # understeer: no v_crit
    assert np.isnan(critical_speed(-0.5 * NEUTRAL_SI, 2.933))  # neutral: none either
    assert np.isnan(critical_speed(float("nan"), 2.933))
    assert [steering_word(v) for v in (0.002, 0.5 * NEUTRAL_SI, -0.5 * NEUTRAL_SI, -0.002,
                                       float("nan"))] == [
        "understeer", "neutral", "neutral", "oversteer", "not determined"]


@pytest.mark.parametrize("mode,speed,mu", [("combined", 50, 1.0), ("sbtv", 75, 0.66),
                                           ("sbw", 30, 1.0)])
def test_steering_index_is_determined_where_it_was_nan(mode, speed, mu):
    """These gave SI = nan with exit code 0 (combined 50 km/h; SbTV 75 km/h, mu 0.66) or a
    v_crit of 443-1994 km/h from SI ~ -1e-5 (SbW 30 km/h): points at imposed a_y sample
    the linear range whatever the rack travel it needs."""
    sc = sbtv.steering_characteristic(mode=mode, speed_kph=speed, mu=mu)
    assert sc.complete and sc.fit_points >= 5
    assert np.isfinite(sc.steering_index) and sc.word != "not determined"
    lo, hi = sc.fit_range
    assert hi == pytest.approx(0.5 * sc.points[-1].ay, rel=1e-9)
    if mode == "sbw":
        assert sc.word == "understeer" and np.isnan(sc.critical_speed)


def test_not_determined_is_a_warning_case(tmp_path, monkeypatch):
    """A steering index that cannot be computed is a recorded 'warning' case, counted in
    the run summary, never 'ok'."""
    import sbtv.problem.steering as st
    from sbtv.store import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    monkeypatch.setattr(st, "MIN_FIT_POINTS", 1000)  # no fit can succeed
    p = write_study(tmp_path, """
        [study]
        name = "nd"
        [cases]
        modes = ["sbtv"]
        steering = true
        steering_points = 5
        [envelope]
        n_initial = 3
        max_points = 8
        """)
    summary = run_study(load_study(p), tmp_path / "nd.h5", executor="serial", quiet=True)
    assert summary.warnings == 1 and summary.failed == 0
    case = next(iter(open_results(tmp_path / "nd.h5").cases.values()))
    assert case.attrs["status"] == "warning"
    assert np.isnan(case.attrs["steering_index"]) and np.isnan(case.attrs["critical_speed"])


@pytest.mark.parametrize("fallback", ["sqp-daqp", "none"])
def test_a_point_the_solver_fails_gets_the_fallback_solver(vehicle, monkeypatch, fallback):
    """A grid point the first solver fails (simulated: its results there are marked failed)
    is solved again by the fallback solver, verified, and says which solver gave it; with
    ``fallback_solver = "none"`` it stays a recorded failure."""
    import sbtv
    from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings

    real = EnvelopeComputer.solve_full

    def failing(self, *args, **kw):
        pt = real(self, *args, **kw)
        if args[2:3] == ("grid",) and kw.get("solver") is None:
            pt.success, pt.status = False, "infeasible"
        return pt

    monkeypatch.setattr(EnvelopeComputer, "solve_full", failing)
    env = sbtv.envelope(vehicle, mode="sbw", settings=EnvelopeSettings(
        n_initial=3, max_points=8, fallback_solver=fallback))
    grid = [p for p in env.points if p.kind == "grid"]
    assert grid
    if fallback == "none":
        assert all(not p.success for p in grid)
        return
    assert all(p.success and p.solver == "sqp-daqp" for p in grid), [
        (p.status, p.solver) for p in grid]
    assert all(p.attempts >= 2 for p in grid)


def test_every_kind_of_point_the_solver_fails_gets_the_fallback_solver(vehicle, monkeypatch):
    """The straight-line points, a_y at a_x = 0 and the absolute a_y,max are solved once
    (no neighbours to retry from); where the first solver fails them (simulated), the
    fallback solves them, as it does grid points: the envelope is complete, by the
    fallback alone. (Seen: the SQP's zig-zag at an a_y,max point of a random combined
    envelope, 30 iterations without progress, which IPOPT solves in 3.)"""
    import sbtv
    from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings

    def failing(real):
        def solve(self, *args, **kw):
            pt = real(self, *args, **kw)
            if kw.get("solver") is None:
                pt.success, pt.status = False, "infeasible"
            return pt
        return solve

    monkeypatch.setattr(EnvelopeComputer, "solve_full", failing(EnvelopeComputer.solve_full))
    monkeypatch.setattr(EnvelopeComputer, "solve_straight",
                        failing(EnvelopeComputer.solve_straight))
    env = sbtv.envelope(vehicle, mode="sbtv", settings=EnvelopeSettings(
        n_initial=3, max_points=8, fallback_solver="sqp-daqp", stability=False))
    kinds = {p.kind for p in env.points}
    assert {"ax_max", "ax_min", "ay_at_ax0", "ay_max", "grid"} <= kinds
    assert env.complete and all(p.success and p.solver == "sqp-daqp" for p in env.points), [
        (p.kind, p.status, p.solver) for p in env.points]
    assert all(p.attempts >= 2 for p in env.points)
    off = sbtv.envelope(vehicle, mode="sbtv", settings=EnvelopeSettings(
        n_initial=3, max_points=8, fallback_solver="none", stability=False))
    assert not off.complete and not any(p.success for p in off.points)


def test_the_automatic_fallback_is_the_other_solver_family():
    from sbtv.problem.envelope import EnvelopeSettings

    assert EnvelopeSettings().second_solver == "sqp-daqp"                  # after IPOPT
    assert EnvelopeSettings(solver="sqp-osqp").second_solver == "ipopt"
    assert EnvelopeSettings(solver="sqp-daqp").second_solver == "ipopt"
    assert EnvelopeSettings(solver="sqp-daqp", fallback_solver="none").second_solver == "none"
    with pytest.raises(ConfigError, match="'none', 'auto' or one of"):
        EnvelopeSettings(fallback_solver="gurobi").validate()


def test_a_point_past_the_neighbours_fold_is_solved_from_the_straight_line(vehicle):
    """Combined mode, no slip limits, 50 km/h: the high-a_y branch of the braking side
    ends at a fold (the inner rear wheel's spin balance runs out of friction as a_x falls),
    so from the a_x = -4.5 m/s^2 optimum both solvers stop at a local minimiser of the
    violation at -5.26. The straight line at the same a_x (``line_start``) is feasible, and
    both solvers reach the same optimum from it (IPOPT is the reference)."""
    from sbtv.api import get_problem
    from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings

    st = EnvelopeSettings(solver="sqp-daqp", fallback_solver="none")
    c = EnvelopeComputer(get_problem(vehicle, None, st, "combined"), vehicle, "combined",
                         50 / 3.6, 1.0, "off", st)
    assert c.line_start(-5.26) is None  # no equilibrium yet: no start
    c.equilibrium = c.solve_straight(0.0, None, "equilibrium", brake_free=False)
    upper = c.solve_full(-4.5, c.line_start(-4.5), "grid")
    assert upper.success and upper.ay > 6.9
    ays = {}
    for solver in ("sqp-daqp", "ipopt"):
        stuck = c.solve_full(-5.26, upper, "grid", solver=solver)
        assert not stuck.success and stuck.status == "infeasible"
        start = c.line_start(-5.26, solver)
        assert start is not None and abs(start["state"][c.prob.model.state_names.index(
            "rack")]) == 0.0
        pt = c.solve_full(-5.26, start, "grid", solver=solver)
        assert pt.success and pt.solver == solver
        ays[solver] = pt.ay
    assert abs(ays["sqp-daqp"] - ays["ipopt"]) < 1e-5


def test_an_imposed_ay_point_past_a_fold_is_solved_from_the_other_side(vehicle):
    """SbTV, no slip limits, 100 km/h: the refined braking point at a_y = 0.336 lies between
    a_x,min and a neighbour at a_y = 0.671, and from both the SQP's iterates run past the
    fold to an infeasible a_x with exploding multipliers (elastic QPs that fail, DAQP and
    ProxQP alike; IPOPT's restoration gets there from the second). The solved point nearest
    in a_y that is not a neighbour, on the accelerating side, is a start from which the
    solve only moves a_x: the SQP alone loses no point of the envelope, and its PI is
    IPOPT's (1e-6 relative)."""
    import sbtv
    from sbtv.problem.envelope import EnvelopeSettings

    pis = {}
    for solver in ("sqp-daqp", "ipopt"):
        env = sbtv.envelope(vehicle, mode="sbtv", speed_kph=100, slip_limits="off",
                            settings=EnvelopeSettings(solver=solver, fallback_solver="none",
                                                      stability=False))
        assert not env.failed, [(p.kind, p.ay, p.message) for p in env.failed]
        assert all(p.solver == solver for p in env.points)
        pis[solver] = env.pi
        if solver == "sqp-daqp":
            # the braking point next to a_x,min took the fourth attempt (two neighbours,
            # the homotopy, then the point nearest in a_y)
            assert [(p.kind, p.attempts) for p in env.points
                    if p.ax < -10 and 0.2 < p.ay < 0.5] == [("refined", 4)]
    assert pis["sqp-daqp"] == pytest.approx(pis["ipopt"], rel=1e-6)


def test_an_imposed_ay_point_at_a_poor_local_optimum_is_solved_again(vehicle):
    """Combined mode, no slip limits, 50 km/h: IPOPT's largest a_x at the refined a_y = 1.73
    (between a point at a_x = 2.81 and a_x,max = 3.06) is a KKT point at a_x = -3.39, which
    the SQP does not stop at. The multi-start sees the point far inside its refinement
    neighbours' chord and solves it again (the straight line at the chord's a_x is the start
    that reaches 3.03), during the refinement, so the mesh is refined around the better
    optimum: both solvers then give the same envelope (PI within 1e-6)."""
    import sbtv
    from sbtv.problem.envelope import EnvelopeSettings

    envs = {s: sbtv.envelope(vehicle, mode="combined", speed_kph=50, slip_limits="off",
                             settings=EnvelopeSettings(solver=s, fallback_solver="none",
                                                       stability=False))
            for s in ("ipopt", "sqp-daqp")}
    ipopt = envs["ipopt"]
    assert ipopt.multistart["improved"] >= 1 and ipopt.multistart["largest_gain"] > 6.0
    [pt] = [p for p in ipopt.points if p.ay_target is not None and abs(p.ay - 1.729) < 1e-3]
    assert pt.success and pt.ax > 3.0
    assert envs["sqp-daqp"].pi == pytest.approx(ipopt.pi, rel=1e-6)


@pytest.mark.slow
def test_the_sqp_alone_loses_no_grid_point_of_the_combined_off_envelopes(vehicle):
    """benchmarks/envelope.py's combined ``off`` envelopes, where the SQP without a
    fallback lost 5-6 grid points each (and IPOPT 0-3) before the straight-line start:
    none is lost now, and the points past the fold took it (the fourth attempt)."""
    import sbtv
    from sbtv.problem.envelope import EnvelopeSettings

    for speed in (50, 100):
        env = sbtv.envelope(vehicle, mode="combined", speed_kph=speed, slip_limits="off",
                            settings=EnvelopeSettings(solver="sqp-daqp",
                                                      fallback_solver="none"))
        assert not [p for p in env.failed if p.kind == "grid"]
        assert all(p.solver == "sqp-daqp" for p in env.points)
        assert max(p.attempts for p in env.points if p.kind == "grid") >= 4


def test_a_points_bounds_are_built_once_per_key_and_handed_out_as_copies(vehicle):
    """EnvelopeComputer.full_bounds keeps one Bounds per FullPoint.bounds_key (the targets
    are parameters): equal to a fresh build for each kind of point, another key gets other
    bounds, and a caller writing into its copy changes no later point's."""
    from sbtv.api import get_problem
    from sbtv.problem.envelope import EnvelopeComputer, FullPoint

    st = EnvelopeSettings()
    c = EnvelopeComputer(get_problem(vehicle, None, st, "sbtv"), vehicle, "sbtv", 50 / 3.6,
                         1.0, "drivable", st)
    specs = [FullPoint(1.0), FullPoint(-2.0), FullPoint(None, ay_target=3.0),
             FullPoint(None, ay_target=-1.0, rack=0.01), FullPoint(0.5, brake=False),
             FullPoint(None, left_hand=False)]
    names = ("lbx", "ubx", "lbg", "ubg")
    for spec in specs:
        got, fresh = c.full_bounds(spec), c._full_bounds(spec)
        for n in names:
            np.testing.assert_array_equal(getattr(got, n), getattr(fresh, n))
    a = c.full_bounds(FullPoint(1.0))
    assert not all(np.array_equal(getattr(a, n), getattr(c.full_bounds(FullPoint(
        None, ay_target=3.0)), n)) for n in names)
    before = c.full_bounds(FullPoint(1.0)).lbg.copy()
    a.lbg[:] = 123.0
    a.ubx[:] = -1.0
    np.testing.assert_array_equal(c.full_bounds(FullPoint(2.0)).lbg, before)
    assert len(c._bounds) == len({s.bounds_key for s in specs})
