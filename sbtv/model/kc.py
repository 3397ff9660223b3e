"""Kinematics-and-compliance (K&C) quantities of an axle, as a K&C rig measures them: the
wheel's alignment, the steering axis, the roll centre, the anti-pitch geometry, the force
elements' motion ratios and the steering ratio, against wheel travel and rack travel.

Both kinematics models answer (``kingpin``: :mod:`sbtv.model.kinematics`, ``hardpoints``:
:mod:`sbtv.model.linkage`), from the same posed corner, so the two can be laid side by side.
All values are exact derivatives of the pose (CasADi AD), in SI units; the left corner is
measured (the right one mirrors it), the Ackermann share from both.

Definitions (ISO 8855 signs, the notes' §3; W wheel centre, P contact point, K the steering
axis' ground point, e its direction, e_x / e_y the wheel's heading and lateral direction in
the road plane, the left corner):

* camber > 0 top outward; toe > 0 toe-in; caster atan(-e_x / e_z); KPI atan(-e_y / e_z);
* kingpin offset: the lateral distance (along e_y) from the axis, at the wheel centre's
  height, to W, > 0 axis inboard; scrub radius the same at the ground, from K to P;
  mechanical (caster) trail: (K - P) . e_x, > 0 K ahead of P;
* roll-centre height: the line through P normal to the front-view path of the upright
  point at P meets the vehicle's centre plane at h = P_z + P_y v_y / v_z (Reimpell; v the
  velocity of that point per unit travel), the symmetric (heave) kinematic roll centre;
* anti-pitch, in % of the pitch that a geometry without it would take, side-view path
  slopes times wheelbase over CoG height: braking on outboard brakes (the upright point at
  P), front anti-dive = (v_x / v_z) (l / h) front_share, rear anti-lift = -(v_x / v_z)
  (l / h) (1 - front_share); driving through inboard motors (the wheel centre's path, the
  motors react on the body), front anti-lift = (w_x / w_z) (l / h), rear anti-squat =
  -(w_x / w_z) (l / h), each for the whole drive force on that axle;
* motion ratios dc / dz_W of spring, damper and anti-roll-bar drop link (c the element's
  compression, z_W the reference wheel centre's height; 1 in the kingpin model, whose
  rates are wheel rates) and the spring's wheel rate k_s MR^2;
* steering ratio d(delta) / du (rad per m of rack) of the left wheel, and the Ackermann
  share (delta_i - delta_o) / (delta_i,ideal - delta_o) with cot(delta_o) - cot(delta_i,ideal)
  = track / wheelbase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from sbtv.model.kinematics import (
    angular_rate,
    contact_geometry,
    corner_pose,
    design_points,
    steer_angle,
)
from sbtv.model.linkage import MOUNTS, element_travel
from sbtv.model.linkage import corner_pose as linkage_pose
from sbtv.model.params import Vehicle

QUANTITIES: dict[str, tuple[str, str]] = {
    "wheel_travel": ("m", "vertical travel of the wheel centre (bump > 0)"),
    "rack_travel": ("m", "rack travel (> 0 steers left)"),
    "steer": ("rad", "left wheel steer angle (> 0 left)"),
    "camber": ("rad", "camber (> 0 top outward)"),
    "toe": ("rad", "toe (> 0 toe-in)"),
    "caster": ("rad", "caster angle"),
    "kpi": ("rad", "kingpin inclination"),
    "kingpin_offset": ("m", "kingpin offset at wheel-centre height (> 0 axis inboard)"),
    "scrub_radius": ("m", "scrub radius at the ground (> 0 axis ground point inboard)"),
    "trail": ("m", "mechanical (caster) trail at the ground (> 0 ahead)"),
    "half_track": ("m", "lateral position of the contact point"),
    "roll_centre": ("m", "kinematic roll-centre height"),
    "anti_brake": ("-", "front anti-dive / rear anti-lift in braking (outboard brakes)"),
    "anti_drive": ("-", "front anti-lift / rear anti-squat in driving (inboard motors)"),
    "mr_spring": ("-", "spring motion ratio dc/dz_W"),
    "mr_damper": ("-", "damper motion ratio dc/dz_W"),
    "mr_arb": ("-", "anti-roll-bar drop-link motion ratio ds/dz_W"),
    "wheel_rate": ("N/m", "spring wheel rate"),
    "steering_ratio": ("rad/m", "left wheel steer per rack travel"),
    "ackermann": ("-", "Ackermann share (nan at straight ahead)"),
}
"""The K&C quantities (name -> unit, description); fractions ("-") are 1 = 100 %."""


def _pose(veh: Vehicle, axle: str, side: int, z: Any, u: Any) -> tuple[Any, Any]:
    """(pose, linkage state or None) of a corner at coordinate z and rack u."""
    if getattr(veh, axle).kinematics == "hardpoints":
        return linkage_pose(veh, axle, side, z, u)
    return corner_pose(veh, axle, side, z, steer_angle(veh, side, u, axle)), None


def _heading(pose: Any) -> Any:
    geo = contact_geometry(pose.wheel_centre, pose.orientation[:, 1])
    return ca.atan2(geo["e_x"][1], geo["e_x"][0])


def axis_geometry(side: int, w: Any, geo: dict[str, Any], k: Any, e: Any) -> dict[str, Any]:
    """The steering axis (point ``k``, unit direction ``e`` upward) against a wheel of
    ``side`` with centre ``w`` and contact geometry ``geo`` (:func:`~sbtv.model.kinematics.
    contact_geometry`): caster and KPI in the side and front views, the kingpin offset at
    wheel-centre height and the scrub radius at the ground along the wheel's lateral
    direction, the mechanical trail along its heading (module docstring's signs)."""
    k_ground = k - k[2] / e[2] * e  # the axis' ground point (the kingpin model's rides up)
    k_wc = k + (w[2] - k[2]) / e[2] * e
    return {"caster": ca.atan2(-e[0], e[2]), "kpi": ca.atan2(-side * e[1], e[2]),
            "kingpin_offset": side * ca.dot(w - k_wc, geo["e_y"]),
            "scrub_radius": side * ca.dot(geo["p"] - k_ground, geo["e_y"]),
            "trail": ca.dot(k_ground - geo["p"], geo["e_x"])}


def path_geometry(veh: Vehicle, axle: str, w: Any, p: Any, dw: Any, om: Any
                  ) -> dict[str, Any]:
    """Roll centre and anti-pitch of a wheel whose centre ``w`` moves by ``dw`` and whose
    upright turns at ``om`` per unit travel, ``p`` its contact point (module docstring): the
    upright point at the contact moves with v = dW + om x (P - W)."""
    v = dw + ca.cross(om, p - w)
    l_h = veh.wheelbase / veh.chassis.cog_height
    share = veh.brakes.front_share if axle == "front" else 1 - veh.brakes.front_share
    sgn = 1.0 if axle == "front" else -1.0
    return {"roll_centre": p[2] + p[1] * v[1] / v[2],
            "anti_brake": sgn * v[0] / v[2] * l_h * share,
            "anti_drive": sgn * dw[0] / dw[2] * l_h}


def kc_function(veh: Vehicle, axle: str) -> ca.Function:
    """``(z, u) -> quantities`` of :data:`QUANTITIES` for ``axle`` (z the kinematics' own
    travel coordinate, :func:`wheel_travel_coordinate` inverts the wheel travel)."""
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    ax = getattr(veh, axle)
    pose, link = _pose(veh, axle, 1, z, u)
    pose_r, _ = _pose(veh, axle, -1, z, u)
    w, rot = pose.wheel_centre, pose.orientation
    geo = contact_geometry(w, rot[:, 1])
    p = geo["p"]
    d0 = design_points(veh, axle, 1)
    if link is not None:
        w_ref = link.motion.apply(d0["w0"])
    else:
        w_ref = w
    dzw = ca.jacobian(w_ref[2], z)
    delta_l, delta_r = _heading(pose), _heading(pose_r)
    out: dict[str, Any] = {
        "wheel_travel": w_ref[2] - ca.substitute(w_ref[2], ca.vertcat(z, u), ca.DM.zeros(2)),
        "rack_travel": u, "steer": delta_l,
        # the left wheel's spin axis points outward: sin(camber) = -e_n . e_y (ISO)
        "camber": -ca.asin(geo["sin_camber"]), "toe": -delta_l, "half_track": p[1],
        **axis_geometry(1, w, geo, pose.axis_point, pose.axis_direction),
        **path_geometry(veh, axle, w, p, ca.jacobian(w, z),
                        angular_rate(ca.jacobian(ca.vec(rot), z), rot)),
    }
    for m in MOUNTS:
        if link is None:
            out[f"mr_{m}"] = ca.SX(1.0)
            continue
        out[f"mr_{m}"] = ca.jacobian(element_travel(veh, axle, 1, link, m), z) / dzw
    if link is None:
        out["wheel_rate"] = ca.SX(ax.spring_rate)
    else:
        # the element's rate from the reference hub at design (linkage.force_elements)
        mr0 = ca.substitute(out["mr_spring"], ca.vertcat(z, u), ca.DM.zeros(2))
        out["wheel_rate"] = ax.spring_rate / mr0**2 * out["mr_spring"]**2
    out["steering_ratio"] = ca.jacobian(delta_l, u)
    # Ackermann: inner (left, in a left turn) against the ideal for the outer's angle
    cot_i = 1 / ca.tan(delta_r) - ax.track / veh.wheelbase
    ideal = ca.atan2(1, cot_i)
    out["ackermann"] = (delta_l - delta_r) / (ideal - delta_r)
    names = list(QUANTITIES)
    return ca.Function(f"kc_{axle}", [z, u], [ca.vertcat(*[out[n] for n in names])],
                       ["z", "u"], ["kc"])


@dataclass(frozen=True)
class KCTable:
    """K&C quantities of one axle over a sweep: ``values[name]`` per row."""

    axle: str
    sweep: str
    """``travel`` (wheel travel, rack at centre) or ``rack`` (rack travel, design height)."""
    values: dict[str, np.ndarray]


def wheel_travel_coordinate(fn: ca.Function, travel: float, u: float = 0.0) -> float:
    """The travel coordinate z at which the wheel centre has risen ``travel`` (m), by
    secant steps on the exact function (the linkages' z is a joint's travel, not the
    wheel's)."""
    i = list(QUANTITIES).index("wheel_travel")

    def zw(zc: float) -> float:
        return float(fn(zc, u)[i])

    a, b = 0.0, travel if travel else 1e-3
    fa, fb = zw(a) - travel, zw(b) - travel
    for _ in range(30):
        if abs(fb) < 1e-12 or fb == fa:
            break
        a, b, fa = b, b - fb * (b - a) / (fb - fa), fb
        fb = zw(b) - travel
    return b


def kc_table(veh: Vehicle, axle: str, sweep: str = "travel", n: int = 9,
             travel: float = 0.08) -> KCTable:
    """The K&C table of ``axle``: ``travel`` sweeps the wheel travel over +-``travel`` (m)
    at rack centre, ``rack`` the rack over its travel at design height; ``n`` rows."""
    fn = kc_function(veh, axle)
    if sweep == "travel":
        pts = [(wheel_travel_coordinate(fn, t), 0.0) for t in np.linspace(-travel, travel, n)]
    elif sweep == "rack":
        st = veh.steering if axle == "front" else veh.rear_steering
        pts = [(0.0, float(r)) for r in np.linspace(-st.rack_travel_max, st.rack_travel_max,
                                                     n)]
    else:
        raise ValueError(f"sweep {sweep!r}: 'travel' or 'rack'")
    rows = np.array([np.asarray(fn(zc, uu)).ravel() for zc, uu in pts])
    values = {name: rows[:, j] for j, name in enumerate(QUANTITIES)}
    if sweep == "travel":
        values["ackermann"] = np.full(n, math.nan)
    return KCTable(axle=axle, sweep=sweep, values=values)


def equivalent_kingpin(veh: Vehicle, axle: str) -> dict[str, Any]:
    """Kingpin-model parameters with the same first-order kinematics as ``axle``'s linkage
    at design: the steering axis (caster, KPI, caster trail, kingpin offset), the upright's
    twist per unit vertical travel of the axis ground point K (longitudinal path, lateral
    path as the roll-centre height h = (v_y / v_z) T / 2, camber gain, bump steer, caster
    gain), and on a steered front the steering arm 1 / |w_u| (the upright's turn per rack
    travel) and the Ackermann share from the heading's d^2 psi / du^2 = 2 c k / arm^2,
    k = ackermann T / (2 l), c = d psi / d delta; the wheel rates (spring, bump stop,
    anti-roll bar, damper) per metre of K's travel. Returned as
    overrides (dotted paths, SI) with ``<axle>.kinematics = "kingpin"``; the kingpin model
    then matches the linkage's pose to first order in travel and rack
    (tests/test_linkage.py)."""
    ax = getattr(veh, axle)
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    pose, link = _pose(veh, axle, 1, z, u)
    w, rot = pose.wheel_centre, pose.orientation
    k, e = pose.axis_point, pose.axis_direction
    om = angular_rate(ca.jacobian(ca.vec(rot), z), rot)
    v_k = ca.jacobian(w, z) + ca.cross(om, k - w)
    geo = contact_geometry(w, rot[:, 1])
    p = geo["p"]
    k_w = k + (w[2] - k[2]) / e[2] * e
    delta = _heading(pose)
    d1 = ca.jacobian(delta, u)
    d2 = ca.jacobian(d1, u)
    om_u = ca.norm_2(angular_rate(ca.jacobian(ca.vec(rot), u), rot))
    # the reference wheel centre's vertical velocity (the wheel rates' travel)
    d0 = design_points(veh, axle, 1)
    w_ref = link.motion.apply(d0["w0"]) if link is not None else w
    v_wz = ca.jacobian(w_ref[2], z)
    f = ca.Function("eq", [z, u], [e, k - p, w - k_w, v_k, om, d1, d2, om_u, v_wz])
    e0, kp0, wk0, vk0, om0, d10, d20, omu0, vw0 = (np.asarray(a).ravel()
                                                   for a in f(0.0, 0.0))
    vz = vk0[2]
    out: dict[str, Any] = {
        f"{axle}.kinematics": "kingpin",
        f"{axle}.kingpin.caster_angle": float(math.atan2(-e0[0], e0[2])),
        f"{axle}.kingpin.kingpin_inclination": float(math.atan2(-e0[1], e0[2])),
        f"{axle}.kingpin.caster_trail": float(kp0[0]),
        f"{axle}.kingpin.kingpin_offset": float(wk0[1]),
        f"{axle}.longitudinal_path": float(vk0[0] / vz),
        f"{axle}.roll_centre_height": float(vk0[1] / vz * ax.track / 2),
        # a_z = R_z(-bs z) R_x(-cg z) R_y(-cc z) on the left corner: its rate is -(cg, cc, bs)
        f"{axle}.camber_gain": float(-om0[0] / vz),
        f"{axle}.caster_gain": float(-om0[1] / vz),
        f"{axle}.bump_steer": float(-om0[2] / vz),
    }
    # the wheel rates are per metre of the wheel centre's travel, the kingpin model's per
    # metre of K's: k_K = k_W (dz_W / dz_K)^2 (the gap of the bump stop scales with the ratio)
    ratio = float(vw0[0]) / vz
    for name in ("spring_rate", "bump_stop_rate", "anti_roll_bar_rate", "damper_rate"):
        out[f"{axle}.{name}"] = float(getattr(ax, name)) * ratio**2
    out[f"{axle}.bump_stop_gap"] = float(ax.bump_stop_gap) / ratio
    if axle == "front":
        # the kingpin model turns the upright by delta = u / arm (+ Ackermann) about its
        # axis; its heading moves c = d(heading)/d(delta) per radian of that turn
        arm = 1.0 / float(omu0[0])
        c = float(d10[0]) * arm
        out["steering.steering_arm"] = arm
        k_ack = float(d20[0]) * arm**2 / (2 * c)
        out["steering.ackermann"] = k_ack * 2 * veh.wheelbase / ax.track
    return out
