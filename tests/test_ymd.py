"""Yaw-moment diagrams (sbtv.problem.ymd): the physics a Milliken diagram must show.

* small beta and delta: the model's derivatives are a linear single-track model's
  (closed forms in sbtv.problem.ymd.bicycle_derivatives and the Milliken derivatives);
* mirror symmetry (beta, delta) -> (-beta, -delta) gives (-N, -a_y);
* the trim line (N = 0) passes through the steering characteristic's points;
* a point that cannot converge is recorded with its status and drawn as a gap (NaN);
* every actuator architecture builds a diagram.
"""

from __future__ import annotations

import numpy as np
import pytest

import sbtv
from sbtv.errors import ConfigError
from sbtv.model.params import static_wheel_load
from sbtv.model.tyre import load_dependence
from sbtv.problem.ymd import YMDComputer, YMDSettings, bicycle_derivatives

DEG = np.pi / 180


pytestmark = pytest.mark.usefixtures("interpreted_ymd")


@pytest.fixture(scope="module")
def vehicle():
    return sbtv.load_vehicle("x5_e70_sbtv")


def _diagram(vehicle, mode="sbw", kph=50.0, **kw):
    kw.setdefault("authority", False)
    return sbtv.yaw_moment_diagram(vehicle, mode, speed_kph=kph, settings=YMDSettings(**kw))


def _trail(vehicle, axle):
    """TMeasy's pneumatic trail at small slip and the static load (m): contact length
    2 sqrt(r_0 F_z / c_z) times (n/L)_0."""
    tp = getattr(vehicle, axle).tyre
    fz = static_wheel_load(vehicle, axle)
    return 2 * np.sqrt(tp.unloaded_radius * fz / tp.vertical_stiffness) * load_dependence(
        tp, fz, 1.0).trail0


STIFF_ROLL = 30.0
"""Anti-roll bar rates times this make the body nearly roll-free."""


def single_track_vehicle(vehicle):
    """``vehicle`` with what the single-track model leaves out switched off: the body's
    roll under the turn's inertia (anti-roll bars x :data:`STIFF_ROLL`), and the tyres'
    camber thrust, rolling resistance and bore torque (TMeasy's switches), whose left/right
    differences under the lateral load transfer make a yaw moment in r."""
    tyres = {f"{axle}.tyre.{k}": 0.0 for axle in ("front", "rear")
             for k in ("camber_force", "rolling_resistance", "bore_torque")}
    return vehicle.with_overrides({
        "front.anti_roll_bar_rate": STIFF_ROLL * vehicle.front.anti_roll_bar_rate,
        "rear.anti_roll_bar_rate": STIFF_ROLL * vehicle.rear.anti_roll_bar_rate, **tyres})


@pytest.mark.parametrize("kph", [50.0, 100.0])
@pytest.mark.parametrize("which", ["single_track", "as_built"])
def test_small_angles_are_a_single_track_models(vehicle, kph, which):
    """The derivatives at straight running against the linear single-track model with
    TMeasy's pneumatic trails (:func:`bicycle_derivatives`).

    The axle cornering stiffnesses are the model's own (C_f = Y_delta, C_r = -Y_beta -
    C_f; within 15 % of 2 dF0_y at the static load: 6-9 % above it), so what is tested is
    how the model composes them: the yaw moment about the CoG, the damping in r, the
    steady turn's inertia in Y_r, and the diagram's derivatives along its grid lines with
    r following the lateral balance.

    On :func:`single_track_vehicle` every derivative agrees within 3 % of its scale (a C_f
    for the moments, a^2 C_f / v for N_r; 1 % for a_y and Y_r; measured 0.02-2.0 %). As
    built, Milliken's N_beta and N_steer still agree within 3 % (measured 0.4-1.7 %); the
    roll, the camber thrust and the rolling resistance move N_r by 2-13 %, Y_r by 6-7 % and
    the grid-line derivatives by up to 12 % of a C_f (docs/ymd.md), so only their signs are
    held there."""
    veh = single_track_vehicle(vehicle) if which == "single_track" else vehicle
    d = _diagram(veh, kph=kph, betas=(0.0, 0.5 * DEG), steers=(0.0, 0.5 * DEG))
    lin, v = d.linear, kph / 3.6
    a = veh.chassis.cog_x
    b = veh.wheelbase - a
    m = veh.chassis.total_mass
    cf = lin["Y_steer"]
    cr = -lin["Y_beta"] - cf
    for axle, c in (("front", cf), ("rear", cr)):
        tyre = load_dependence(getattr(veh, axle).tyre, static_wheel_load(veh, axle), 1.0)
        assert c == pytest.approx(2 * tyre.dfy0, rel=0.15)
    ref = bicycle_derivatives(cf, cr, a, b, m, v, _trail(veh, "front"), _trail(veh, "rear"))
    scale = a * cf
    assert abs(lin["N_steer"] - ref["N_steer"]) < 0.03 * scale
    assert abs(lin["N_beta"] - ref["N_beta"]) < 0.03 * scale
    y_r = -(a * cf - b * cr) / v - m * v  # the tyres' and the turn's inertia -m v
    if which == "single_track":
        assert abs(lin["N_r"] - ref["N_r"]) < 0.03 * scale * a / v
        assert lin["Y_r"] == pytest.approx(y_r, rel=0.01)
        for key in ("dN_dbeta", "dN_dsteer"):
            assert abs(d.derivatives[f"{key}_straight"] - ref[key]) < 0.03 * scale, key
        for key in ("day_dbeta", "day_dsteer"):
            assert d.derivatives[f"{key}_straight"] == pytest.approx(ref[key], rel=0.01), key
    else:
        assert lin["N_r"] < 0 and lin["Y_r"] < 0
        assert d.derivatives["day_dsteer_straight"] > 0 > d.derivatives["day_dbeta_straight"]
    # directionally stable and steerable at straight running
    assert d.derivatives["dN_dbeta_straight"] > 0
    assert lin["N_steer"] > 0


def test_bicycle_closed_forms_against_a_linear_solve():
    """bicycle_derivatives against the single-track model's linear system solved numerically
    and differentiated by finite differences."""
    cf, cr, a, b, m, v = 1.2e5, 1.5e5, 1.2, 1.6, 1500.0, 20.0

    def n_and_ay(beta, delta):
        # unknown r from m v r = F_f + F_r
        rr = (cf * delta - (cf + cr) * beta) / (m * v + (a * cf - b * cr) / v)
        ff = -cf * (beta + a * rr / v - delta)
        fr = -cr * (beta - b * rr / v)
        assert m * v * rr == pytest.approx(ff + fr)
        return a * ff - b * fr, rr * v

    h = 1e-6
    ref = bicycle_derivatives(cf, cr, a, b, m, v)
    n_b, ay_b = (np.array(n_and_ay(h, 0.0)) - n_and_ay(-h, 0.0)) / (2 * h)
    n_d, ay_d = (np.array(n_and_ay(0.0, h)) - n_and_ay(0.0, -h)) / (2 * h)
    assert ref["dN_dbeta"] == pytest.approx(n_b, rel=1e-6)
    assert ref["dN_dsteer"] == pytest.approx(n_d, rel=1e-6)
    assert ref["day_dbeta"] == pytest.approx(ay_b, rel=1e-6)
    assert ref["day_dsteer"] == pytest.approx(ay_d, rel=1e-6)


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_mirror_symmetry(vehicle, mode):
    """(beta, steer) -> (-beta, -steer) mirrors the car: N and a_y change sign."""
    steers = (-3 * DEG, 0.0, 3 * DEG) if mode == "sbw" else (-1000.0, 0.0, 1000.0)
    d = _diagram(vehicle, mode, betas=(-4 * DEG, 0.0, 4 * DEG), steers=steers)
    assert d.n_failed == 0
    n, ay = d.matrix("yaw_moment"), d.matrix("ay")
    scale = d.normaliser
    np.testing.assert_allclose(n, -n[::-1, ::-1], atol=1e-6 * scale)
    np.testing.assert_allclose(ay, -ay[::-1, ::-1], atol=1e-6 * 9.81)
    assert abs(n[1, 1]) < 1e-6 * scale and abs(ay[1, 1]) < 1e-6


@pytest.mark.slow
def test_trim_line_crosses_the_steering_characteristic(vehicle):
    """The trim point (N = 0, beta free) at the road-wheel angle of a steering
    characteristic point is that point (same a_y and body slip; both at a_x = 0 in the
    vehicle frame, the characteristic's), and the diagram's own
    N = 0 crossing along a grid line lies between the grid points around it."""
    ch = sbtv.steering_characteristic(vehicle, mode="sbw", speed_kph=50.0, n_points=5)
    d = _diagram(vehicle, betas=tuple(np.linspace(-6, 6, 7) * DEG),
                 steers=tuple(np.linspace(0, 4, 3) * DEG), frame="vehicle")
    comp = YMDComputer(sbtv.api.get_problem(vehicle), vehicle, "sbw", 50 / 3.6, 1.0,
                       YMDSettings(authority=False, frame="vehicle"))
    checked = 0
    for p in ch.points[1:-1]:
        assert p.success
        delta = 0.5 * (p.outputs["steer1"] + p.outputs["steer2"])
        start = min((q for q in d.grid if q.success),
                    key=lambda q: abs(q.steer - delta) + abs(q.values["yaw_moment"]) / 1e5)
        trim = comp.solve("trim", 0.0, delta, start, comp._blocks(beta=False, yaw=True))
        assert trim.success
        # to the solvers' tolerance: both points are verified to KKT 1e-6 in scaled units
        assert trim.ay == pytest.approx(p.ay, rel=1e-5)
        assert trim.beta == pytest.approx(p.state["sideslip"], abs=1e-6)
        checked += 1
    assert checked >= 3
    n = d.matrix("yaw_moment")
    for j, trim in enumerate(d.trims):
        assert trim.success
        col = n[:, j]
        k = int(np.flatnonzero(np.diff(np.sign(col)) != 0)[0])
        lo, hi = sorted((d.betas[k], d.betas[k + 1]))
        assert lo - 1e-9 <= trim.beta <= hi + 1e-9


@pytest.mark.slow
def test_the_limit_is_the_envelopes_point_at_zero_ax(vehicle):
    """The diagram's limit (the trim point of largest a_y) is the g-g envelope's a_y at
    a_x = 0 when both impose a_x in the same frame and slip limits (SbW: equal torques and
    no brake in either; measured 1e-5 apart at 50 and 100 km/h). A diagram's default holds
    a_t = 0, the steady speed, whose limit is lower: at the limit's body slip the envelope's
    a_x = 0 along the chassis is a path deceleration of a_y tan(beta)."""
    for kph in (50.0, 100.0):
        env = sbtv.envelope(vehicle, "sbw", speed_kph=kph, slip_limits="off")
        p = next(q for q in env.points if q.kind == "ay_at_ax0")
        d = _diagram(vehicle, kph=kph, betas=(0.0, DEG), steers=(0.0, DEG), frame="vehicle",
                     slip_limits="off")
        assert d.limit is not None and d.limit.success
        assert d.limit_ay == pytest.approx(p.ay, rel=1e-4)
        steady = _diagram(vehicle, kph=kph, betas=(0.0, DEG), steers=(0.0, DEG),
                          slip_limits="off")
        assert steady.limit_ay < d.limit_ay


def test_a_point_that_cannot_converge_is_a_recorded_gap(vehicle):
    """With drivability limits, a body slip far beyond the rear limit has no feasible point:
    it is recorded with its status and reads NaN, never interpolated."""
    d = _diagram(vehicle, betas=(0.0, 2 * DEG, 14 * DEG), steers=(0.0, 2 * DEG),
                 slip_limits="drivable")
    far = [p for p in d.grid if p.beta > 10 * DEG]
    assert far and not any(p.success for p in far)
    assert all(p.status != "optimal" and p.message for p in far)
    assert np.isnan(d.matrix("yaw_moment")[2]).all()
    assert np.isfinite(d.matrix("yaw_moment")[:2]).all()
    assert d.n_failed == len(far)


def test_control_authority_brackets_the_straight_point(vehicle):
    """SbTV at beta = 0: the yaw moment the torque difference can command is symmetric
    (max = -min) and brackets the zero of straight running; at a body slip it moves with
    the diagram's own N."""
    d = sbtv.yaw_moment_diagram(vehicle, "sbtv", settings=YMDSettings(
        betas=(-3 * DEG, 0.0, 3 * DEG), steers=(-500.0, 0.0, 500.0)))
    by = {(p.kind, round(p.beta / DEG, 6)): p for p in d.authority}
    top, bottom = by["authority_max", 0.0], by["authority_min", 0.0]
    assert top.success and bottom.success
    assert top.yaw_moment > 0 > bottom.yaw_moment
    assert top.yaw_moment == pytest.approx(-bottom.yaw_moment, rel=1e-6)
    n = d.matrix("yaw_moment")
    for i, beta in enumerate(d.betas):
        hi = by["authority_max", round(beta / DEG, 6)].yaw_moment
        lo = by["authority_min", round(beta / DEG, 6)].yaw_moment
        assert lo - 1e-6 <= np.nanmin(n[i]) and np.nanmax(n[i]) <= hi + 1e-6


def test_settings_are_checked_before_any_work(vehicle):
    with pytest.raises(ConfigError, match="betas"):
        YMDSettings(betas=(0.0,)).validate()
    with pytest.raises(ConfigError, match="kind"):
        YMDSettings(kind="constant_torque").validate()
    with pytest.raises(ConfigError, match="solver.*one of"):
        YMDSettings(solver="sqp-nonesuch").validate()
    with pytest.raises(ConfigError, match="fallback_solver.*'none', 'auto'"):
        YMDSettings(fallback_solver="sometimes").validate()
    with pytest.raises(ConfigError, match="steer_input"):
        YMDSettings(steer_input="road_wheel_angle").steer_input_of(
            sbtv.api.resolve("sbtv", vehicle))


def test_constant_radius_diagram(vehicle):
    """On a 40 m radius the points hold the radius (v = r R) and their a_y is v^2/R cos(beta)
    in the vehicle frame; trim exists at some speed."""
    d = _diagram(vehicle, kind="constant_radius", radius=40.0,
                 betas=(-2 * DEG, 0.0, 2 * DEG), steers=(2 * DEG, 4 * DEG, 6 * DEG))
    ok = [p for p in d.grid if p.success]
    assert len(ok) >= 6
    for p in ok:
        v, r = p.values["speed"], p.values["yaw_rate"]
        assert v == pytest.approx(r * 40.0, rel=1e-6)
        assert p.ay == pytest.approx(r * v * np.cos(p.beta), rel=1e-6)
    assert any(t.success for t in d.trims)


@pytest.mark.slow
def test_every_architecture_builds_one(vehicle, monkeypatch):
    """Every architecture of studies/architectures.toml gives a converged 2 x 2 diagram
    and, where it has individually driven axles, its control authority (interpreted
    Functions: compiling five structures would cost minutes here)."""
    from sbtv.model.architecture import from_table
    from sbtv.problem.qss import ProblemCache

    monkeypatch.setenv("SBTV_JIT", "0")
    veh = vehicle.with_overrides({"rear.kingpin.kingpin_inclination": 0.19199,
                                  "rear.kingpin.kingpin_offset": 0.042,
                                  "rear.kingpin.caster_angle": 0.05236,
                                  "rear.kingpin.caster_trail": 0.010})
    archs = ["sbw", "sbtv", "combined"] + [from_table(t, "<test>", "arch") for t in (
        {"name": "awd_sbw", "front_steering": "sbw", "front_drive": "equal",
         "rear_drive": "equal"},
        {"name": "awd_tv_sbw", "front_steering": "sbw", "front_drive": "individual",
         "rear_drive": "individual"},
        {"name": "rear_sbtv_front_sbw", "front_steering": "sbw", "front_drive": "equal",
         "rear_steering": "sbtv", "rear_drive": "individual"},
        {"name": "bbw_sbtv", "front_steering": "sbtv", "front_drive": "individual",
         "brakes": "by_wire"},
        {"name": "all_in", "front_steering": "combined", "rear_steering": "combined",
         "front_drive": "individual", "rear_drive": "individual", "brakes": "by_wire"})]
    cache = ProblemCache()
    for arch in archs:
        sbtv_tv = getattr(arch, "front_steering", arch) == "sbtv" or arch == "sbtv"
        steers = (0.0, 300.0) if sbtv_tv else (0.0, 1 * DEG)
        d = sbtv.yaw_moment_diagram(veh, arch, settings=YMDSettings(
            betas=(0.0, 1 * DEG), steers=steers), problems=cache)
        name = getattr(arch, "name", arch)
        assert d.n_failed == 0, name
        assert d.straight.success and d.limit is not None and d.limit.success, name
        assert np.isfinite([d.derivatives[k] for k in d.derivatives]).all(), name
        if name != "rear_sbtv_front_sbw":  # its free rear rack steers the rear with beta
            assert d.derivatives["dN_dbeta_straight"] > 0, name
        if name in ("sbw", "awd_sbw"):
            assert d.authority == [], name
        else:
            assert d.authority and all(p.success for p in d.authority), name
