"""Validation of a hardpoint linkage before any work (:func:`check`), registered with the
vehicle file's validation (:func:`sbtv.model.params.register_check`)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from sbtv.model.kinematics import design_points
from sbtv.model.linkage.common import (
    LINKS,
    MOUNTS,
    element_travel,
    hardpoint,
    link_errors,
    used_points,
)
from sbtv.model.linkage.corner import corner_pose
from sbtv.model.params import register_check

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
        return np.asarray(ca.DM(hardpoint(veh, axle, name, 1))).ravel()

    pairs = [*LINKS[kind], *((f"{m}_chassis", f"{m}_lower") for m in MOUNTS)]
    if kind in ("double_wishbone", "mcpherson"):
        pairs.append(("lower_front", "lower_rear"))
    if kind in ("double_wishbone", "split_lower"):
        pairs.append(("upper_front", "upper_rear"))
    if kind == "mcpherson":
        pairs.append(("strut_top", "lower_outer"))
    for a, b in pairs:
        if np.linalg.norm(pt(a) - pt(b)) < MIN_LINK:
            return (f"{key}.{a}", f"a point at least {MIN_LINK * 1e3:g} mm from {b} "
                    f"({kind}; a missing point reads 0, 0, 0)")
    z, u = ca.SX.sym("z"), ca.SX.sym("u")
    pose, st = corner_pose(veh, axle, 1, z, u)
    d0 = design_points(veh, axle, 1)
    w_ref = st.motion.apply(d0["w0"])
    heading = ca.atan2(pose.orientation[1, 0], pose.orientation[0, 0])
    ratios = [ca.jacobian(element_travel(veh, axle, 1, st, m), z) for m in MOUNTS]
    f = ca.Function("check", [z, u], [link_errors(veh, axle, 1, st.motion, u),
                                      ca.jacobian(w_ref[2], z),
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


def _check_vehicle(veh: Any) -> tuple[str, str] | None:
    """:func:`check` of each hardpoint axle, as a validation (:func:`sbtv.model.params.
    register_check`)."""
    for axle in ("front", "rear"):
        if getattr(veh, axle).kinematics == "hardpoints":
            bad = check(veh, axle)
            if bad is not None:
                return bad
    return None


register_check(_check_vehicle, numeric=True)
