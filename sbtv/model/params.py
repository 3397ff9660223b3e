"""Typed, hierarchical vehicle parameter set.

A vehicle is a tree of frozen dataclasses (:class:`Vehicle` at the root). Every
numeric leaf is declared with :func:`param`, which records its SI unit, the
physically admissible range and a one-line description; the validation, the
``sbtv vehicle show`` listing and the flattening into an NLP parameter vector all
read that one declaration.

Vehicle files are TOML. A leaf may be written plainly (``caster_trail = 0.030``)
or with its source (``caster_trail = { value = 0.030, source = "..." }``); the
bundled default vehicle uses the second form for every value.

Conventions: SI units (m, kg, N, rad, s), ISO 8855 axes (x forward, y left,
z up). Angles are stored in radians; a TOML file may give an angle in degrees by
writing ``{ value = 7.0, unit = "deg" }``.

Ranges: every admissible range is physical (a mass is positive, a share is in [0, 1]) and,
where a quantity has no physical upper end, it is the envelope of road vehicles from a
microcar to a light truck (an engineering judgement: e.g. total mass <= 10 t, CoG height
<= 2.5 m, track <= 3 m, wheelbase <= 6 m, motor torque <= 5 kN m). They catch unit mistakes
and absurd values before any work, each naming its key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

from sbtv.conventions import DEFAULT_VEHICLE
from sbtv.errors import ConfigError
from sbtv.model.distributions import Distribution, distribution

_INF = math.inf


Fallback = tuple[Any, str]
"""What a key missing from a vehicle file takes: ``(value, source)``, where ``value`` is a
constant or a callable ``get(path) -> value`` of the file's other values (e.g. the second
axle's motors repeat the first's); the source text is recorded like a file's."""


def param(
    unit: str,
    doc: str,
    lo: float = -_INF,
    hi: float = _INF,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    fallback: Fallback | None = None,
) -> Any:
    """Declare a numeric vehicle parameter.

    Parameters
    ----------
    unit : str
        SI unit of the stored value ("m", "kg", "N/m", "rad", "-", ...).
    doc : str
        One-line description.
    lo, hi : float
        Admissible range; ``lo_open``/``hi_open`` make the bound strict.
    fallback : (value, source), optional
        Only for keys added after vehicle files were in use (the actuator architecture,
        #17): what a file without the key gets, with its source (:data:`Fallback`).
    """
    return field(
        metadata={"unit": unit, "doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open,
                  "hi_open": hi_open, "fallback": fallback}
    )


def group(cls: type) -> Any:
    """Declare a nested parameter group of dataclass type ``cls``."""
    return field(metadata={"group": cls})


def choice(doc: str, options: tuple[str, ...], fallback: Fallback | None = None) -> Any:
    """Declare a structural (non-numeric) parameter taking one of ``options`` (``fallback``:
    see :func:`param`)."""
    return field(metadata={"unit": "", "doc": doc, "options": options, "fallback": fallback})


# --------------------------------------------------------------------------- groups
@dataclass(frozen=True)
class Chassis:
    """Whole-vehicle mass properties and the sprung body's inertia."""

    total_mass: float = param("kg", "mass of the complete vehicle (all 9 bodies)", 0.0,
                              lo_open=True, hi=10000.0)
    cog_x: float = param("m", "CoG of the complete vehicle behind the front axle", 0.0, hi=6.0)
    cog_height: float = param("m", "CoG height of the complete vehicle above ground", 0.0,
                              lo_open=True, hi=2.5)
    ixx: float = param("kg m^2", "roll inertia of the sprung body about its CoG", 0.0,
                       lo_open=True, hi=20000.0)
    iyy: float = param("kg m^2", "pitch inertia of the sprung body about its CoG", 0.0,
                       lo_open=True, hi=100000.0)
    izz: float = param("kg m^2", "yaw inertia of the sprung body about its CoG", 0.0,
                       lo_open=True, hi=100000.0)
    ixz: float = param("kg m^2", "roll-yaw product of inertia of the sprung body")


@dataclass(frozen=True)
class KingpinAxis:
    """Steering (kingpin) axis at design position, ISO signs (see tmeasy notes §3)."""

    caster_angle: float = param("rad", "caster angle; > 0 when the axis top is rearward",
                                -0.5, 0.5)
    kingpin_inclination: float = param(
        "rad", "kingpin inclination; > 0 when the axis top is inboard", -0.5, 0.5)
    caster_trail: float = param(
        "m", "caster trail at ground; > 0 when the axis ground point is ahead of the contact "
        "point", -0.2, 0.2)
    kingpin_offset: float = param(
        "m", "lateral kingpin offset at wheel-centre height (lever of drive forces); > 0 "
        "when the axis is inboard of the wheel centre", -0.2, 0.2)


_PAC2002 = ("not in the file: a public Magic Formula PAC2002 parameter set of a 235/60 R16 "
            "tyre (an SUV size; tyre_0001.m, MF-Tyre format): ")


@dataclass(frozen=True)
class Tyre:
    """Steady-state TMeasy parameter set (Rill), given at F_zN and 2 F_zN."""

    unloaded_radius: float = param("m", "unloaded tyre radius r_0", 0.1, 1.0)
    vertical_stiffness: float = param("N/m", "radial stiffness c_z", 0.0, lo_open=True,
                                      hi=1e8)
    rolling_resistance: float = param("-", "rolling resistance coefficient f_r", 0.0, 0.1)
    tread_width: float = param("m", "contact-patch width B (bore radius R_B = (L + B)/6)",
                               0.0, 1.0, lo_open=True)
    bore_torque: float = param("-", "bore slip and torque: 1 on, 0 off (TMeasy, Rill)", 0.0,
                               1.0)
    camber_force: float = param("-", "camber side force: 1 on, 0 off (TMeasy, Rill)", 0.0,
                                1.0)
    combined_trail: float = param(
        "-", "pneumatic trail reduced by the lateral share sin(phi) of combined slip: 1 on, "
        "0 off (TUM ADTM)", 0.0, 1.0)
    camber_spin_reduction: float = param(
        "-", "camber reduction factor eps_gamma of the bore slip: the wheel's camber spin "
        "Omega sin(gamma) enters it as (1 - eps_gamma) Omega sin(gamma) (Pacejka's turn "
        "slip); 0 counts it whole", 0.0, 1.0,
        fallback=(0.7, _PAC2002 + "PECP1 = 0.7, camber stiffness reduction factor"))
    relaxation: float = param(
        "-", "first-order tyre dynamics in the stability analysis: 1 on (the slips lag by "
        "the relaxation length dF0 / c, TMeasy), 0 off (forces follow slip at once)", 0.0,
        1.0, fallback=(1.0, "not in the file: on, TMeasy's first-order tyre dynamics "
                       "(Rill, Road Vehicle Dynamics, 2012, sec. 3.10)"))
    carcass_ratio_x: float = param(
        "-", "longitudinal carcass stiffness c_x over the vertical stiffness c_z (the "
        "relaxation length is dF_x0 / c_x)", 0.0, 100.0, lo_open=True,
        fallback=(0.9, "not in the file: Chrono ChTMeasyTire::GuessPassCar70Par, c_x = "
                  "0.9 c_z"))
    carcass_ratio_y: float = param(
        "-", "lateral carcass stiffness c_y over the vertical stiffness c_z (the relaxation "
        "length is dF_y0 / c_y)", 0.0, 100.0, lo_open=True,
        fallback=(0.8, "not in the file: Chrono ChTMeasyTire::GuessPassCar70Par, c_y = "
                  "0.8 c_z"))
    fx_moment_arm: float = param(
        "-", "lateral arm of F_x about the contact point per unit side force, s / R_0 per "
        "F_y / F_zN: M_z gains -s F_x, s = R_0 q_sz2 F_y / F_zN (the Magic Formula's s F_x "
        "term; the side force displaces the patch, so driving raises the aligning moment "
        "and braking lowers it); 0 off", 0.0, 1.0,
        fallback=(0.0044, _PAC2002 + "SSZ2 = 0.0044, variation of s/R0 with Fy/Fznom"))
    fz_nom: float = param("N", "nominal load F_zN at which the *_n values hold", 0.0,
                          lo_open=True, hi=100000.0)
    dfx0_n: float = param("N", "longitudinal initial slope dF_x0 at F_zN", 0.0, lo_open=True,
                          hi=10000000.0)
    dfx0_2n: float = param("N", "longitudinal initial slope dF_x0 at 2 F_zN", 0.0,
                           lo_open=True, hi=10000000.0)
    sxm_n: float = param("-", "longitudinal slip at peak s_xM at F_zN", 0.0, 1.0, lo_open=True)
    sxm_2n: float = param("-", "longitudinal slip at peak s_xM at 2 F_zN", 0.0, 1.0,
                          lo_open=True)
    fxm_n: float = param("N", "longitudinal peak force F_xM at F_zN", 0.0, lo_open=True,
                         hi=100000.0)
    fxm_2n: float = param("N", "longitudinal peak force F_xM at 2 F_zN", 0.0, lo_open=True,
                          hi=100000.0)
    sxs_n: float = param("-", "longitudinal slip where sliding starts s_xS at F_zN", 0.0,
                         lo_open=True)
    sxs_2n: float = param("-", "longitudinal slip where sliding starts s_xS at 2 F_zN", 0.0,
                          lo_open=True)
    fxs_n: float = param("N", "longitudinal sliding force F_xS at F_zN", 0.0, lo_open=True,
                         hi=100000.0)
    fxs_2n: float = param("N", "longitudinal sliding force F_xS at 2 F_zN", 0.0, lo_open=True,
                          hi=100000.0)
    dfy0_n: float = param("N", "lateral initial slope dF_y0 at F_zN", 0.0, lo_open=True,
                          hi=10000000.0)
    dfy0_2n: float = param("N", "lateral initial slope dF_y0 at 2 F_zN", 0.0, lo_open=True,
                           hi=10000000.0)
    sym_n: float = param("-", "lateral slip at peak s_yM at F_zN", 0.0, 1.0, lo_open=True)
    sym_2n: float = param("-", "lateral slip at peak s_yM at 2 F_zN", 0.0, 1.0, lo_open=True)
    fym_n: float = param("N", "lateral peak force F_yM at F_zN", 0.0, lo_open=True, hi=100000.0)
    fym_2n: float = param("N", "lateral peak force F_yM at 2 F_zN", 0.0, lo_open=True, hi=100000.0)
    sys_n: float = param("-", "lateral slip where sliding starts s_yS at F_zN", 0.0,
                         lo_open=True)
    sys_2n: float = param("-", "lateral slip where sliding starts s_yS at 2 F_zN", 0.0,
                          lo_open=True)
    fys_n: float = param("N", "lateral sliding force F_yS at F_zN", 0.0, lo_open=True, hi=100000.0)
    fys_2n: float = param("N", "lateral sliding force F_yS at 2 F_zN", 0.0, lo_open=True,
                          hi=100000.0)
    trail_n: float = param("-", "normalised pneumatic trail (n/L)_0 at F_zN", 0.0, 1.0)
    trail_2n: float = param("-", "normalised pneumatic trail (n/L)_0 at 2 F_zN", 0.0, 1.0)
    sy0_n: float = param("-", "lateral slip where the trail changes sign s_y0 at F_zN", 0.0,
                         lo_open=True)
    sy0_2n: float = param("-", "lateral slip where the trail changes sign s_y0 at 2 F_zN", 0.0,
                          lo_open=True)
    sye_n: float = param("-", "lateral slip where the trail vanishes s_yE at F_zN", 0.0,
                         lo_open=True)
    sye_2n: float = param("-", "lateral slip where the trail vanishes s_yE at 2 F_zN", 0.0,
                          lo_open=True)
    friction_ref: float = param("-", "road friction mu_0 at which the set was measured", 0.0,
                                lo_open=True)


_UNUSED = "not in the file: unused with kinematics = 'kingpin'"
POINT_NAMES = ("lower_front", "lower_rear", "lower_outer", "lower_front_outer",
               "lower_rear_outer", "upper_front", "upper_rear", "upper_outer",
               "upper_front_outer", "upper_rear_outer", "strut_top", "tie_inner",
               "tie_outer", "spring_chassis", "spring_lower", "damper_chassis",
               "damper_lower", "arb_chassis", "arb_lower")
"""The hardpoints of a suspension linkage (:mod:`sbtv.model.linkage` says which each kind
reads): wishbone pivots ``*_front``/``*_rear`` (chassis) and ball joints ``*_outer``
(upright); split or multi-link links ``*_front``-``*_front_outer``, ``*_rear``-
``*_rear_outer``; the McPherson strut's top mount; the tie rod's inner (rack) and outer
(steering arm) joints; each force element's chassis point and lower mount."""


@dataclass(frozen=True)
class Point:
    """One hardpoint of the left corner in frame F (x forward, y left, z up; origin on the
    ground below the middle of the front axle), at design position."""

    x: float = param("m", "x coordinate (forward)", -10.0, 10.0, fallback=(0.0, _UNUSED))
    y: float = param("m", "y coordinate (left; the right corner mirrors it)", -10.0, 10.0,
                     fallback=(0.0, _UNUSED))
    z: float = param("m", "z coordinate (up, above the ground)", -10.0, 10.0,
                     fallback=(0.0, _UNUSED))


Hardpoints = dataclasses.make_dataclass(
    "Hardpoints", [(n, Point, group(Point)) for n in POINT_NAMES], frozen=True)
Hardpoints.__doc__ = ("The left corner's suspension hardpoints (:data:`POINT_NAMES`), used "
                      "with ``kinematics = \"hardpoints\"``.")
Hardpoints.__module__ = __name__
KINEMATICS = ("kingpin", "hardpoints")
"""How an axle's kinematics are given: a fixed kingpin axis with linear gains
(:mod:`sbtv.model.kinematics`) or a linkage from hardpoints (:mod:`sbtv.model.linkage`)."""
LINKAGE_KINDS = ("double_wishbone", "split_lower", "mcpherson", "multilink")
"""Linkage kinds (:data:`sbtv.model.linkage.LINKAGES`)."""


@dataclass(frozen=True)
class Axle:
    """One axle: suspension geometry, force elements, unsprung bodies and tyre."""

    track: float = param("m", "track width at ground, design position, without spacer", 0.0,
                         lo_open=True, hi=3.0)
    half_shaft_length: float = param(
        "m", "half-shaft length from the inboard joint (at the motor, chassis-fixed, at the "
        "design wheel-centre height) to the outboard joint at the design wheel centre "
        "without spacer and wheel offset (a spacer lengthens the shaft; driven wheels)",
        0.05, 2.0)
    wheel_x_offset: float = param(
        "m", "wheel moved forward against the upright (reduces caster trail)", -0.2, 0.2)
    spacer_width: float = param(
        "m", "spacer between hub and wheel (adds to half-track, kingpin offset, scrub radius)",
        0.0, 0.2)
    kingpin: KingpinAxis = group(KingpinAxis)
    kinematics: str = choice(
        "suspension kinematics: kingpin (a fixed kingpin axis with linear camber, toe and "
        "caster gains) or hardpoints (the linkage of [<axle>.hardpoints])", KINEMATICS,
        fallback=("kingpin", "not in the file: the kingpin-axis model"))
    linkage: str = choice(
        "linkage kind with kinematics = hardpoints: double_wishbone, split_lower (two lower "
        "links, virtual ball joint), mcpherson, multilink (five links)", LINKAGE_KINDS,
        fallback=("double_wishbone", _UNUSED))
    hardpoints: Any = group(Hardpoints)
    static_camber: float = param("rad", "camber at design; > 0 top outward", -0.2, 0.2)
    static_toe: float = param("rad", "toe at design; > 0 toe-in", -0.1, 0.1)
    camber_gain: float = param("rad/m", "camber change per wheel travel (bump > 0)", -10, 10)
    bump_steer: float = param("rad/m", "toe-in change per wheel travel (bump > 0)", -10, 10)
    caster_gain: float = param(
        "rad/m", "caster change per wheel travel (bump > 0): the upright and its kingpin axis "
        "pitch, top rearward for > 0, about the axis ground point", -10, 10)
    longitudinal_path: float = param(
        "m/m", "longitudinal travel of the upright's axis ground point per vertical travel "
        "(> 0: forward in bump); with the caster gain's pitch of the upright about that "
        "point it is the slope tan(theta) of the side-view line from the contact patch to "
        "the instantaneous centre, which sets anti-dive / anti-lift for outboard brakes",
        -1, 1)
    roll_centre_height: float = param(
        "m", "kinematic roll-centre height (sets the lateral path of the wheel)", -0.5, 0.5)
    spring_rate: float = param("N/m", "suspension wheel rate per corner", 0.0, lo_open=True,
                               hi=1000000.0)
    bump_stop_gap: float = param("m", "wheel travel from design to bump-stop contact", 0.0,
                                 lo_open=True)
    bump_stop_rate: float = param("N/m", "bump-stop wheel rate once in contact", 0.0,
                                  hi=100000000.0)
    anti_roll_bar_rate: float = param(
        "N/m", "anti-roll bar rate: force per corner per metre of left-right travel "
        "difference", 0.0, hi=1000000.0)
    damper_rate: float = param("N s/m", "damper wheel rate (no force in a QSS state)", 0.0,
                               hi=1000000.0)
    upright_mass: float = param("kg", "upright (with hub and brake) mass", 0.0, lo_open=True,
                                hi=200.0)
    upright_inertia: float = param("kg m^2", "upright inertia about each axis", 0.0,
                                   lo_open=True, hi=50.0)
    wheel_mass: float = param("kg", "wheel and tyre mass", 0.0, lo_open=True, hi=200.0)
    wheel_spin_inertia: float = param("kg m^2", "wheel inertia about its spin axis", 0.0,
                                      lo_open=True, hi=50.0)
    wheel_tilt_inertia: float = param("kg m^2", "wheel inertia about a diameter", 0.0,
                                      lo_open=True, hi=50.0)
    tyre: Tyre = group(Tyre)


@dataclass(frozen=True)
class Powertrain:
    """Inboard electric motors driving one axle through a single-speed gear."""

    driven_axle: str = choice("axle driven by the two motors", ("front", "rear"))
    motor_torque_max: float = param("N m", "peak motor torque, each motor", 0.0, lo_open=True,
                                    hi=5000.0)
    motor_power_max: float = param("W", "peak motor power, each motor", 0.0, lo_open=True,
                                   hi=1000000.0)
    regen_torque_max: float = param("N m", "peak regenerative torque, each motor", 0.0, hi=5000.0)
    regen_power_max: float = param("W", "peak regenerative power, each motor", 0.0, hi=1000000.0)
    gear_ratio: float = param("-", "motor speed / wheel speed", 0.0, lo_open=True, hi=50.0)
    gear_efficiency: float = param("-", "gear efficiency (torque at wheel = eta i T_motor)",
                                   0.0, 1.0, lo_open=True)
    rotor_inertia: float = param("kg m^2", "motor rotor inertia (at motor)", 0.0, hi=5.0)
    half_shaft_couple: float = param(
        "-", "the bent half shaft's secondary couple on the upright: 1 on (the drive torque "
        "reacted along the shaft), 0 off (reacted about the wheel's spin axis)", 0.0, 1.0)


_SAME_MOTOR = "not in the file: the same motor as [powertrain] (thesis ch. 9: the extra " \
    "motors of a four-motor drive taken as the front ones; engineering estimate)"


def _same_motor(name: str) -> Fallback:
    return (lambda get: get(f"powertrain.{name}"), _SAME_MOTOR)


@dataclass(frozen=True)
class SecondMotors:
    """The motors of the axle the ``[powertrain]`` does not drive, one per wheel, used only
    by an architecture that drives that axle too (``architecture.front_drive`` /
    ``rear_drive``, :mod:`sbtv.model.architecture`); they share the powertrain's half-shaft
    model."""

    motor_torque_max: float = param("N m", "peak motor torque, each motor", 0.0, lo_open=True,
                                    hi=5000.0, fallback=_same_motor("motor_torque_max"))
    motor_power_max: float = param("W", "peak motor power, each motor", 0.0, lo_open=True,
                                   hi=1000000.0, fallback=_same_motor("motor_power_max"))
    regen_torque_max: float = param("N m", "peak regenerative torque, each motor", 0.0,
                                    hi=5000.0, fallback=_same_motor("regen_torque_max"))
    regen_power_max: float = param("W", "peak regenerative power, each motor", 0.0,
                                   hi=1000000.0, fallback=_same_motor("regen_power_max"))
    gear_ratio: float = param("-", "motor speed / wheel speed", 0.0, lo_open=True, hi=50.0,
                              fallback=_same_motor("gear_ratio"))
    gear_efficiency: float = param("-", "gear efficiency (torque at wheel = eta i T_motor)",
                                   0.0, 1.0, lo_open=True,
                                   fallback=_same_motor("gear_efficiency"))
    rotor_inertia: float = param("kg m^2", "motor rotor inertia (at motor)", 0.0, hi=5.0,
                                 fallback=_same_motor("rotor_inertia"))


_BRAKE_LIMIT = ("not in the file: {} N m per wheel, an engineering estimate of a large SUV's "
                "disc brake (it locks a wheel carrying ~{} kN on a mu 1 road, radius 0.38 m, "
                "with a margin); bounds only brake-by-wire's torques")


@dataclass(frozen=True)
class Brakes:
    """Friction brakes on the uprights."""

    front_share: float = param("-", "front share of the friction-brake torque", 0.0, 1.0)
    torque_max_front: float = param(
        "N m", "largest brake torque of one front wheel (brake-by-wire)", 0.0, lo_open=True,
        hi=50000.0, fallback=(5000.0, _BRAKE_LIMIT.format(5000, 13)))
    torque_max_rear: float = param(
        "N m", "largest brake torque of one rear wheel (brake-by-wire)", 0.0, lo_open=True,
        hi=50000.0, fallback=(3500.0, _BRAKE_LIMIT.format(3500, 9)))


@dataclass(frozen=True)
class Steering:
    """A steering rack and its kinematics (``steering``: the front axle's)."""

    rack_travel_max: float = param("m", "rack travel either side of centre", 0.0, lo_open=True,
                                   hi=0.3)
    steering_arm: float = param("m", "rack travel per radian of mean wheel steer", 0.0,
                                lo_open=True)
    ackermann: float = param("-", "fraction of ideal Ackermann (0 = parallel steer)", -1.0,
                             1.5)
    rack_mass: float = param("kg", "rack mass with reduced actuator/gear masses (no effect in "
                             "QSS)", 0.0, hi=100.0)
    rack_friction_max: float = param("N", "static rack friction the rack can hold in QSS", 0.0,
                                     hi=100000.0)
    actuator_force_max: float = param("N", "rack actuator force available (SbW and combined "
                                      "modes)", 0.0, hi=100000.0)


_REAR = "not in the file: estimate for a rear-wheel steering actuator: "


@dataclass(frozen=True)
class RearSteering:
    """The rear axle's rack, used only by an architecture that steers the rear axle
    (``architecture.rear_steering``); the rear kingpin geometry is ``rear.kingpin``."""

    rack_travel_max: float = param(
        "m", "rack travel either side of centre", 0.0, lo_open=True, hi=0.3,
        fallback=(0.0105, _REAR + "+-5 deg of rear steer (production systems: 2.8-10 deg, "
                  "BMW Integral Active Steering 3 deg) at the 0.12 m/rad arm"))
    steering_arm: float = param(
        "m", "rack travel per radian of mean wheel steer", 0.0, lo_open=True,
        fallback=(0.12, _REAR + "the front's arm"))
    ackermann: float = param(
        "-", "fraction of ideal Ackermann (0 = parallel steer)", -1.0, 1.5,
        fallback=(0.0, _REAR + "parallel (small angles)"))
    rack_mass: float = param(
        "kg", "rack mass with reduced actuator/gear masses", 0.0, hi=100.0,
        fallback=(2.0, _REAR + "a central rear actuator's rack"))
    rack_friction_max: float = param(
        "N", "static rack friction the rack can hold in QSS", 0.0, hi=100000.0,
        fallback=(300.0, _REAR + "the front rack's friction"))
    actuator_force_max: float = param(
        "N", "rack actuator force available (rear SbW and combined)", 0.0, hi=100000.0,
        fallback=(6000.0, _REAR + "half the front actuator (the rear's steering moments are "
                  "smaller: little caster)"))


ARCH_STEERING = ("fixed", "sbw", "sbtv", "combined")
ARCH_DRIVE = ("none", "equal", "individual")
ARCH_BRAKES = ("balance", "by_wire")
_THESIS_ARCH = "not in the file: the thesis' converted X5 (thesis 1.5, 8.4)"


@dataclass(frozen=True)
class ArchitectureSpec:
    """The vehicle's actuator architecture (:mod:`sbtv.model.architecture`): what each axle's
    steering and drive can do and how the brakes are split. A study case may override it
    (``[cases] architectures``); the modes sbw/sbtv/combined are named architectures."""

    front_steering: str = choice(
        "front axle steering: fixed (no rack), sbw (rack by actuator), sbtv (rack held only by "
        "friction and the torque difference), combined (both)", ARCH_STEERING,
        fallback=("combined", _THESIS_ARCH + ": rack actuator and torque vectoring"))
    rear_steering: str = choice("rear axle steering (as front_steering)", ARCH_STEERING,
                                fallback=("fixed", _THESIS_ARCH))
    front_drive: str = choice(
        "front motors: none, equal (open differential) or individual torques", ARCH_DRIVE,
        fallback=(lambda get: "individual" if get("powertrain.driven_axle") == "front"
                  else "none", _THESIS_ARCH + ": the powertrain's axle, individual"))
    rear_drive: str = choice(
        "rear motors (as front_drive)", ARCH_DRIVE,
        fallback=(lambda get: "individual" if get("powertrain.driven_axle") == "rear"
                  else "none", _THESIS_ARCH + ": the powertrain's axle, individual"))
    brakes: str = choice("friction brakes: balance (one torque, fixed front share) or by_wire "
                         "(one torque per wheel)", ARCH_BRAKES,
                         fallback=("balance", _THESIS_ARCH))


@dataclass(frozen=True)
class Aero:
    """Aerodynamic drag and lift."""

    drag_coefficient: float = param("-", "drag coefficient c_d", 0.0, hi=2.0)
    frontal_area: float = param("m^2", "frontal area", 0.0, hi=10.0)
    lift_coefficient_front: float = param("-", "lift coefficient at the front axle (> 0 up)")
    lift_coefficient_rear: float = param("-", "lift coefficient at the rear axle (> 0 up)")
    centre_of_pressure_height: float = param("m", "height of the drag force above ground", 0.0,
                                             hi=3.0)
    air_density: float = param("kg/m^3", "air density", 0.0, lo_open=True, hi=2.0)


@dataclass(frozen=True)
class Vehicle:
    """A complete vehicle parameter set."""

    name: str = choice("vehicle name", ())
    wheelbase: float = param("m", "wheelbase", 0.0, lo_open=True, hi=6.0)
    gravity: float = param("m/s^2", "gravitational acceleration", 0.0, lo_open=True)
    chassis: Chassis = group(Chassis)
    front: Axle = group(Axle)
    rear: Axle = group(Axle)
    powertrain: Powertrain = group(Powertrain)
    second_motors: SecondMotors = group(SecondMotors)
    brakes: Brakes = group(Brakes)
    steering: Steering = group(Steering)
    rear_steering: RearSteering = group(RearSteering)
    architecture: ArchitectureSpec = group(ArchitectureSpec)
    aero: Aero = group(Aero)
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)
    uncertainties: Mapping[str, Distribution] = field(default_factory=dict, compare=False,
                                                      repr=False)
    """The laws the file declares for its estimated values (``uncertainty = {...}``,
    :mod:`sbtv.model.distributions`); an override of a value drops its law."""

    # ------------------------------------------------------------------ access
    def get(self, path: str) -> Any:
        """Value at a dotted path such as ``"front.kingpin.caster_trail"``."""
        obj: Any = self
        for part in path.split("."):
            obj = getattr(obj, part)
        return obj

    def numeric_paths(self) -> list[str]:
        """Dotted paths of every numeric leaf, in declaration order."""
        return [p for p, _ in _iter_leaves(type(self)) if _is_numeric(p)]

    def with_overrides(self, overrides: Mapping[str, Any], source: str = "<override>"
                       ) -> Vehicle:
        """Return a copy with dotted-path overrides applied, validated like a file.

        Numeric overrides take a fast path (a study validates every grid point: 10^4
        points took 6.3 s through the file round trip): each value is unwrapped and
        range-checked as the file's would be, the leaves replaced, and the cross-field
        checks run on the result, which is the file path's validation without rebuilding
        the other ~190 leaves. Anything else (a choice, an unknown key) goes through the
        file round trip."""
        fast = self._numeric_overrides(overrides, source)
        if fast is not None:
            srcs = dict(self.sources)
            srcs.update({k: f"override ({source})" for k in overrides})
            laws = {k: v for k, v in self.uncertainties.items() if k not in overrides}
            veh = _replace_paths(self, fast, {"sources": srcs, "uncertainties": laws})
            _check_consistency(veh, source, architecture=False)
            return veh
        data = to_dict(self)
        srcs = dict(self.sources)
        for key, value in overrides.items():
            _set_path(data, key, value, source)
            srcs[key] = f"override ({source})"
        veh = from_dict(data, source)
        return dataclasses.replace(veh, sources=srcs, uncertainties={
            k: v for k, v in self.uncertainties.items() if k not in overrides})

    def check_overrides(self, overrides: Mapping[str, Any], source: str = "<override>"
                        ) -> None:
        """Raise the ConfigError :meth:`with_overrides` would raise, without keeping the
        vehicle (a study validates every grid point this way: the sources and laws of
        each point's copy are not built)."""
        fast = self._numeric_overrides(overrides, source)
        if fast is None:
            self.with_overrides(overrides, source)
        else:
            _check_consistency(_replace_paths(self, fast), source, architecture=False)

    def _numeric_overrides(self, overrides: Mapping[str, Any], source: str
                           ) -> dict[str, Any] | None:
        """The overrides' values unwrapped and range-checked, when every one is a numeric
        leaf (the fast path); None when one is not (the file round trip decides)."""
        fast: dict[str, Any] = {}
        for key, value in overrides.items():
            try:
                if not _is_numeric(key):
                    return None
            except KeyError:  # not a leaf: the round trip names the key and its neighbours
                return None
            v, _ = _unwrap(value, key, source)
            fast[key] = _check_value(key, v, source)
        return fast

    def replace_numeric(self, values: Mapping[str, Any]) -> Vehicle:
        """Copy with numeric leaves replaced, *without* validation.

        Used to build the symbolic twin of a vehicle (leaves become CasADi symbols).
        """
        return _replace_paths(self, values)

    # ------------------------------------------------------------------ derived
    @property
    def body_mass(self) -> Any:
        """Sprung (chassis body) mass: total mass minus four uprights and wheels (kg)."""
        m_u_f = self.front.upright_mass + self.front.wheel_mass
        m_u_r = self.rear.upright_mass + self.rear.wheel_mass
        return self.chassis.total_mass - 2 * (m_u_f + m_u_r)


def static_wheel_load(veh: Vehicle, axle: str) -> Any:
    """Static vertical load of one wheel of ``axle`` (N), from the CoG position."""
    share = 1 - veh.chassis.cog_x / veh.wheelbase if axle == "front" else (
        veh.chassis.cog_x / veh.wheelbase)
    return veh.chassis.total_mass * veh.gravity * share / 2


# --------------------------------------------------------------------------- tree helpers
def _iter_leaves(cls: type, prefix: str = "") -> Iterator[tuple[str, dataclasses.Field]]:
    for f in fields(cls):
        if f.name in ("sources", "uncertainties"):
            continue
        path = f"{prefix}{f.name}"
        if "group" in f.metadata:
            yield from _iter_leaves(f.metadata["group"], path + ".")
        else:
            yield path, f


_LEAVES: dict[str, dataclasses.Field] = {}


def leaf_spec(path: str) -> dataclasses.Field:
    """The field declaration (unit, doc, range) of a dotted leaf path."""
    if not _LEAVES:
        _LEAVES.update(dict(_iter_leaves(Vehicle)))
    try:
        return _LEAVES[path]
    except KeyError:
        raise KeyError(path) from None


def _replace_paths(obj: Any, values: Mapping[str, Any],
                   also: Mapping[str, Any] | None = None) -> Any:
    """``obj`` with the leaves at dotted paths replaced (and its own fields ``also``),
    rebuilding only the groups on the way to them (the others are shared: the dataclasses
    are frozen)."""
    here: dict[str, Any] = dict(also or {})
    below: dict[str, dict[str, Any]] = {}
    for path, v in values.items():
        head, _, rest = path.partition(".")
        if rest:
            below.setdefault(head, {})[rest] = v
        else:
            here[head] = v
    for head, sub in below.items():
        here[head] = _replace_paths(getattr(obj, head), sub)
    return _copy_with(obj, here)


def _copy_with(obj: Any, changes: Mapping[str, Any]) -> Any:
    """``dataclasses.replace(obj, **changes)`` for the parameter groups, which are frozen,
    have no ``__post_init__``, no init-less fields and no cached state: a copy of the
    instance's fields with ``changes`` set (``replace`` runs ``__init__`` through its
    keywords: 35 % of a study's expansion). A name that is not a field is refused, as
    ``replace`` would."""
    names = obj.__dataclass_fields__
    for k in changes:
        if k not in names:
            raise TypeError(f"{type(obj).__name__} has no field {k!r}")
    new = object.__new__(type(obj))
    state = new.__dict__
    state.update(obj.__dict__)
    state.update(changes)
    return new


def all_leaf_paths() -> list[str]:
    """Dotted paths of every leaf (numeric and structural) of :class:`Vehicle`."""
    return [p for p, _ in _iter_leaves(Vehicle)]


def _is_numeric(path: str) -> bool:
    return "options" not in leaf_spec(path).metadata


def to_dict(veh: Vehicle) -> dict[str, Any]:
    """Nested plain dict of a vehicle (values only, SI units)."""

    def conv(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            return {f.name: conv(getattr(obj, f.name)) for f in fields(obj)
                    if f.name not in ("sources", "uncertainties")}
        return obj

    return conv(veh)


def vehicle_digest(veh: Vehicle) -> str:
    """A hash of a vehicle's values (every leaf, SI, sources left out): two vehicles with
    the same digest compute the same results, whatever file or name they came from; an
    edited file or updated bundled data gives another digest. A ``kingpin`` axle's hardpoints
    and linkage are left out (they do not enter its model), so adding hardpoints to a file
    keeps its results."""
    import hashlib
    import json

    data = to_dict(veh)
    for axle in ("front", "rear"):  # a kingpin axle's hardpoints compute nothing
        if data[axle]["kinematics"] == "kingpin":
            del data[axle]["hardpoints"], data[axle]["linkage"], data[axle]["kinematics"]
    text = json.dumps(data, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _set_path(data: dict[str, Any], key: str, value: Any, source: str) -> None:
    parts = key.split(".")
    try:
        leaf_spec(key)
    except KeyError:
        raise ConfigError(source, key, f"one of the vehicle parameters ({_near(key)})"
                          ) from None
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def _near(key: str) -> str:
    import difflib

    close = difflib.get_close_matches(key, all_leaf_paths(), n=3, cutoff=0.5)
    return "did you mean " + ", ".join(close) if close else "see `sbtv vehicle show`"


# --------------------------------------------------------------------------- loading
_ANGLE_UNITS = {"rad": 1.0, "deg": math.pi / 180.0}
_LENGTH_UNITS = {"m": 1.0, "mm": 1e-3}


def _unit_table(path: str) -> dict[str, float]:
    """The units a leaf's value may be given in, with their factors to its SI unit."""
    spec_unit = leaf_spec(path).metadata["unit"]
    return _ANGLE_UNITS if spec_unit.startswith("rad") else (
        _LENGTH_UNITS if spec_unit == "m" else {spec_unit: 1.0})


def _unwrap(raw: Any, path: str, source: str) -> tuple[Any, str | None]:
    """Split a TOML leaf into (value in SI, source text)."""
    if isinstance(raw, dict):
        unknown = set(raw) - {"value", "source", "unit", "uncertainty"}
        if unknown or "value" not in raw:
            raise ConfigError(source, path, "a number or a table {value, source, unit, "
                              "uncertainty}", raw)
        value = raw["value"]
        unit = raw.get("unit")
        if unit is not None:
            table = _unit_table(path)
            if unit not in table:
                raise ConfigError(source, path + ".unit", f"one of {sorted(table)}", unit)
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ConfigError(source, path, "a number", value)
            try:
                value = float(value) * table[unit]
            except OverflowError:  # a 350-digit integer with a unit
                raise ConfigError(source, path, "a finite number (this integer is too large "
                                  "for a float)", f"{str(value)[:20]}...") from None
        src = raw.get("source")
        if src is not None and not isinstance(src, str):
            raise ConfigError(source, path + ".source", "a string", src)
        return value, src
    return raw, None


def _uncertainty(raw: Any, path: str, value: float, source: str) -> Distribution | None:
    """The law of a leaf written with ``uncertainty = {dist, low, high, ...}`` (in the leaf's
    ``unit``, like its value), validated against the parameter's range; None without one."""
    if not isinstance(raw, dict) or "uncertainty" not in raw:
        return None
    meta = leaf_spec(path).metadata
    if "options" in meta:
        raise ConfigError(source, path + ".uncertainty", "no uncertainty on a choice")
    table = raw["uncertainty"]
    # the value's unit, already checked by _unwrap
    factor = _unit_table(path)[raw["unit"]] if raw.get("unit") is not None else 1.0
    if isinstance(table, dict):
        table = {k: (v * factor if k != "dist" and isinstance(v, int | float)
                     and not isinstance(v, bool) else v) for k, v in table.items()}
    try:
        return distribution(table, value, meta["lo"], meta["hi"], f"{path}.uncertainty")
    except ValueError as exc:
        key, _, expected = str(exc).partition(": ")
        raise ConfigError(source, key, expected) from None


def _check_value(path: str, value: Any, source: str) -> Any:
    meta = leaf_spec(path).metadata
    if "options" in meta:
        if not isinstance(value, str):
            raise ConfigError(source, path, "a string", value)
        if meta["options"] and value not in meta["options"]:
            raise ConfigError(source, path, f"one of {list(meta['options'])}", value)
        return value
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError(source, path, f"a number in {meta['unit']}", value)
    try:
        value = float(value)
    except OverflowError:  # a 350-digit integer
        raise ConfigError(source, path, "a finite number (this integer is too large for a "
                          "float)", f"{str(value)[:20]}... ({len(str(value))} digits)"
                          ) from None
    if not math.isfinite(value):
        raise ConfigError(source, path, "a finite number", value)
    lo, hi = meta["lo"], meta["hi"]
    bad_lo = value <= lo if meta["lo_open"] else value < lo
    bad_hi = value >= hi if meta["hi_open"] else value > hi
    if bad_lo or bad_hi:
        lb = "(" if meta["lo_open"] else "["
        rb = ")" if meta["hi_open"] else "]"
        raise ConfigError(source, path, f"a value in {lb}{lo:g}, {hi:g}{rb} {meta['unit']}",
                          value)
    return value


def from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Vehicle:
    """Build and validate a :class:`Vehicle` from a nested mapping.

    Raises
    ------
    ConfigError
        On an unknown key, a missing key, a wrong type, a value out of range or a
        physically inconsistent combination; the message names ``source`` and the key.
    """
    sources: dict[str, str] = {}

    def fallback(path: str, meta: Mapping[str, Any]) -> tuple[Any, str]:
        """A missing key's (value, source) from its declaration ``meta``, or the
        missing-key error."""
        fb = meta.get("fallback")
        if fb is None:
            raise ConfigError(source, path, "a value (the key is missing)")
        return (fb[0](get) if callable(fb[0]) else fb[0]), fb[1]

    def get(path: str) -> Any:
        """The value at ``path`` of the file (or its fallback), for a fallback."""
        node: Any = data
        for part in path.split("."):
            if not isinstance(node, Mapping) or part not in node:
                return fallback(path, leaf_spec(path).metadata)[0]
            node = node[part]
        return _unwrap(node, path, source)[0]

    def build(cls: type, node: Any, prefix: str) -> Any:
        if cls is Point and isinstance(node, Mapping) and "value" in node:
            node = _point_table(node, prefix.rstrip("."), source)
        if not isinstance(node, Mapping):
            raise ConfigError(source, prefix.rstrip(".") or "<root>", "a table", node)
        known = {f.name for f in fields(cls) if f.name not in ("sources", "uncertainties")}
        for key in node:
            if key not in known:
                full = f"{prefix}{key}"
                raise ConfigError(source, full, f"a known key ({_near(full)})")
        kwargs = {}
        for f in fields(cls):
            if f.name in ("sources", "uncertainties"):
                continue
            path = f"{prefix}{f.name}"
            if f.name not in node:
                if "group" in f.metadata and _all_fallback(f.metadata["group"]):
                    kwargs[f.name] = build(f.metadata["group"], {}, path + ".")
                    continue
                value, sources[path] = fallback(path, f.metadata)
                kwargs[f.name] = _check_value(path, value, source)
                continue
            if "group" in f.metadata:
                kwargs[f.name] = build(f.metadata["group"], node[f.name], path + ".")
            else:
                value, src = _unwrap(node[f.name], path, source)
                kwargs[f.name] = _check_value(path, value, source)
                if src:
                    sources[path] = src
                law = _uncertainty(node[f.name], path, kwargs[f.name], source)
                if law is not None:
                    laws[path] = law
        return cls(**kwargs)

    laws: dict[str, Distribution] = {}
    veh = build(Vehicle, data, "")
    _check_consistency(veh, source)
    return dataclasses.replace(veh, sources=sources, uncertainties=laws)


def _point_table(node: Mapping[str, Any], path: str, source: str) -> dict[str, Any]:
    """A hardpoint written ``{ value = [x, y, z], unit = "mm", source = "..." }`` as the
    table of its three coordinates, each with the unit and source."""
    unknown = set(node) - {"value", "unit", "source"}
    value = node["value"]
    if unknown or not isinstance(value, list) or len(value) != 3:
        raise ConfigError(source, path, "a point { value = [x, y, z], unit, source } or a "
                          "table of x, y, z", dict(node))
    extra = {k: node[k] for k in ("unit", "source") if k in node}
    return {axis: {"value": v, **extra} for axis, v in zip("xyz", value, strict=True)}


def _all_fallback(cls: type) -> bool:
    """Whether every leaf of the group ``cls`` has a fallback (the table may be left out)."""
    return all(f.metadata.get("fallback") is not None for _, f in _iter_leaves(cls))


_TYRE_PEAKS = tuple((f"s{d}m_{lvl}", f"s{d}s_{lvl}", f"f{d}m_{lvl}", f"f{d}s_{lvl}")
                    for d in ("x", "y") for lvl in ("n", "2n"))
"""TMeasy's curve points ordered within a curve (s_M < s_S, F_S <= F_M), by leaf name."""
_TYRE_SLIDING = tuple((f"sy0_{lvl}", f"sye_{lvl}") for lvl in ("n", "2n"))
"""The pneumatic trail's zero and end slips (s_y0 <= s_yE), by leaf name."""


def _check_consistency(veh: Vehicle, source: str, architecture: bool = True) -> None:
    """Cross-field physical checks that a single range cannot express; ``architecture``
    False skips the architecture's (its leaves are all choices, so a numeric override
    cannot change it)."""
    if not veh.chassis.cog_x < veh.wheelbase:
        raise ConfigError(source, "chassis.cog_x", f"a value below the wheelbase "
                          f"({veh.wheelbase} m)", veh.chassis.cog_x)
    for axle in ("front", "rear"):
        ax: Axle = getattr(veh, axle)
        t = ax.tyre.__dict__  # the leaves by name (a frozen group's fields)
        for sm_, ss_, fm_, fs_ in _TYRE_PEAKS:
            sm, ss, fm, fs = t[sm_], t[ss_], t[fm_], t[fs_]
            if not sm < ss:
                raise ConfigError(source, f"{axle}.tyre.{ss_}",
                                  f"a slip above {sm_} = {sm} (s_M < s_S)", ss)
            if not fs <= fm:
                raise ConfigError(source, f"{axle}.tyre.{fs_}",
                                  f"a force not above {fm_} = {fm} (F_S <= F_M)", fs)
        for s0_, se_ in _TYRE_SLIDING:
            if not t[s0_] <= t[se_]:
                raise ConfigError(source, f"{axle}.tyre.{se_}",
                                  f"a slip not below {s0_} (s_y0 <= s_yE)", t[se_])
        # the design pose needs a loaded radius r_0 - F_z,static / c_z above r_0 / 2
        if not (static_wheel_load(veh, axle) / t["vertical_stiffness"]
                < 0.5 * t["unloaded_radius"]):
            raise ConfigError(source, f"{axle}.tyre.vertical_stiffness",
                              "a stiffness giving a static deflection below half the radius",
                              t["vertical_stiffness"])
    if not veh.body_mass > 0:
        raise ConfigError(source, "chassis.total_mass",
                          "a mass above the four uprights and wheels", veh.chassis.total_mass)
    for check, numeric in CHECKS:
        if not (numeric or architecture):
            continue
        bad = check(veh)
        if bad is not None:
            raise ConfigError(source, *bad)


VehicleCheck = Callable[["Vehicle"], "tuple[str, str] | tuple[str, str, Any] | None"]
"""A check of a whole vehicle: None, or (key, what was expected[, what was given])."""
CHECKS: list[tuple[VehicleCheck, bool]] = []
"""Cross-field checks that modules above this one provide (the architecture's, the
linkages'), run by every validation after this module's own: each module registers its
check on import (:func:`register_check`; ``sbtv.model`` imports them all), so the
declarations here import nothing of what builds on them. ``numeric``: a numeric override
can change its verdict (the fast override path then runs it too)."""


def register_check(check: VehicleCheck, numeric: bool) -> None:
    """Add ``check`` to :data:`CHECKS` (once)."""
    if all(c is not check for c, _ in CHECKS):
        CHECKS.append((check, numeric))


def load_vehicle(name_or_path: str | Path, overrides: Mapping[str, Any] | None = None
                 ) -> Vehicle:
    """Load a bundled vehicle by name or a vehicle TOML file by path.

    Parameters
    ----------
    name_or_path : str or Path
        A bundled name (see :func:`bundled_vehicles`) or a path to a ``.toml`` file.
    overrides : mapping, optional
        Dotted-path overrides in SI units, validated like the file.
    """
    path = Path(name_or_path)
    if str(name_or_path) in bundled_vehicles():
        text = resources.files("sbtv.model").joinpath(f"data/{name_or_path}.toml").read_text()
        source = f"<bundled vehicle {name_or_path}>"
    elif path.is_file():
        source = str(path)
        try:
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as exc:
            raise ConfigError(source, "<file>", f"a UTF-8 TOML file (byte {exc.start} is not "
                              "UTF-8)") from None
        except OSError as exc:
            raise ConfigError(source, "<file>", f"a readable file ({exc.strerror})") from None
    else:
        raise ConfigError(str(name_or_path), "vehicle",
                          f"a bundled vehicle ({', '.join(bundled_vehicles())}) or an existing "
                          "TOML file")
    veh = _parsed(source, text)
    if overrides:
        veh = veh.with_overrides(overrides)
    return veh


_PARSED: dict[tuple[str, str], Vehicle] = {}
"""Vehicles by (source, file text): a vehicle file is parsed and validated once per
process and content (about 20 ms each; every envelope of a bundled name and every study
case loaded it again, 10-20 % of a coarse case). Keyed by the text itself, an edited file
is parsed anew; Vehicles are frozen, and nothing changes their sources or laws in place."""
_PARSED_MAX = 32


def _parsed(source: str, text: str) -> Vehicle:
    key = (source, text)
    veh = _PARSED.get(key)
    if veh is None:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(source, "<file>", f"valid TOML ({exc})") from None
        veh = from_dict(data, source)
        if len(_PARSED) >= _PARSED_MAX:
            _PARSED.pop(next(iter(_PARSED)))
        _PARSED[key] = veh
    return veh


def bundled_vehicles() -> list[str]:
    """Names of the vehicles shipped with sbtv."""
    files = resources.files("sbtv.model").joinpath("data")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def default_vehicle() -> Vehicle:
    """The thesis test vehicle ``x5_e70_sbtv``."""
    return load_vehicle(DEFAULT_VEHICLE)
