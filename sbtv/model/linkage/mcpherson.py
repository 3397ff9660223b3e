"""The McPherson strut, in closed form: the lower wishbone's ball joint B as the double
wishbone's, a strut whose top mount T is chassis-fixed and whose axis (on the upright) passes
through B and T, and a tie rod; the steering axis is B-T. The travel coordinate z is the
vertical travel of B; the force elements' lower mounts ride on the strut (the upright). (A
strut axis offset from B is not modelled: the axis is the kingpin axis B-T.)"""

from __future__ import annotations

from typing import Any

from sbtv.model.linkage.common import (
    LinkageState,
    hardpoint,
    mounts,
    upright_through,
    wishbone,
)


def state(veh: Any, axle: str, side: int, z: Any, u: Any) -> LinkageState:
    """The linkage at travel ``z`` (m, of the lower ball joint) and rack travel ``u`` (m)."""
    b0 = hardpoint(veh, axle, "lower_outer", side)
    b, _ = wishbone(veh, axle, side, "lower", z)
    top = hardpoint(veh, axle, "strut_top", side)
    motion = upright_through(veh, axle, side, u, b0, b, top, top)
    return LinkageState(motion=motion, mounts=mounts(veh, axle, side, motion,
                                                     {"on": "upright"}))
