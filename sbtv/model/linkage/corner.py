"""A linkage corner as the model and the K&C table use it: the pose (the wheel on the upright,
the steering axis as the instantaneous screw axis with the rack) and the force elements'
generalised forces through their mounts."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca

from sbtv.model.kinematics import CornerPose, angular_rate, design_points
from sbtv.model.linkage.common import (
    MOUNTS,
    Implicit,
    LinkageState,
    UprightMotion,
    element_travel,
)
from sbtv.model.linkage.double_wishbone import state as double_wishbone_state
from sbtv.model.linkage.mcpherson import state as mcpherson_state
from sbtv.model.linkage.multilink import state as multilink_state
from sbtv.model.linkage.split_lower import state as split_lower_state

KINDS: dict[str, Callable[..., LinkageState]] = {
    "double_wishbone": double_wishbone_state, "mcpherson": mcpherson_state,
    "split_lower": split_lower_state, "multilink": multilink_state}
"""Linkage kind -> its module's ``state(veh, axle, side, z, u)``."""


def linkage_state(veh: Any, axle: str, side: int, z: Any, u: Any) -> LinkageState:
    """The linkage of ``axle`` at travel ``z`` (m) and rack travel ``u`` (m)."""
    return KINDS[getattr(veh, axle).linkage](veh, axle, side, z, u)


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
    om = angular_rate(d_du(ca.vec(rot)), rot)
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
                         implicit=new_imp)
    pose = CornerPose(wheel_centre=w_u, orientation=rot_u @ d["r0"], axis_point=k_u,
                      axis_direction=e_u)
    return pose, state


def force_elements(veh: Any, axle: str, side: int, state: LinkageState, mate: LinkageState,
                   iz: int, preload: Any, bump_smooth: float,
                   jac: Callable[[Any], Any], at_design: Callable[[list[Any]], list[Any]]
                   ) -> dict[str, Any]:
    """Generalised forces (nq-vectors, to be subtracted from the Jourdain sums) of one
    corner's force elements on its linkage, ``iz`` the index of this corner's travel in the
    caller's generalised coordinates q.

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
      ``damper_rate`` and ``damper_jacobian`` for the caller, which has the rates);
    * ``spring_ratio``: the spring's motion ratio at the state (an output).

    ``jac(expr)`` is the caller's total Jacobian by its generalised coordinates q (with
    implicit loop closures, their unknowns' share included) and ``at_design(list)`` its
    substitution of the design position.
    """
    ax = getattr(veh, axle)
    z_ref = state.motion.apply(design_points(veh, axle, side)["w0"])[2]

    c_s, c_d, s_i = (element_travel(veh, axle, side, state, m) for m in MOUNTS)
    s_m = element_travel(veh, axle, -side, mate, "arb")
    j_s, j_d, j_a = (jac(c) for c in (c_s, c_d, s_i))
    # the design rates, in one substitution (each one separately copies the linkage's graph)
    dz_ref = jac(z_ref)[iz]
    dzw, ds, dd, da = at_design([dz_ref, j_s[iz], j_d[iz], j_a[iz]])
    mr_s, mr_d, mr_a = ds / dzw, dd / dzw, da / dzw
    out: dict[str, Any] = {"spring_ratio": j_s[iz] / dz_ref}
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


