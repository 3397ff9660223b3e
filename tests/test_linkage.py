"""Hardpoint linkages (sbtv.model.linkage): loop closure, derivatives, reductions to known
geometry, the K&C quantities against hand constructions."""

import casadi as ca
import numpy as np
import pytest

from sbtv.model import linkage as lk
from sbtv.model.kc import equivalent_kingpin, kc_function, kc_table
from sbtv.model.kinematics import contact_geometry, corner_pose, steer_angle
from sbtv.model.params import default_vehicle

TRAVEL = 0.08
"""Travel range of the closure tests (m): past the bump-stop contact (0.05 m) into it."""


def _np(v):
    return np.asarray(ca.DM(v)).ravel()


def _mcpherson(veh):
    """The bundled front as a McPherson strut: the lower wishbone's joint at the split links'
    virtual joint, the strut top on the design kingpin axis 0.4 m above the upper joint."""
    hp = veh.front.hardpoints
    up = np.array([hp.upper_outer.x, hp.upper_outer.y, hp.upper_outer.z])
    e = np.array([-np.tan(veh.front.kingpin.caster_angle),
                  -np.tan(veh.front.kingpin.kingpin_inclination), 1.0])
    top = up + 0.4 * e
    return veh.with_overrides({"front.linkage": "mcpherson",
                               **{f"front.hardpoints.strut_top.{a}": float(top[j])
                                  for j, a in enumerate("xyz")}})


def _variants():
    base = default_vehicle().with_overrides({"front.kinematics": "hardpoints",
                                             "rear.kinematics": "hardpoints"})
    return {
        "split_lower": (base, "front"),
        "double_wishbone": (base.with_overrides({"front.linkage": "double_wishbone"}),
                            "front"),
        "mcpherson": (_mcpherson(base), "front"),
        "multilink": (base.with_overrides({"rear.linkage": "multilink"}), "rear"),
        "rear_double_wishbone": (base, "rear"),
    }


VARIANTS = _variants()


def _links(veh, axle, kind, side, z, u):
    """Link lengths at (z, u) minus their design lengths, and the McPherson axis error."""
    _, st = lk.corner_pose(veh, axle, side, z, u)
    out = [lk.link_errors(veh, axle, side, st.motion, u)]
    if kind == "mcpherson":  # the strut top stays on the upright's line through B
        b0 = lk.hardpoint(veh, axle, "lower_outer", side)
        t = lk.hardpoint(veh, axle, "strut_top", side)
        b = st.motion.apply(b0)
        d = st.motion.rot @ (t - b0)
        out.append(ca.norm_2(ca.cross(d, t - b)) / ca.norm_2(d))
    return ca.vertcat(*out)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_every_link_length_holds_over_travel_and_rack(name):
    veh, axle = VARIANTS[name]
    kind = getattr(veh, axle).linkage
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    rack = (veh.steering if axle == "front" else veh.rear_steering).rack_travel_max
    for side in (1, -1):
        f = ca.Function("f", [z, u], [_links(veh, axle, kind, side, z, u)])
        worst = max(float(ca.mmax(ca.fabs(f(zz, uu))))
                    for zz in np.linspace(-TRAVEL, TRAVEL, 9)
                    for uu in np.linspace(-rack, rack, 9))
        assert worst < 1e-10, (name, side, worst)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_pose_derivatives_equal_finite_differences(name):
    veh, axle = VARIANTS[name]
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    pose, _ = lk.corner_pose(veh, axle, 1, z, u)
    val = ca.vertcat(pose.wheel_centre, ca.vec(pose.orientation))
    f = ca.Function("f", [z, u], [val, ca.jacobian(val, ca.vertcat(z, u))])
    for z0, u0 in ((0.0, 0.0), (0.04, 0.03), (-0.05, -0.05)):
        jac = np.asarray(f(z0, u0)[1])
        h = 1e-6
        fd = np.column_stack([
            (_np(f(z0 + h, u0)[0]) - _np(f(z0 - h, u0)[0])) / (2 * h),
            (_np(f(z0, u0 + h)[0]) - _np(f(z0, u0 - h)[0])) / (2 * h)])
        np.testing.assert_allclose(jac, fd, atol=1e-8)


@pytest.mark.parametrize("name", list(VARIANTS))
def test_the_right_corner_mirrors_the_left(name):
    veh, axle = VARIANTS[name]
    mirror = np.diag([1.0, -1.0, 1.0])
    for z0, u0 in ((0.0, 0.0), (0.03, 0.02), (-0.04, -0.05)):
        pl, _ = lk.corner_pose(veh, axle, 1, z0, u0)
        pr, _ = lk.corner_pose(veh, axle, -1, z0, -u0)
        np.testing.assert_allclose(_np(pr.wheel_centre), mirror @ _np(pl.wheel_centre),
                                   atol=1e-12)
        np.testing.assert_allclose(np.asarray(ca.DM(pr.orientation)),
                                   mirror @ np.asarray(ca.DM(pl.orientation)) @ mirror,
                                   atol=1e-12)
        np.testing.assert_allclose(_np(pr.axis_point), mirror @ _np(pl.axis_point),
                                   atol=1e-12)


def test_design_pose_is_the_design_wheel():
    veh, _ = VARIANTS["split_lower"]
    pl, _ = lk.corner_pose(veh, "front", 1, 0.0, 0.0)
    kp = corner_pose(veh, "front", 1, 0.0, 0.0)
    np.testing.assert_allclose(_np(pl.wheel_centre), _np(kp.wheel_centre), atol=1e-14)
    np.testing.assert_allclose(np.asarray(ca.DM(pl.orientation)),
                               np.asarray(ca.DM(kp.orientation)), atol=1e-14)


def _parallel_wishbones(veh):
    """A double wishbone whose arms are parallel and equal in front view (pivot axes along
    x, both arms 0.35 m long and horizontal): a parallelogram, so the wheel does not camber.
    The tie rod is parallel to them too, with its inner joint on the arms' pivot line."""
    hp = veh.front.hardpoints
    low = np.array([hp.lower_outer.x, hp.lower_outer.y, hp.lower_outer.z])
    upp = np.array([hp.upper_outer.x, hp.upper_outer.y, hp.upper_outer.z])
    tie = np.array([hp.tie_outer.x, hp.tie_outer.y, hp.tie_outer.z])
    ov = {"front.linkage": "double_wishbone"}
    for name, pt in (("lower", low), ("upper", upp)):
        for end, dx in (("front", 0.2), ("rear", -0.2)):
            p = [pt[0] + dx, pt[1] - 0.35, pt[2]]
            ov.update({f"front.hardpoints.{name}_{end}.{a}": p[j]
                       for j, a in enumerate("xyz")})
    inner = [tie[0], tie[1] - 0.35, tie[2]]
    ov.update({f"front.hardpoints.tie_inner.{a}": inner[j] for j, a in enumerate("xyz")})
    return veh.with_overrides(ov)


def test_parallel_equal_wishbones_do_not_camber():
    veh = _parallel_wishbones(VARIANTS["split_lower"][0])
    fn = kc_function(veh, "front")
    names = list(kc_function.__globals__["QUANTITIES"])
    cam = [float(fn(z, 0.0)[names.index("camber")]) for z in np.linspace(-0.08, 0.08, 9)]
    assert max(cam) - min(cam) < 1e-12
    # the upright translates on the arms' circle: the roll centre is on the ground line
    # through the arms' (parallel) direction, i.e. at the contact point's height at design
    assert float(fn(0.0, 0.0)[names.index("roll_centre")]) == pytest.approx(0.0, abs=1e-9)


def _set(ov, name, pt):
    ov.update({f"front.hardpoints.{name}.{a}": float(pt[j]) for j, a in enumerate("xyz")})


def _meet(p1, d1, p2, d2):
    """Where the 2-D lines p1 + s d1 and p2 + t d2 meet."""
    s, _ = np.linalg.solve(np.column_stack([d1, -d2]), p2 - p1)
    return p1 + s * d1


def _kc_at_design(veh):
    fn = kc_function(veh, "front")
    names = list(kc_function.__globals__["QUANTITIES"])
    return dict(zip(names, np.asarray(fn(0.0, 0.0)).ravel(), strict=True))


def _contact(veh):
    pose = corner_pose(veh, "front", 1, 0.0, 0.0)
    return _np(contact_geometry(pose.wheel_centre, pose.orientation[:, 1])["p"])


def test_roll_centre_against_the_front_view_instant_centre():
    """Reimpell's hand construction on a double wishbone whose pivot axes run along x with
    both ball joints and the contact point in one cross plane (then the front-view motion is
    planar and the construction exact): the instant centre is where the arms' lines meet,
    the roll centre where the line from the contact point through it crosses the centre
    plane."""
    veh = VARIANTS["double_wishbone"][0]
    ov = {"front.linkage": "double_wishbone"}
    b, c = np.array([0.0, 0.80, 0.13]), np.array([0.0, 0.72, 0.52])
    lo, up = np.array([0.38, 0.15]), np.array([0.47, 0.46])  # pivot axes (y, z)
    _set(ov, "lower_outer", b)
    _set(ov, "upper_outer", c)
    for end, x in (("front", 0.2), ("rear", -0.2)):
        _set(ov, f"lower_{end}", [x, *lo])
        _set(ov, f"upper_{end}", [x, *up])
    veh = veh.with_overrides(ov)
    ic = _meet(b[1:], b[1:] - lo, c[1:], c[1:] - up)
    pc = _contact(veh)
    rc = pc[2] + (ic[1] - pc[2]) * (0 - pc[1]) / (ic[0] - pc[1])
    assert 0.02 < rc < 0.3  # a realistic roll centre, so the check is not degenerate
    assert _kc_at_design(veh)["roll_centre"] == pytest.approx(rc, abs=1e-9)


def test_anti_dive_against_the_side_view_instant_centre():
    """The side-view hand construction on a double wishbone whose pivot axes run along y
    with both ball joints and the contact point in one side plane (planar side-view motion):
    the arms' side-view lines meet in the instant centre; anti-dive = tan(theta) l / h x the
    front brake share, theta the slope of the line from the contact point to it."""
    veh = VARIANTS["double_wishbone"][0]
    pc = _contact(veh)
    ov = {"front.linkage": "double_wishbone"}
    b, c = np.array([0.02, pc[1], 0.13]), np.array([-0.03, pc[1], 0.52])
    lo, up = np.array([-0.35, 0.16]), np.array([-0.30, 0.50])  # pivot axes (x, z)
    _set(ov, "lower_outer", b)
    _set(ov, "upper_outer", c)
    for end, y in (("front", 0.55), ("rear", 0.35)):
        _set(ov, f"lower_{end}", [lo[0], y, lo[1]])
        _set(ov, f"upper_{end}", [up[0], y, up[1]])
    veh = veh.with_overrides(ov)
    ic = _meet(b[[0, 2]], b[[0, 2]] - lo, c[[0, 2]], c[[0, 2]] - up)
    tan_theta = (ic[1] - pc[2]) / (pc[0] - ic[0])
    expect = tan_theta * veh.wheelbase / veh.chassis.cog_height * veh.brakes.front_share
    assert 0.05 < expect < 1.0
    assert _kc_at_design(veh)["anti_brake"] == pytest.approx(expect, rel=1e-9)


@pytest.mark.parametrize("name", ["split_lower", "double_wishbone", "rear_double_wishbone"])
def test_the_equivalent_kingpin_model_matches_to_first_order(name):
    """The kingpin model built from the linkage's design derivatives (kc.equivalent_kingpin)
    poses the wheel like the linkage up to second order: halving the travel and the rack
    quarters the wheel-centre and orientation differences. The kingpin model's coordinate
    is the vertical travel of the upright point at the axis ground point K; the linkage's
    is mapped to it to first order."""
    veh, axle = VARIANTS[name]
    kp = veh.with_overrides(equivalent_kingpin(veh, axle))
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    pose_l, st = lk.corner_pose(veh, axle, 1, z, u)
    k0 = _np(lk.corner_pose(veh, axle, 1, 0.0, 0.0)[0].axis_point)
    scale = float(ca.Function("s", [z, u], [ca.jacobian(st.motion.apply(k0)[2], z)])(0, 0))
    fl = ca.Function("fl", [z, u], [pose_l.wheel_centre, ca.vec(pose_l.orientation)])
    steered = axle == "front"
    pose_k = corner_pose(kp, axle, 1, z, steer_angle(kp, 1, u, axle) if steered else 0 * u)
    fk = ca.Function("fk", [z, u], [pose_k.wheel_centre, ca.vec(pose_k.orientation)])

    def diff(t):
        uu = t if steered else 0.0
        a, b = fl(t / scale, uu), fk(t, uu)
        return max(np.abs(_np(a[0]) - _np(b[0])).max(), np.abs(_np(a[1]) - _np(b[1])).max())

    d1, d2 = diff(0.02), diff(0.01)
    assert d1 < 1e-2
    assert d2 / d1 == pytest.approx(0.25, abs=0.05), (d1, d2)


def test_kc_table_reproduces_the_kingpin_inputs_at_design():
    veh = default_vehicle()
    t = kc_table(veh, "front", "travel", n=3)
    kp = veh.front.kingpin
    assert t.values["caster"][1] == pytest.approx(kp.caster_angle, abs=1e-12)
    assert t.values["kpi"][1] == pytest.approx(kp.kingpin_inclination, abs=1e-12)
    assert t.values["trail"][1] == pytest.approx(kp.caster_trail, abs=1e-12)
    assert t.values["kingpin_offset"][1] == pytest.approx(kp.kingpin_offset, abs=1e-12)
    assert t.values["camber"][1] == pytest.approx(veh.front.static_camber, abs=1e-12)
    assert t.values["camber"][2] < t.values["camber"][1]  # camber gain < 0: bump cambers in
    assert t.values["roll_centre"][1] == pytest.approx(veh.front.roll_centre_height,
                                                       abs=0.01)
    np.testing.assert_allclose(t.values["wheel_travel"], [-0.08, 0.0, 0.08], atol=1e-9)


@pytest.mark.slow
def test_the_kinematics_command_prints_and_plots(tmp_path, capsys):
    from sbtv.cli import main

    rc = main(["kinematics", "--kinematics", "hardpoints", "--rows", "3", "--plot",
               str(tmp_path / "kc")])
    out = capsys.readouterr().out
    assert rc == 0
    assert "front axle (hardpoints: split_lower), against wheel travel" in out
    assert "rear axle (hardpoints: double_wishbone), against wheel travel" in out
    assert "front axle (hardpoints: split_lower), against rack travel" in out
    for name in ("kc_front_travel.png", "kc_front_rack.png", "kc_rear_travel.png"):
        assert (tmp_path / "kc" / name).stat().st_size > 10_000
    # the design row of the kingpin model reads its inputs back
    rc = main(["kinematics", "--axle", "front", "--rows", "3"])
    out = capsys.readouterr().out
    design = next(line for line in out.splitlines()
                  if line.split()[:2] == ["0.0", "0.0"])
    assert design.split()[5] == "7.00" and design.split()[6] == "11.00"  # caster, KPI


@pytest.mark.parametrize("args, key", [(["--travel", "0"], "--travel"),
                                       (["--rows", "1"], "--rows"),
                                       (["--set", "front.hardpoints.lower_front.q=1"],
                                        "front.hardpoints.lower_front.q")])
def test_the_kinematics_command_refuses_bad_input(args, key, capsys):
    from sbtv.cli import main

    assert main(["kinematics", *args]) == 2
    assert key in capsys.readouterr().err


@pytest.mark.parametrize("overrides, key", [
    ({"front.linkage": "mcpherson"}, "front.hardpoints.strut_top"),
    ({"front.hardpoints.spring_lower.x": -0.02, "front.hardpoints.spring_lower.y": 0.6,
      "front.hardpoints.spring_lower.z": 0.78}, "front.hardpoints.spring_chassis"),
    ({"front.hardpoints.tie_inner.x": -0.126, "front.hardpoints.tie_inner.y": 0.7519,
      "front.hardpoints.tie_inner.z": 0.30}, "front.hardpoints.tie_inner"),
    # the upper ball joint on its wishbone's pivot axis: the arm cannot lift it
    ({"front.hardpoints.upper_outer.x": -0.03, "front.hardpoints.upper_outer.y": 0.47,
      "front.hardpoints.upper_outer.z": 0.47415}, "front.hardpoints"),
])
def test_a_linkage_that_cannot_work_is_refused_naming_its_point(overrides, key):
    from sbtv.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        default_vehicle().with_overrides({"front.kinematics": "hardpoints", **overrides})
    assert err.value.key == key


def test_a_kingpin_axle_ignores_its_hardpoints():
    from sbtv.model.params import vehicle_digest

    veh = default_vehicle()
    moved = veh.with_overrides({"front.hardpoints.lower_front.x": 0.0,
                                "front.hardpoints.lower_front.y": 0.0,
                                "front.hardpoints.lower_front.z": 0.0})
    assert vehicle_digest(moved) == vehicle_digest(veh)
    hp = veh.with_overrides({"front.kinematics": "hardpoints"})
    assert vehicle_digest(hp) != vehicle_digest(veh)


@pytest.mark.parametrize("kinematics", ["kingpin", "hardpoints"])
def test_every_point_stores_the_kc_quantities_of_its_corner(kinematics):
    """The model's per-wheel K&C outputs (stored at every envelope point) equal the K&C
    table's at the same travel and rack, with the body level (then road and body agree)."""
    from sbtv.model.kc import QUANTITIES
    from sbtv.model.vehicle import build_qss_model

    veh = default_vehicle().with_overrides({"front.kinematics": kinematics,
                                            "rear.kinematics": kinematics})
    model = build_qss_model(veh)
    x = model.design_state(50 / 3.6, veh)
    z1, rack = 0.03, 0.012
    x[model.state_names.index("z1")] = z1
    x[model.state_names.index("rack")] = rack
    _, out = model.evaluate(x, np.zeros(len(model.input_names)), 50 / 3.6, 1.0, veh)
    kc = dict(zip(QUANTITIES, np.asarray(kc_function(veh, "front")(z1, rack)).ravel(),
                  strict=True))
    pairs = {"caster1": "caster", "kpi1": "kpi", "kingpin_offset1": "kingpin_offset",
             "scrub_radius1": "scrub_radius", "mech_trail1": "trail", "camber1": "camber",
             "steer1": "steer", "roll_centre1": "roll_centre", "anti_brake1": "anti_brake",
             "anti_drive1": "anti_drive", "spring_ratio1": "mr_spring",
             "wheel_travel1": "wheel_travel"}
    for output, quantity in pairs.items():
        assert out[output] == pytest.approx(kc[quantity], rel=1e-9, abs=1e-12), output
