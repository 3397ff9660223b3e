"""Suspension and steering kinematics of one corner, in the chassis frame.

Chassis frame F: ISO 8855 (x forward, y left, z up), origin on the ground below
the middle of the front axle at design position (the thesis, §2.1.2, puts it at
wheel-centre height; the constant shift changes nothing else). Wheels 1-4 = FL,
FR, RL, RR; ``side`` = +1 left, -1 right, and every right-hand quantity is the
mirror image (y -> -y) of the left one.

Design position (z = 0, u = 0), following the kingpin-axis notes §3:

* contact point ``P0 = (x_axle, side*track/2, 0)``; the wheel centre sits a loaded
  radius r_S0 above it along the cambered wheel's radial direction;
* the kingpin axis is fixed to the upright and given by caster angle nu, kingpin
  inclination sigma, caster trail n_tau (ground point ahead of P0) and the
  kingpin offset r_a at wheel-centre height (lateral distance wheel centre ->
  axis, > 0 axis inboard); the scrub radius follows (``r_s = r_a - r_S tan(sigma)``
  for zero camber);
* ``wheel_x_offset`` and ``spacer_width`` move the *wheel* against the upright
  (along the wheel's x axis and outward along its spin axis): the axis stays.

Motion:

* steer: rotation of the upright by delta about the kingpin axis (Rodrigues);
* suspension travel z (vertical wheel-centre travel, bump > 0): the upright moves
  along ``d = (0, side*2 h_rc/track, 1)``, which puts the kinematic roll centre at
  ``h_rc`` (the contact point's path is perpendicular to the line to the roll
  centre), and turns by the small camber-gain and bump-steer rotations about the
  axis ground point;
* rack to steer: a documented rack ratio with an Ackermann term,
  ``delta = delta_m + side*k delta_m^2``, ``delta_m = u/steering_arm``,
  ``k = ackermann*track/(2*wheelbase)``; with ``ackermann = 1`` the inner/outer
  difference is the small-angle ideal ``(track/wheelbase) delta_m^2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from sbtv.model.params import static_wheel_load

E_N = ca.DM([0.0, 0.0, 1.0])
"""Road normal of a flat, level road."""


def rot_x(a: Any) -> Any:
    """Rotation matrix about x by angle ``a`` (rad)."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def rot_y(a: Any) -> Any:
    """Rotation matrix about y by angle ``a`` (rad)."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def rot_z(a: Any) -> Any:
    """Rotation matrix about z by angle ``a`` (rad)."""
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def skew(v: Any) -> Any:
    """Cross-product matrix of a 3-vector."""
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]),
                      ca.horzcat(-v[1], v[0], 0))


def vee(m: Any) -> Any:
    """The vector of a skew-symmetric 3 x 3 matrix (the inverse of :func:`skew`)."""
    return ca.vertcat(m[2, 1], m[0, 2], m[1, 0])


def angular_rate(d_vec_rot: Any, rot: Any) -> Any:
    """The angular velocity of a body with orientation ``rot`` whose ``vec(rot)`` changes by
    ``d_vec_rot`` (9 x 1) per unit of a coordinate: vee(dR R^T)."""
    return vee(ca.reshape(d_vec_rot, 3, 3) @ rot.T)


def rodrigues(e: Any, angle: Any) -> Any:
    """Rotation by ``angle`` about the unit axis ``e``: e e^T + (I - e e^T) cos + [e]x sin."""
    eet = e @ e.T
    return eet + (ca.DM.eye(3) - eet) * ca.cos(angle) + skew(e) * ca.sin(angle)


def normalize(v: Any) -> Any:
    """Unit vector along ``v``."""
    return v / ca.norm_2(v)


def contact_geometry(w: Any, e_yw: Any, road_height: Any = 0.0) -> dict[str, Any]:
    """Contact point of a (cambered) wheel on a flat road (Rill).

    Parameters
    ----------
    w : 3-vector
        Wheel centre (m), in a frame whose z axis is the road normal.
    e_yw : 3-vector
        Unit spin axis of the wheel.
    road_height : float
        Height of the road plane (m).

    Returns
    -------
    dict
        ``e_x`` (wheel heading in the road plane), ``e_y`` (lateral in the road plane),
        ``e_zs`` (radial direction in the wheel plane), ``r_s`` (loaded radius, m),
        ``p`` (contact point), ``sin_camber`` (e_n . e_yw).
    """
    e_x = normalize(ca.cross(e_yw, E_N))
    e_zs = ca.cross(e_x, e_yw)
    r_s = (w[2] - road_height) / ca.dot(e_zs, E_N)
    p = w - r_s * e_zs
    e_y = ca.cross(E_N, e_x)
    return {"e_x": e_x, "e_y": e_y, "e_zs": e_zs, "r_s": r_s, "p": p,
            "sin_camber": ca.dot(E_N, e_yw)}


@dataclass(frozen=True)
class CornerPose:
    """Pose of one upright in the chassis frame (all 3-vectors / 3x3, SI units)."""

    wheel_centre: Any
    orientation: Any
    """Columns: the upright's x, y (wheel spin axis) and z axes."""
    axis_point: Any
    """Kingpin axis ground point (moves with the upright)."""
    axis_direction: Any
    """Unit kingpin axis direction, pointing up."""


def design_loaded_radius(veh: Any, axle: str) -> Any:
    """Loaded tyre radius at the static design load of ``axle`` (m): r_0 - F_z,static / c_z
    (a linear tyre spring, as the QSS model's vertical tyre force)."""
    tyre = getattr(veh, axle).tyre
    return tyre.unloaded_radius - static_wheel_load(veh, axle) / tyre.vertical_stiffness


def design_points(veh: Any, axle: str, side: int) -> dict[str, Any]:
    """Design-position geometry of a corner: contact point, wheel centre, axis.

    ``veh`` may be numeric or symbolic (see :meth:`Vehicle.replace_numeric`).
    """
    ax = getattr(veh, axle)
    kp = ax.kingpin
    x_axle = 0.0 if axle == "front" else -veh.wheelbase
    r0 = rot_z(-side * ax.static_toe) @ rot_x(-side * ax.static_camber)
    e_y0 = r0[:, 1]
    geo = contact_geometry(ca.vertcat(0, 0, 1), e_y0)  # directions only
    r_s0 = design_loaded_radius(veh, axle)
    p0 = ca.vertcat(x_axle, side * ax.track / 2, 0)
    w0 = p0 + r_s0 * geo["e_zs"]
    tan_nu, tan_sig = ca.tan(kp.caster_angle), ca.tan(kp.kingpin_inclination)
    e_s = normalize(ca.vertcat(-tan_nu, -side * tan_sig, 1))
    y_k = w0[1] + side * (tan_sig * w0[2] - kp.kingpin_offset)
    k0 = ca.vertcat(p0[0] + kp.caster_trail, y_k, 0)  # axis ground point
    w0_moved = w0 + ax.wheel_x_offset * geo["e_x"] + side * ax.spacer_width * e_y0
    return {"p0": p0, "w0": w0, "w0_moved": w0_moved, "k0": k0, "e_s": e_s, "r0": r0,
            "r_s0": r_s0, "x_axle": x_axle}


def corner_pose(veh: Any, axle: str, side: int, z: Any, delta: Any) -> CornerPose:
    """Upright pose for suspension travel ``z`` (m) and steer angle ``delta`` (rad)."""
    ax = getattr(veh, axle)
    d = design_points(veh, axle, side)
    travel = ca.vertcat(ax.longitudinal_path, side * 2 * ax.roll_centre_height / ax.track, 1)
    a_z = (rot_z(-side * ax.bump_steer * z) @ rot_x(-side * ax.camber_gain * z)
           @ rot_y(-ax.caster_gain * z))
    a_s = rodrigues(d["e_s"], delta)
    k = d["k0"] + z * travel
    w = k + a_z @ a_s @ (d["w0_moved"] - d["k0"])
    return CornerPose(wheel_centre=w, orientation=a_z @ a_s @ d["r0"], axis_point=k,
                      axis_direction=a_z @ d["e_s"])


def steer_angle(veh: Any, side: int, rack: Any, axle: str = "front") -> Any:
    """Wheel steer angle (rad, > 0 to the left) of ``axle`` for rack travel ``rack`` (m):
    the mean angle rack / arm plus the Ackermann share ``side k delta_m^2`` with
    k = ackermann T / (2 l) (the inner wheel of a left turn, side +1, turns more); the
    rear rack is ``rear_steering``'s (a rear wheel steered with the front, in phase, has
    the same sign)."""
    st = veh.steering if axle == "front" else veh.rear_steering
    delta_m = rack / st.steering_arm
    k = st.ackermann * getattr(veh, axle).track / (2 * veh.wheelbase)
    return delta_m + side * k * delta_m**2


def geometry_at_design(veh: Any, axle: str, side: int = 1) -> dict[str, float]:
    """Caster trail, scrub radius, kingpin offset and track measured on the design pose.

    Independent check of the parametrisation: the quantities are read off the
    posed points (contact point, wheel centre, axis), not from the inputs.
    """
    pose = corner_pose(veh, axle, side, 0.0, 0.0)
    geo = contact_geometry(pose.wheel_centre, pose.orientation[:, 1])
    p, w = geo["p"], pose.wheel_centre
    k, e = pose.axis_point, pose.axis_direction
    # axis point at the height of the wheel centre
    k_w = k + (w[2] - k[2]) / e[2] * e
    out = {
        "caster_trail": float(k[0] - p[0]),
        "scrub_radius": float(side * (p[1] - k[1])),
        "kingpin_offset": float(side * (w[1] - k_w[1])),
        "half_track": float(side * p[1]),
        "wheel_centre_x": float(w[0]),
    }
    return out
