"""The pieces every linkage shares: hardpoints (mirrored), the closed-form root of
a cos + b sin = c, a point turning about an axis, rotations, the upright's motion and state,
the tie rod's rack joint, a wishbone's ball joint, the force elements' lower mounts."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from sbtv.model.kinematics import design_points, normalize, rodrigues, skew

LINKAGES = ("double_wishbone", "split_lower", "mcpherson", "multilink")
"""The linkage kinds (``axle.linkage``)."""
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


def circle(centre: Any, axis: Any, point0: Any) -> tuple[Any, Any, Any]:
    """A point turning about the line (``centre``, unit ``axis``): its position is
    o + r cos(theta) + (axis x r) sin(theta); returns (o, r, axis x r)."""
    rel = point0 - centre
    par = ca.dot(rel, axis) * axis
    r = rel - par
    return centre + par, r, ca.cross(axis, r)


def align(e0: Any, e1: Any) -> Any:
    """The smallest rotation taking unit ``e0`` to unit ``e1``: I + [v]x + [v]x^2 / (1 + c),
    v = e0 x e1, c = e0 . e1 (smooth away from c = -1)."""
    v = ca.cross(e0, e1)
    sv = skew(v)
    return ca.DM.eye(3) + sv + sv @ sv / (1 + ca.dot(e0, e1))


def gibbs(g: Any) -> Any:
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


def tie_inner(veh: Any, axle: str, side: int, u: Any) -> Any:
    """The tie rod's inner joint moved by the rack travel ``u``: along y, signed so that
    u > 0 steers left (a tie rod behind the wheel centre moves right)."""
    ti, to = hardpoint(veh, axle, "tie_inner", side), hardpoint(veh, axle, "tie_outer", side)
    w0 = design_points(veh, axle, side)["w0"]
    sign = ca.sign(to[0] - w0[0])
    return ti + sign * u * ca.DM([0.0, 1.0, 0.0])


def wishbone(veh: Any, axle: str, side: int, which: str, z: Any) -> tuple[Any, Any]:
    """The ball joint of the ``which`` (lower/upper) wishbone at vertical travel z (closed
    form) and the wishbone's rotation (for the mounts on it)."""
    a1, a2 = (hardpoint(veh, axle, f"{which}_{n}", side) for n in ("front", "rear"))
    b0 = hardpoint(veh, axle, f"{which}_outer", side)
    e = normalize(a2 - a1)
    o, r, er = circle(a1, e, b0)
    s = ca.sign(er[2])
    theta = solve_acb(r[2], er[2], b0[2] + z - o[2], s)
    return o + r * ca.cos(theta) + er * ca.sin(theta), rodrigues(e, theta)


def mounts(veh: Any, axle: str, side: int, motion: UprightMotion, arm: dict[str, Any]
           ) -> dict[str, Any]:
    """Where the lower mounts of :data:`MOUNTS` are: on the lower wishbone (``arm["on"]``
    ``lower_arm``: turned with it about its front pivot), on the upright, or on the line of
    a link (``link``: at the fraction of the link their design position projects to)."""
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


def upright_through(veh: Any, axle: str, side: int, u: Any, b0: Any, b: Any, c0: Any, c: Any
                    ) -> UprightMotion:
    """The upright whose steering axis runs through B and C (design B0, C0): the smallest
    rotation taking B0-C0 to B-C, then the turn chi about B-C that keeps the tie rod's
    length (a cos chi + b sin chi = c, the design branch)."""
    e0, e1 = normalize(c0 - b0), normalize(c - b)
    rot1 = align(e0, e1)
    # the turn chi about B-C that keeps the tie rod's length
    t0 = hardpoint(veh, axle, "tie_outer", side)
    ti0 = hardpoint(veh, axle, "tie_inner", side)
    ti = tie_inner(veh, axle, side, u)
    t_pre = b + rot1 @ (t0 - b0)
    o, r, er = circle(b, e1, t_pre)
    d = o - ti
    aa, bb = 2 * ca.dot(d, r), 2 * ca.dot(d, er)
    # design branch: at z = u = 0, t_pre = t0 and the design tie rod closes at chi = 0
    o0, r0_, er0 = circle(b0, e0, t0)
    s = ca.sign(2 * ca.dot(o0 - ti0, er0))
    chi = solve_acb(aa, bb, ca.sumsqr(t0 - ti0) - ca.sumsqr(d) - ca.sumsqr(r), s)
    rot = rodrigues(e1, chi) @ rot1
    return UprightMotion(rot=rot, centre0=b0, centre=b)


def link_errors(veh: Any, axle: str, side: int, motion: UprightMotion, u: Any) -> Any:
    """Each link's length at the motion (the tie rod's inner joint at rack travel ``u``)
    less its design length, for the links of the axle's linkage (m): zero where the
    linkage closes."""
    out = []
    for inner, outer in LINKS[getattr(veh, axle).linkage]:
        pi = (tie_inner(veh, axle, side, u) if inner == "tie_inner"
              else hardpoint(veh, axle, inner, side))
        po0 = hardpoint(veh, axle, outer, side)
        length = ca.norm_2(po0 - hardpoint(veh, axle, inner, side))
        out.append(ca.norm_2(motion.apply(po0) - pi) - length)
    return ca.vertcat(*out)


def element_travel(veh: Any, axle: str, side: int, state: LinkageState, name: str) -> Any:
    """The travel of force element ``name`` (:data:`MOUNTS`) at ``state`` (m, > 0 in
    bump): the compression L0 - L of the spring and the damper, L from the chassis point to
    the lower mount; for the anti-roll bar its drop link's lower mount's travel along the
    link's design direction."""
    low0 = hardpoint(veh, axle, f"{name}_lower", side)
    top = hardpoint(veh, axle, f"{name}_chassis", side)
    if name == "arb":
        return ca.dot(normalize(top - low0), state.mounts["arb"] - low0)
    return ca.norm_2(top - low0) - ca.norm_2(top - state.mounts[name])
