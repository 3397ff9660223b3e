"""The five-link axle (the X5 E70 rear's Integral IV read as links): lower front and rear,
upper front and rear links and a tie (toe) link, each a rigid rod between a chassis point and
the upright. No closed form: the upright's rotation and the reference wheel centre's x, y
travel (5 unknowns) close the five links (:mod:`sbtv.model.linkage.loop_closure`); the travel
coordinate z is the wheel centre's vertical travel. The force elements' lower mounts sit on
the line of the lower rear (spring) link."""

from __future__ import annotations

from typing import Any

from sbtv.model.linkage.common import LinkageState
from sbtv.model.linkage.loop_closure import loop_closure


def state(veh: Any, axle: str, side: int, z: Any, u: Any) -> LinkageState:
    """The linkage at travel ``z`` (m, of the wheel centre) and rack travel ``u`` (m)."""
    return loop_closure(veh, axle, side, z, u, "multilink")
