"""Suspension linkages from hardpoints: the upright's pose as an exact, smooth function of
the suspension travel z and the rack travel u (thesis §2.1.3, fig. 2.3: "input parameters
are the generalised coordinates z_i and u_j ... as output the model provides the position
and orientation of the uprights ... and the movement of the force elements").

Frame F and sides as :mod:`sbtv.model.kinematics`; hardpoints are given for the left corner
and mirrored (y -> -y) for the right one. Every hardpoint coordinate is a numeric vehicle
parameter, so it is a CasADi parameter of the compiled model like any other, and studies and
exact sensitivities reach it.

Linkages (``axle.linkage``), each a set of rigid links between chassis points and points of
the upright:

* ``double_wishbone``: lower and upper wishbones (pivots ``*_front``/``*_rear``, ball joints
  ``*_outer``) and a tie rod. Closed form, as Rill's textbook models (Rill, Road Vehicle
  Dynamics, 2012, sec. 4.3): the lower ball joint B turns about its wishbone's pivot axis,
  and its imposed height gives the angle from a cos(theta) + b sin(theta) = c; the upper
  ball joint C turns about its axis at the fixed distance |C - B|, the same equation; the
  upright then turns about B-C until the tie rod's outer joint keeps the tie-rod length,
  the same equation again. The travel coordinate z is the vertical travel of B.
* ``mcpherson``: lower wishbone and ball joint B as above, a strut whose top mount T is
  chassis-fixed and whose axis (on the upright) passes through B and T, and a tie rod; the
  steering axis is B-T. Closed form; z is the vertical travel of B. (A strut axis offset from
  B is not modelled: the axis is the kingpin axis B-T.)
* ``split_lower``: a double wishbone whose lower wishbone is split into two links with their
  own outer joints (``lower_front``-``lower_front_outer``, ``lower_rear``-
  ``lower_rear_outer``): the lower ball joint is virtual and moves with steer and travel
  (the X5 E70 front, thesis 8.1).
* ``multilink``: five links (lower front/rear, upper front/rear, tie/toe link).

``split_lower`` and ``multilink`` have no closed form: their five link lengths are
loop-closure equations r(y; z, u) = 0 in the upright's motion y (Gibbs rotation vector, x and
y translation of the reference wheel centre, whose vertical travel is z). They are solved in
the graph by a first-order predictor from the design (the implicit-function theorem) and
:data:`NEWTON_STEPS` Newton steps; the steps are unrolled, so the solution and its
derivatives are smooth expressions: with a converged residual, the derivatives by automatic
differentiation are the implicit-function theorem's (a last Newton step's derivative is
-J^-1 dr/d(z, u) plus terms of the order of the residual). Tested: the link lengths hold to
1e-10 over the working range (tests/test_linkage.py).

The rack moves the tie rods' inner joints along y; its sign is chosen so that u > 0 steers
left, as the kingpin model's (tie rods behind the wheel centre move right). The steering
(kingpin) axis of every linkage is the instantaneous screw axis of the upright's motion with
u (its rotation rate w_u and the velocity of a point: the axis passes through
W + w_u x v_W / |w_u|^2), which for a double wishbone is the line B-C and for a split lower
wishbone moves with the virtual joint.

Force elements: the lower mounts of spring, damper (with its bump stop) and anti-roll-bar
drop link sit on the lower wishbone (``double_wishbone``), on the strut (``mcpherson``:
the upright) or on the line of the lower rear link (``split_lower``, ``multilink``), at the
fraction of the link their design position projects to.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from sbtv.model.kinematics import CornerPose, design_points, normalize, rodrigues, skew

LINKAGES = ("double_wishbone", "split_lower", "mcpherson", "multilink")
"""The linkage kinds (``axle.linkage``)."""
NEWTON_STEPS = 4
"""Newton steps after the first-order predictor for the loop-closure linkages: with them the
link lengths hold to < 1e-10 m over +-0.08 m travel and the axle's rack travel
(tests/test_linkage.py); three leave 9e-9 m (split lower links at full lock)."""

LINKS: dict[str, tuple[tuple[str, str], ...]] = {
    "double_wishbone": (("lower_front", "lower_outer"), ("lower_rear", "lower_outer"),
                        ("upper_front", "upper_outer"), ("upper_rear", "upper_outer"),
                        ("tie_inner", "tie_outer")),
    "split_lower": (("lower_front", "lower_front_outer"), ("lower_rear", "lower_rear_outer"),
                    ("upper_front", "upper_outer"), ("upper_rear", "upper_outer"),
                    ("tie_inner", "tie_outer")),
    "mcpherson": (("lower_front", "lower_outer"), ("lower_rear", "lower_outer"),
                  ("tie_inner", "tie_outer")),
    "multilink": (("lower_front", "lower_front_outer"), ("lower_rear", "lower_rear_outer"),
                  ("upper_front", "upper_front_outer"), ("upper_rear", "upper_rear_outer"),
                  ("tie_inner", "tie_outer")),
}
"""Rigid links (chassis point, upright point) of each linkage; the McPherson strut's top
mount ``strut_top`` is its sixth and seventh constraint (the axis B-T)."""
MOUNTS = ("spring", "damper", "arb")
"""Force elements with a chassis-side point ``<name>_chassis`` and a lower mount
``<name>_lower`` (``arb``: the drop link, from the bar's arm to the lower mount)."""
FORCE_POINTS = tuple(f"{m}_{end}" for m in MOUNTS for end in ("chassis", "lower"))


def used_points(kind: str) -> tuple[str, ...]:
    """The hardpoints a linkage of ``kind`` reads (its links, the strut top, the force
    element mounts)."""
    pts = [p for link in LINKS[kind] for p in link]
    if kind == "mcpherson":
        pts.append("strut_top")
    return tuple(dict.fromkeys([*pts, *FORCE_POINTS]))


def hardpoint(veh: Any, axle: str, name: str, side: int) -> Any:
    """Hardpoint ``name`` of ``axle`` for ``side`` (+1 left, -1 right, mirrored), m."""
    pt = getattr(getattr(veh, axle).hardpoints, name)
    return ca.vertcat(pt.x, side * pt.y, pt.z)


def solve_acb(a: Any, b: Any, c: Any, s: Any) -> Any:
    """The root of a cos(theta) + b sin(theta) = c on the branch ``s`` (+-1): theta =
    atan2(b, a) - s acos(c / sqrt(a^2 + b^2)); s = sign(b) at design gives theta = 0 there."""
    return ca.atan2(b, a) - s * ca.acos(c / ca.sqrt(a**2 + b**2))


def _circle(centre: Any, axis: Any, point0: Any) -> tuple[Any, Any, Any]:
    """A point turning about the line (``centre``, unit ``axis``): its position is
    o + r cos(theta) + (axis x r) sin(theta); returns (o, r, axis x r)."""
    rel = point0 - centre
    par = ca.dot(rel, axis) * axis
    r = rel - par
    return centre + par, r, ca.cross(axis, r)


def _align(e0: Any, e1: Any) -> Any:
    """The smallest rotation taking unit ``e0`` to unit ``e1``: I + [v]x + [v]x^2 / (1 + c),
    v = e0 x e1, c = e0 . e1 (smooth away from c = -1)."""
    v = ca.cross(e0, e1)
    sv = skew(v)
    return ca.DM.eye(3) + sv + sv @ sv / (1 + ca.dot(e0, e1))


def _gibbs(g: Any) -> Any:
    """Rotation matrix of the Gibbs (Cayley) vector g: I + 2 ([g]x + [g]x^2) / (1 + g.g)."""
    sg = skew(g)
    return ca.DM.eye(3) + 2 * (sg + sg @ sg) / (1 + ca.dot(g, g))


@dataclass(frozen=True)
class UprightMotion:
    """A rigid motion of the upright away from design: x -> centre + rot (x - centre0)."""

    rot: Any
    centre0: Any
    centre: Any

    def apply(self, x0: Any) -> Any:
        """Where the upright point with design position ``x0`` is."""
        return self.centre + self.rot @ (x0 - self.centre0)


@dataclass(frozen=True)
class LinkageState:
    """What a linkage gives at (z, u): the upright's motion and the force elements."""

    motion: UprightMotion
    mounts: dict[str, Any]
    """Lower mount positions of :data:`MOUNTS` (m)."""
    travel_point: Any
    """The design position of the point whose vertical travel is z."""
    implicit: Implicit | None = None
    """For a loop-closure linkage kept implicit: the motion's unknowns (the expressions above
    are in them)."""


@dataclass(frozen=True)
class Implicit:
    """The unknowns y of a loop closure r(y; z, u) = 0, kept as a symbol: ``value`` is the
    solved y (predictor and Newton steps, in z and u) and ``dy`` = -r_y^-1 dr/d(z, u) the
    implicit-function theorem's derivative (n x 2, in y, z and u). Derivatives taken with
    ``dy`` and the symbol, then ``value`` substituted, equal those through the Newton steps
    (to the residual) at a fraction of the graph: the model's partial velocities use it."""

    y: Any
    value: Any
    dy: Any


def _tie_inner(veh: Any, axle: str, side: int, u: Any) -> Any:
    """The tie rod's inner joint moved by the rack travel ``u``: along y, signed so that
    u > 0 steers left (a tie rod behind the wheel centre moves right)."""
    ti, to = hardpoint(veh, axle, "tie_inner", side), hardpoint(veh, axle, "tie_outer", side)
    w0 = design_points(veh, axle, side)["w0"]
    sign = ca.sign(to[0] - w0[0])
    return ti + sign * u * ca.DM([0.0, 1.0, 0.0])


def _closed_form(veh: Any, axle: str, side: int, z: Any, u: Any, kind: str) -> LinkageState:
    b0 = hardpoint(veh, axle, "lower_outer", side)
    b, rot_arm = _wishbone(veh, axle, side, "lower", z)
    if kind == "double_wishbone":
        u1, u2 = (hardpoint(veh, axle, n, side) for n in ("upper_front", "upper_rear"))
        c0 = hardpoint(veh, axle, "upper_outer", side)
        e = normalize(u2 - u1)
        o, r, er = _circle(u1, e, c0)
        d = o - b
        length2 = ca.sumsqr(c0 - b0)
        aa, bb = 2 * ca.dot(d, r), 2 * ca.dot(d, er)
        # the design value of bb picks the branch (theta = 0 at design)
        d0 = o - b0
        s = ca.sign(2 * ca.dot(d0, er))
        psi = solve_acb(aa, bb, length2 - ca.sumsqr(d) - ca.sumsqr(r), s)
        c = o + r * ca.cos(psi) + er * ca.sin(psi)
    else:  # McPherson: the axis runs from B to the chassis-fixed strut top
        c0 = c = hardpoint(veh, axle, "strut_top", side)
    e0, e1 = normalize(c0 - b0), normalize(c - b)
    rot1 = _align(e0, e1)
    # the turn chi about B-C that keeps the tie rod's length
    t0 = hardpoint(veh, axle, "tie_outer", side)
    ti0 = hardpoint(veh, axle, "tie_inner", side)
    ti = _tie_inner(veh, axle, side, u)
    t_pre = b + rot1 @ (t0 - b0)
    o, r, er = _circle(b, e1, t_pre)
    d = o - ti
    aa, bb = 2 * ca.dot(d, r), 2 * ca.dot(d, er)
    # design branch: at z = u = 0, t_pre = t0 and the design tie rod closes at chi = 0
    o0, r0_, er0 = _circle(b0, e0, t0)
    s = ca.sign(2 * ca.dot(o0 - ti0, er0))
    chi = solve_acb(aa, bb, ca.sumsqr(t0 - ti0) - ca.sumsqr(d) - ca.sumsqr(r), s)
    rot = rodrigues(e1, chi) @ rot1
    motion = UprightMotion(rot=rot, centre0=b0, centre=b)
    arm = {"on": "lower_arm", "rot": rot_arm, "pivot": hardpoint(veh, axle, "lower_front",
                                                                  side)}
    if kind == "mcpherson":
        arm = {"on": "upright"}
    return LinkageState(motion=motion, mounts=_mounts(veh, axle, side, motion, arm, {}),
                        travel_point=b0)


def _wishbone(veh: Any, axle: str, side: int, which: str, z: Any) -> tuple[Any, Any]:
    """The ball joint of the ``which`` (lower/upper) wishbone at vertical travel z (closed
    form) and the wishbone's rotation (for the mounts on it)."""
    a1, a2 = (hardpoint(veh, axle, f"{which}_{n}", side) for n in ("front", "rear"))
    b0 = hardpoint(veh, axle, f"{which}_outer", side)
    e = normalize(a2 - a1)
    o, r, er = _circle(a1, e, b0)
    s = ca.sign(er[2])
    theta = solve_acb(r[2], er[2], b0[2] + z - o[2], s)
    return o + r * ca.cos(theta) + er * ca.sin(theta), rodrigues(e, theta)


def _link_residual(veh: Any, axle: str, side: int, kind: str, y: Any, z: Any, u: Any,
                   centre0: Any, centre: Any) -> tuple[Any, UprightMotion]:
    """Loop-closure residuals (m) of the links of ``kind`` that the motion ``y`` must close:
    for ``split_lower`` the two lower links and the tie rod, ``y`` the Gibbs vector of the
    upright's rotation about the upper ball joint ``centre``; for ``multilink`` all five,
    ``y`` the Gibbs vector and the x, y travel of the reference wheel centre."""
    if kind == "split_lower":
        motion = UprightMotion(rot=_gibbs(y[0:3]), centre0=centre0, centre=centre)
        links = [lk for lk in LINKS[kind] if not lk[0].startswith("upper")]
    else:
        motion = UprightMotion(rot=_gibbs(y[0:3]), centre0=centre0,
                               centre=centre0 + ca.vertcat(y[3], y[4], z))
        links = list(LINKS[kind])
    res = []
    for inner, outer in links:
        pi = (_tie_inner(veh, axle, side, u) if inner == "tie_inner"
              else hardpoint(veh, axle, inner, side))
        po0 = hardpoint(veh, axle, outer, side)
        length = ca.norm_2(po0 - hardpoint(veh, axle, inner, side))
        res.append((ca.sumsqr(motion.apply(po0) - pi) - length**2) / (2 * length))
    return ca.vertcat(*res), motion


def _loop_closure(veh: Any, axle: str, side: int, z: Any, u: Any, kind: str
                  ) -> LinkageState:
    if kind == "split_lower":  # the upper ball joint in closed form, the rotation about it
        c0 = hardpoint(veh, axle, "upper_outer", side)
        centre, _ = _wishbone(veh, axle, side, "upper", z)
        n = 3
    else:
        c0 = centre = design_points(veh, axle, side)["w0"]
        n = 5
    ys, zs, us, cs = ca.SX.sym("y", n), ca.SX.sym("z"), ca.SX.sym("u"), ca.SX.sym("c", 3)
    r_sym, _ = _link_residual(veh, axle, side, kind, ys, zs, us, c0, cs)
    jy = ca.jacobian(r_sym, ys)
    syms = [ys, zs, us, cs]
    zero = [ca.DM.zeros(n), ca.DM(0.0), ca.DM(0.0), c0]
    j0, dr = ca.substitute([jy, ca.jacobian(r_sym, ca.vertcat(zs, us, cs))], syms, zero)
    # first-order predictor from the design (the implicit-function theorem)
    y = -ca.solve(j0, dr @ ca.vertcat(z, u, centre - c0))
    for _ in range(NEWTON_STEPS):
        jac, res = ca.substitute([jy, r_sym], syms, [y, ca.SX(z), ca.SX(u), centre])
        y = y - ca.solve(jac, res)
    # the motion in a symbol for y, with y's derivative by the implicit-function theorem
    # (the centre's dependence on z included)
    yk = ca.SX.sym(f"y_{axle}{side}", n)
    _, motion = _link_residual(veh, axle, side, kind, yk, z, u, c0, centre)
    r_y, r_z, r_u, r_c = ca.substitute(
        [jy, ca.jacobian(r_sym, zs), ca.jacobian(r_sym, us), ca.jacobian(r_sym, cs)], syms,
        [yk, ca.SX(z), ca.SX(u), centre])
    dcdz = ca.DM.zeros(3, 1) if kind == "multilink" else ca.jacobian(centre, z)
    implicit = Implicit(y=yk, value=y,
                        dy=-ca.solve(r_y, ca.horzcat(r_z + r_c @ dcdz, r_u)))
    a = hardpoint(veh, axle, "lower_rear", side)
    b_out = motion.apply(hardpoint(veh, axle, "lower_rear_outer", side))
    arm = {"on": "link", "inner": a, "outer0": hardpoint(veh, axle, "lower_rear_outer", side),
           "outer": b_out}
    return LinkageState(motion=motion, mounts=_mounts(veh, axle, side, motion, arm, {}),
                        travel_point=c0, implicit=implicit)


def _mounts(veh: Any, axle: str, side: int, motion: UprightMotion, arm: dict[str, Any],
            _: dict[str, Any]) -> dict[str, Any]:
    out = {}
    for m in MOUNTS:
        p0 = hardpoint(veh, axle, f"{m}_lower", side)
        if arm["on"] == "lower_arm":
            out[m] = arm["pivot"] + arm["rot"] @ (p0 - arm["pivot"])
        elif arm["on"] == "upright":
            out[m] = motion.apply(p0)
        else:  # on the lower rear link's line, at the fraction it projects to at design
            a, b0 = arm["inner"], arm["outer0"]
            f = ca.dot(p0 - a, b0 - a) / ca.sumsqr(b0 - a)
            out[m] = a + f * (arm["outer"] - a)
    return out


def linkage_state(veh: Any, axle: str, side: int, z: Any, u: Any) -> LinkageState:
    """The linkage of ``axle`` at travel ``z`` (m) and rack travel ``u`` (m)."""
    kind = getattr(veh, axle).linkage
    if kind in ("double_wishbone", "mcpherson"):
        return _closed_form(veh, axle, side, z, u, kind)
    return _loop_closure(veh, axle, side, z, u, kind)


def corner_pose(veh: Any, axle: str, side: int, z: Any, u: Any, implicit: bool = False
                ) -> tuple[CornerPose, LinkageState]:
    """Upright pose of a linkage corner at travel ``z`` and rack travel ``u`` and the
    linkage state; the wheel (with ``spacer_width`` and ``wheel_x_offset`` as hub offsets)
    rides on the upright, and the pose's axis is the steering axis (module docstring).

    With ``implicit`` a loop-closure linkage's expressions stay in its unknowns'
    symbol (``state.implicit``: the caller differentiates with the implicit-function
    theorem's derivative and substitutes the solved value last); otherwise the solved
    value is in them."""
    d = design_points(veh, axle, side)
    zz, uu = ca.SX.sym("z_corner"), ca.SX.sym("u_corner")
    st = linkage_state(veh, axle, side, zz, uu)
    imp = st.implicit

    def d_du(x: Any) -> Any:
        """The total derivative by u (through the loop closure's unknowns)."""
        out = ca.jacobian(x, uu)
        return out if imp is None else out + ca.jacobian(x, imp.y) @ imp.dy[:, 1]

    rot = st.motion.rot
    w = st.motion.apply(d["w0_moved"])
    w_ref = st.motion.apply(d["w0"])
    # instantaneous screw axis of the motion with u
    om = _vee(ca.reshape(d_du(ca.vec(rot)), 3, 3) @ rot.T)
    v_w = d_du(w_ref)
    e = om / ca.norm_2(om)
    k = w_ref + ca.cross(om, v_w) / ca.sumsqr(om)
    k_ground = k - k[2] / e[2] * e
    names = list(st.mounts)
    exprs = [rot, st.motion.centre, w, k_ground, e, *(st.mounts[n] for n in names)]
    if imp is not None:
        exprs += [imp.value, imp.dy]
        if not implicit:  # the solved unknowns in, then they are gone
            exprs = ca.substitute(exprs, [imp.y], [imp.value])
    # the corner's own coordinates -> the caller's, in one substitution (shared subgraphs)
    out = ca.substitute(exprs, [zz, uu], [ca.SX(z), ca.SX(u)])
    rot_u, centre_u, w_u, k_u, e_u = out[:5]
    mounts = out[5:5 + len(names)]
    new_imp = None
    if imp is not None and implicit:
        new_imp = Implicit(y=imp.y, value=out[-2], dy=out[-1])
    state = LinkageState(motion=UprightMotion(rot_u, st.motion.centre0, centre_u),
                         mounts=dict(zip(names, mounts, strict=True)),
                         travel_point=st.travel_point, implicit=new_imp)
    pose = CornerPose(wheel_centre=w_u, orientation=rot_u @ d["r0"], axis_point=k_u,
                      axis_direction=e_u)
    return pose, state


def _vee(m: Any) -> Any:
    return ca.vertcat(m[2, 1], m[0, 2], m[1, 0])


def force_elements(veh: Any, axle: str, side: int, state: LinkageState, mate: LinkageState,
                   q: Any, iz: int, preload: Any, bump_smooth: float = 2e-3,
                   jac: Any = None, at_design: Any = None) -> dict[str, Any]:
    """Generalised forces (nq-vectors, to be subtracted from the Jourdain sums) of one
    corner's force elements on its linkage, ``q`` the generalised coordinates and ``iz`` the
    index of this corner's travel.

    The vehicle's rates are *wheel* rates (per metre of vertical travel of the reference
    wheel centre, the hub without spacer and wheel offset), as a K&C rig measures them; each
    element's own rate follows from its motion ratio at design, MR = (dc/dz) / (dz_W/dz)
    (c its compression, z_W the reference wheel centre's height): k = k_wheel / MR^2. A hub
    offset then changes the wheel rate the way it does on the car (the element keeps its
    rate, the lever changes). With c the element's compression L0 - L:

    * spring: Q = -(F0 + k_s c) dc/dq, its preload F0 = ``preload`` / (dc/dz) at design
      (``preload``: the generalised force on z that holds the design position);
    * bump stop on the damper's line: Q = -k_b max(c_d - MR_d gap, 0) dc_d/dq (rounded
      over ``bump_smooth`` MR_d), k_b = bump_stop_rate / MR_d^2;
    * anti-roll bar through its drop link: s the lower mount's travel along the link's
      design direction, V = k_a (s_L - s_R)^2 / 2, k_a = anti_roll_bar_rate / MR_a^2;
    * damper (dynamic residual only): rate damper_rate / MR_d^2 along dc_d/dq (returned as
      ``damper_rate`` and ``damper_jacobian`` for the caller, which has the rates).

    ``jac(expr)`` is the caller's total Jacobian by q (default ``ca.jacobian(expr, q)``;
    with implicit loop closures it adds their unknowns' share) and ``at_design(list)`` its
    substitution of the design (default q = 0).
    """
    if jac is None:
        def jac(x: Any) -> Any:
            return ca.jacobian(x, q)
    if at_design is None:
        def at_design(xs: list[Any]) -> list[Any]:
            return ca.substitute(xs, [q], [ca.DM.zeros(q.shape[0])])
    ax = getattr(veh, axle)
    z_ref = state.motion.apply(design_points(veh, axle, side)["w0"])[2]

    def compression(name: str) -> Any:
        top = hardpoint(veh, axle, f"{name}_chassis", side)
        return (ca.norm_2(top - hardpoint(veh, axle, f"{name}_lower", side))
                - ca.norm_2(top - state.mounts[name]))

    def drop_travel(st: LinkageState, sd: int) -> Any:
        low0 = hardpoint(veh, axle, "arb_lower", sd)
        e = normalize(hardpoint(veh, axle, "arb_chassis", sd) - low0)
        return ca.dot(e, st.mounts["arb"] - low0)

    c_s, c_d = compression("spring"), compression("damper")
    s_i, s_m = drop_travel(state, side), drop_travel(mate, -side)
    j_s, j_d, j_a = (jac(c) for c in (c_s, c_d, s_i))
    # the design rates, in one substitution (each one separately copies the linkage's graph)
    dzw, ds, dd, da = at_design([jac(z_ref)[iz], j_s[iz], j_d[iz], j_a[iz]])
    mr_s, mr_d, mr_a = ds / dzw, dd / dzw, da / dzw
    out: dict[str, Any] = {}
    k_s = ax.spring_rate / mr_s**2
    f0 = preload / (mr_s * dzw)
    out["spring"] = ((f0 + k_s * c_s) * j_s).T
    gap = ax.bump_stop_gap * mr_d
    width = bump_smooth * mr_d
    bump = 0.5 * ((c_d - gap) + ca.sqrt((c_d - gap)**2 + width**2))
    out["bump_stop"] = (ax.bump_stop_rate / mr_d**2 * bump * j_d).T
    out["damper_rate"] = ax.damper_rate / mr_d**2
    out["damper_jacobian"] = j_d
    out["arb"] = (ax.anti_roll_bar_rate / mr_a**2 * (s_i - s_m) * j_a).T
    return out


MIN_LINK = 1e-3
"""Shortest link or force element (m) the validation accepts: shorter is a missing point."""
MIN_RATIO = 0.05
"""Smallest design motion ratio of a force element (|dc / dz_W|) the validation accepts:
below it the element barely moves with the wheel, and its rate k_wheel / MR^2 explodes."""


def check(veh: Any, axle: str) -> tuple[str, str] | None:
    """Why ``axle``'s linkage cannot be used, as (hardpoint key, what was expected), or None:
    a point it reads left at 0, 0, 0 (missing from the file), links and force elements of
    (near) zero length, coincident wishbone pivots, a design that does not close or steer,
    force elements that do not move with the wheel. Numeric vehicles only (the vehicle
    file's validation); remembered per geometry (~0.2 s each)."""
    key = (getattr(veh, axle), veh.steering, veh.rear_steering, veh.chassis.total_mass,
           veh.chassis.cog_x, veh.wheelbase, veh.gravity)
    if key not in _CHECKED:
        if len(_CHECKED) > 4096:
            _CHECKED.clear()
        _CHECKED[key] = _check(veh, axle)
    return _CHECKED[key]


_CHECKED: dict[Any, tuple[str, str] | None] = {}


def _check(veh: Any, axle: str) -> tuple[str, str] | None:
    ax = getattr(veh, axle)
    kind = ax.linkage
    key = f"{axle}.hardpoints"
    for name in used_points(kind):
        p = getattr(ax.hardpoints, name)
        if p.x == p.y == p.z == 0.0:
            return (f"{key}.{name}", f"a point (the {kind} linkage needs it; it is missing, "
                    "read as 0, 0, 0)")

    def pt(name: str) -> Any:
        import numpy as np

        return np.asarray(ca.DM(hardpoint(veh, axle, name, 1))).ravel()

    pairs = [*LINKS[kind], *((f"{m}_chassis", f"{m}_lower") for m in MOUNTS)]
    if kind in ("double_wishbone", "mcpherson"):
        pairs.append(("lower_front", "lower_rear"))
    if kind in ("double_wishbone", "split_lower"):
        pairs.append(("upper_front", "upper_rear"))
    if kind == "mcpherson":
        pairs.append(("strut_top", "lower_outer"))
    import numpy as np

    for a, b in pairs:
        if np.linalg.norm(pt(a) - pt(b)) < MIN_LINK:
            return (f"{key}.{a}", f"a point at least {MIN_LINK * 1e3:g} mm from {b} "
                    f"({kind}; a missing point reads 0, 0, 0)")
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    pose, st = corner_pose(veh, axle, 1, z, u)
    d0 = design_points(veh, axle, 1)
    w_ref = st.motion.apply(d0["w0"])
    heading = ca.atan2(pose.orientation[1, 0], pose.orientation[0, 0])
    res = []
    for inner, outer in LINKS[kind]:
        pi = _tie_inner(veh, axle, 1, u) if inner == "tie_inner" else hardpoint(
            veh, axle, inner, 1)
        length = ca.norm_2(hardpoint(veh, axle, outer, 1) - hardpoint(veh, axle, inner, 1))
        res.append(ca.norm_2(st.motion.apply(hardpoint(veh, axle, outer, 1)) - pi) - length)
    ratios = []
    for m in MOUNTS:
        top = hardpoint(veh, axle, f"{m}_chassis", 1)
        ratios.append(ca.jacobian(-ca.norm_2(top - st.mounts[m]), z))
    f = ca.Function("check", [z, u], [ca.vertcat(*res), ca.jacobian(w_ref[2], z),
                                      ca.vertcat(*ratios), ca.jacobian(heading, u)])
    rack = (veh.steering if axle == "front" else veh.rear_steering).rack_travel_max
    with np.errstate(all="ignore"):
        closure, dzw, mr, gain = (np.asarray(a).ravel() for a in f(0.01, 0.1 * rack))
        _, dzw0, mr0, gain0 = (np.asarray(a).ravel() for a in f(0.0, 0.0))
    if not (np.all(np.isfinite(closure)) and np.abs(closure).max() < 1e-8):
        return (f"{key}", f"a {kind} linkage that closes 10 mm from design (its loop "
                "closure fails there: check the points against the linkage kind)")
    if not (np.isfinite(dzw0[0]) and abs(dzw0[0]) > MIN_RATIO):
        return (f"{key}", f"a {kind} linkage whose wheel moves with the suspension travel")
    for m, r in zip(MOUNTS, mr0 / dzw0[0], strict=True):
        if not (np.isfinite(r) and abs(r) > MIN_RATIO):
            return (f"{key}.{m}_lower", f"a mount that moves with the wheel (motion ratio "
                    f"{r:.3g}, at least {MIN_RATIO} needed)")
    if not (np.isfinite(gain0[0]) and abs(gain0[0]) > 0.5):
        return (f"{key}.tie_inner", "a tie rod that steers the wheel (steer gain "
                f"{gain0[0]:.3g} rad/m at design)")
    return None
