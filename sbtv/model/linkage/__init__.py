"""Suspension linkages from hardpoints: the upright's pose as an exact, smooth function of
the suspension travel z and the rack travel u (thesis §2.1.3, fig. 2.3: "input parameters
are the generalised coordinates z_i and u_j ... as output the model provides the position
and orientation of the uprights ... and the movement of the force elements").

Frame F and sides as :mod:`sbtv.model.kinematics`; hardpoints are given for the left corner
and mirrored (y -> -y) for the right one. Every hardpoint coordinate is a numeric vehicle
parameter, so it is a CasADi parameter of the compiled model like any other, and studies and
exact sensitivities reach it.

Linkages (``axle.linkage``), each a set of rigid links between chassis points and points of
the upright:

* ``double_wishbone``: lower and upper wishbones (pivots ``*_front``/``*_rear``, ball joints
  ``*_outer``) and a tie rod. Closed form, as Rill's textbook models (Rill, Road Vehicle
  Dynamics, 2012, sec. 4.3): the lower ball joint B turns about its wishbone's pivot axis,
  and its imposed height gives the angle from a cos(theta) + b sin(theta) = c; the upper
  ball joint C turns about its axis at the fixed distance |C - B|, the same equation; the
  upright then turns about B-C until the tie rod's outer joint keeps the tie-rod length,
  the same equation again. The travel coordinate z is the vertical travel of B.
* ``mcpherson``: lower wishbone and ball joint B as above, a strut whose top mount T is
  chassis-fixed and whose axis (on the upright) passes through B and T, and a tie rod; the
  steering axis is B-T. Closed form; z is the vertical travel of B. (A strut axis offset from
  B is not modelled: the axis is the kingpin axis B-T.)
* ``split_lower``: a double wishbone whose lower wishbone is split into two links with their
  own outer joints (``lower_front``-``lower_front_outer``, ``lower_rear``-
  ``lower_rear_outer``): the lower ball joint is virtual and moves with steer and travel
  (the X5 E70 front, thesis 8.1).
* ``multilink``: five links (lower front/rear, upper front/rear, tie/toe link).

One module per kind (``double_wishbone``, ``mcpherson``: closed form; ``split_lower``,
``multilink``: :mod:`~sbtv.model.linkage.loop_closure`, whose unknowns the model
differentiates by the implicit-function theorem), the shared pieces in ``common``, the
corner (pose, steering axis, force elements) in ``corner``, the validation in ``check``.
Tested: the link lengths hold to 1e-10 over the working range (tests/test_linkage.py).

The rack moves the tie rods' inner joints along y; its sign is chosen so that u > 0 steers
left, as the kingpin model's (tie rods behind the wheel centre move right). The steering
(kingpin) axis of every linkage is the instantaneous screw axis of the upright's motion with
u (its rotation rate w_u and the velocity of a point: the axis passes through
W + w_u x v_W / |w_u|^2), which for a double wishbone is the line B-C and for a split lower
wishbone moves with the virtual joint.

Force elements: the lower mounts of spring, damper (with its bump stop) and anti-roll-bar
drop link sit on the lower wishbone (``double_wishbone``), on the strut (``mcpherson``:
the upright) or on the line of the lower rear link (``split_lower``, ``multilink``), at the
fraction of the link their design position projects to.
"""

from sbtv.model.linkage.check import check
from sbtv.model.linkage.common import (
    FORCE_POINTS,
    LINKAGES,
    LINKS,
    MOUNTS,
    Implicit,
    LinkageState,
    UprightMotion,
    element_travel,
    hardpoint,
    link_errors,
    tie_inner,
    used_points,
    wishbone,
)
from sbtv.model.linkage.corner import corner_pose, force_elements, linkage_state
from sbtv.model.linkage.loop_closure import NEWTON_STEPS, link_residual

__all__ = ["FORCE_POINTS", "LINKAGES", "LINKS", "MOUNTS", "NEWTON_STEPS", "Implicit",
           "LinkageState", "UprightMotion", "check", "corner_pose", "element_travel",
           "force_elements", "hardpoint", "link_errors", "link_residual", "linkage_state",
           "tie_inner", "used_points", "wishbone"]
