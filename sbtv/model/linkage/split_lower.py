"""The double wishbone with split lower links (the X5 E70 front, thesis 8.1): an upper wishbone
and two lower links with their own outer joints (``lower_front``-``lower_front_outer``,
``lower_rear``-``lower_rear_outer``), so the lower ball joint is virtual and moves with steer
and travel, and a tie rod. The upper ball joint C follows its wishbone in closed form (the
travel coordinate z is its vertical travel); the upright's rotation about C closes the two
lower links and the tie rod (:mod:`sbtv.model.linkage.loop_closure`, 3 unknowns). The steering
axis runs through C and the migrating virtual joint; the force elements' lower mounts sit on
the line of the lower rear link (the control arm)."""

from __future__ import annotations

from typing import Any

from sbtv.model.linkage.common import LinkageState
from sbtv.model.linkage.loop_closure import loop_closure


def state(veh: Any, axle: str, side: int, z: Any, u: Any) -> LinkageState:
    """The linkage at travel ``z`` (m, of the upper ball joint) and rack travel ``u`` (m)."""
    return loop_closure(veh, axle, side, z, u, "split_lower")
