"""The double wishbone, in closed form (Rill, Road Vehicle Dynamics, 2012, sec. 4.3): the lower
ball joint B turns about its wishbone's pivot axis, and its imposed height gives the angle
from a cos(theta) + b sin(theta) = c; the upper ball joint C turns about its axis at the
fixed distance |C - B|, the same equation; the upright then turns about B-C until the tie
rod's outer joint keeps the tie-rod length, the same equation again. The travel coordinate z
is the vertical travel of B; the force elements' lower mounts ride on the lower wishbone."""

from __future__ import annotations

from typing import Any

import casadi as ca

from sbtv.model.kinematics import normalize
from sbtv.model.linkage.common import (
    LinkageState,
    circle,
    hardpoint,
    mounts,
    solve_acb,
    upright_through,
    wishbone,
)


def state(veh: Any, axle: str, side: int, z: Any, u: Any) -> LinkageState:
    """The linkage at travel ``z`` (m, of the lower ball joint) and rack travel ``u`` (m)."""
    b0 = hardpoint(veh, axle, "lower_outer", side)
    b, rot_arm = wishbone(veh, axle, side, "lower", z)
    u1, u2 = (hardpoint(veh, axle, n, side) for n in ("upper_front", "upper_rear"))
    c0 = hardpoint(veh, axle, "upper_outer", side)
    e = normalize(u2 - u1)
    o, r, er = circle(u1, e, c0)
    d = o - b
    aa, bb = 2 * ca.dot(d, r), 2 * ca.dot(d, er)
    # the design value of bb picks the branch (psi = 0 at design)
    s = ca.sign(2 * ca.dot(o - b0, er))
    psi = solve_acb(aa, bb, ca.sumsqr(c0 - b0) - ca.sumsqr(d) - ca.sumsqr(r), s)
    c = o + r * ca.cos(psi) + er * ca.sin(psi)
    motion = upright_through(veh, axle, side, u, b0, b, c0, c)
    arm = {"on": "lower_arm", "rot": rot_arm, "pivot": hardpoint(veh, axle, "lower_front",
                                                                  side)}
    return LinkageState(motion=motion, mounts=mounts(veh, axle, side, motion, arm))
