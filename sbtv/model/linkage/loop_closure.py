"""Loop closure for the linkages without a closed form (split lower links, multi-link): the
link lengths r(y; z, u) = 0 in the upright's motion y (a Gibbs rotation vector, and for the
multi-link the x, y travel of the reference wheel centre), solved in the graph by a
first-order predictor from the design (the implicit-function theorem) and
:data:`NEWTON_STEPS` unrolled Newton steps. The solved value is kept apart from a symbol for
y with its derivative -r_y^-1 dr/d(z, u) (:class:`~sbtv.model.linkage.common.Implicit`): the
model differentiates with that and substitutes the value last, at half the graph of
differentiating through the steps (docs/kinematics.md)."""

from __future__ import annotations

from typing import Any

import casadi as ca

from sbtv.model.kinematics import design_points
from sbtv.model.linkage.common import (
    LINKS,
    Implicit,
    LinkageState,
    UprightMotion,
    gibbs,
    hardpoint,
    mounts,
    tie_inner,
    wishbone,
)

NEWTON_STEPS = 4
"""Newton steps after the first-order predictor for the loop-closure linkages: with them the
link lengths hold to < 1e-10 m over +-0.08 m travel and the axle's rack travel
(tests/test_linkage.py); three leave 9e-9 m (split lower links at full lock)."""

def link_residual(veh: Any, axle: str, side: int, kind: str, y: Any, z: Any, u: Any,
                   centre0: Any, centre: Any) -> tuple[Any, UprightMotion]:
    """Loop-closure residuals (m) of the links of ``kind`` that the motion ``y`` must close:
    for ``split_lower`` the two lower links and the tie rod, ``y`` the Gibbs vector of the
    upright's rotation about the upper ball joint ``centre``; for ``multilink`` all five,
    ``y`` the Gibbs vector and the x, y travel of the reference wheel centre."""
    if kind == "split_lower":
        motion = UprightMotion(rot=gibbs(y[0:3]), centre0=centre0, centre=centre)
        links = [lk for lk in LINKS[kind] if not lk[0].startswith("upper")]
    else:
        motion = UprightMotion(rot=gibbs(y[0:3]), centre0=centre0,
                               centre=centre0 + ca.vertcat(y[3], y[4], z))
        links = list(LINKS[kind])
    res = []
    for inner, outer in links:
        pi = (tie_inner(veh, axle, side, u) if inner == "tie_inner"
              else hardpoint(veh, axle, inner, side))
        po0 = hardpoint(veh, axle, outer, side)
        length = ca.norm_2(po0 - hardpoint(veh, axle, inner, side))
        res.append((ca.sumsqr(motion.apply(po0) - pi) - length**2) / (2 * length))
    return ca.vertcat(*res), motion


def loop_closure(veh: Any, axle: str, side: int, z: Any, u: Any, kind: str
                 ) -> LinkageState:
    """The ``kind`` linkage (``split_lower``, ``multilink``) at travel z and rack u: its
    unknowns y solved by the predictor and :data:`NEWTON_STEPS` Newton steps, the motion
    written in a symbol for y with the implicit-function theorem's derivative
    (:class:`~sbtv.model.linkage.common.Implicit`), the mounts on the lower rear link."""
    if kind == "split_lower":  # the upper ball joint in closed form, the rotation about it
        c0 = hardpoint(veh, axle, "upper_outer", side)
        centre, _ = wishbone(veh, axle, side, "upper", z)
        n = 3
    else:
        c0 = centre = design_points(veh, axle, side)["w0"]
        n = 5
    ys, zs, us, cs = ca.SX.sym("y", n), ca.SX.sym("z"), ca.SX.sym("u"), ca.SX.sym("c", 3)
    r_sym, _ = link_residual(veh, axle, side, kind, ys, zs, us, c0, cs)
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
    _, motion = link_residual(veh, axle, side, kind, yk, z, u, c0, centre)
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
    return LinkageState(motion=motion, mounts=mounts(veh, axle, side, motion, arm),
                        implicit=implicit)


