"""Actuator architectures: which axles steer and how, which wheels have motors, how the
brakes are split (thesis ch. 9: "four-wheel torque vectoring, rear-wheel steering, SbTV on
the rear axle, brake-by-wire ... and combinations of all of them").

An :class:`Architecture` is declared per axle:

* steering ``fixed`` (no rack: the wheels keep their kinematic toe), ``sbw`` (the rack is
  positioned by its actuator, any force up to the actuator's plus the rack friction),
  ``sbtv`` (the rack is free; only its static friction and the moments about the kingpin
  axes hold it, so the axle's left/right drive-torque difference steers it, thesis eqs.
  2.22-2.26, 5.15), ``combined`` (actuator and torque difference together, thesis 8.4);
* drive ``none``, ``equal`` (two motors held to one torque, as an open differential) or
  ``individual`` (two motors, any torques within their limits);
* brakes ``balance`` (one torque, split by the fixed front share, today's brake) or
  ``by_wire`` (one torque >= 0 per wheel, each within its limit).

``sbtv`` and ``combined`` need ``individual`` motors on the same axle (the torque
difference is what steers), and at least one axle must be driven (an envelope starts from
steady straight running at a_x = 0, which needs drive against the resistances).

``sbw`` with ``individual`` motors and ``combined`` are the same hardware and the same
NLP (an actuated rack plus a free torque difference); both names are kept because the
thesis uses "combined" for the front axle and a design team says "torque vectoring with
SbW" for a four-motor car.

The thesis' three modes are named architectures of the vehicle's powertrain axle
(:func:`builtin`): ``sbw`` (that axle steered by wire, equal torques), ``sbtv`` (steered
by the torque difference), ``combined``; ``vehicle`` is the vehicle file's own
``[architecture]``.

What the compiled NLP depends on is only :class:`ModelStructure` (is the rear axle
steered, are the second axle's motors present, brake-by-wire); everything else is a bound
or a block of the same compiled problem, so the thesis' three modes still share one
compiled problem and give the results they gave before architectures existed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from sbtv.conventions import MODES, NAME_RULE, is_name
from sbtv.errors import ConfigError
from sbtv.model.names import INPUT_NAMES, RESIDUAL_NAMES, STATE_NAMES, STATE_UNITS
from sbtv.model.params import ARCH_BRAKES, ARCH_DRIVE, ARCH_STEERING, Vehicle, register_check

AXLES = ("front", "rear")
VEHICLE_ARCHITECTURE = "vehicle"
"""The name that selects the vehicle file's own ``[architecture]``."""
RACKS = {"front": ("rack", "rack_force"), "rear": ("rack_rear", "rack_force_rear")}
"""Each axle's rack: its state (travel, also the name of its residual row) and its input
(force), as the model names them."""
KEYS = ("front_steering", "rear_steering", "front_drive", "rear_drive", "brakes")
"""The keys of an architecture table (a vehicle file's ``[architecture]`` or a study
case's entry of ``architectures``), besides ``name``."""


@dataclass(frozen=True)
class Architecture:
    """One actuator architecture (see module docstring)."""

    name: str
    front_steering: str = "fixed"
    rear_steering: str = "fixed"
    front_drive: str = "none"
    rear_drive: str = "none"
    brakes: str = "balance"

    def steering(self, axle: str) -> str:
        """Steering of ``axle`` (``front`` / ``rear``)."""
        return str(getattr(self, f"{axle}_steering"))

    def drive(self, axle: str) -> str:
        """Drive of ``axle``."""
        return str(getattr(self, f"{axle}_drive"))

    @property
    def steered(self) -> tuple[str, ...]:
        """The axles with a rack."""
        return tuple(a for a in AXLES if self.steering(a) != "fixed")

    @property
    def free_racks(self) -> tuple[str, ...]:
        """The axles whose rack the torque difference steers (``sbtv``/``combined``, or
        ``sbw`` with individual motors: the rack actuator holds it, but the loop that
        linearises it treats sbw as held)."""
        return tuple(a for a in AXLES if self.steering(a) in ("sbtv", "combined"))

    @property
    def driven(self) -> tuple[str, ...]:
        """The axles with motors."""
        return tuple(a for a in AXLES if self.drive(a) != "none")

    def as_dict(self) -> dict[str, str]:
        """The architecture as a table (``name`` and :data:`KEYS`)."""
        return {"name": self.name, **{k: str(getattr(self, k)) for k in KEYS}}

    def describe(self) -> str:
        """A one-line description: steering and drive per axle, brakes."""
        parts = []
        for a in AXLES:
            s, d = self.steering(a), self.drive(a)
            if s != "fixed" or d != "none":
                parts.append(f"{a}: steering {s}, drive {d}")
        return "; ".join(parts) + f"; brakes {self.brakes}"

    def validate(self, source: str, key: str) -> Architecture:
        """Raise :class:`ConfigError` (naming ``source`` and ``key``) on an architecture that
        cannot be built; returns itself."""
        if not is_name(self.name):
            raise ConfigError(source, f"{key}.name", NAME_RULE, self.name)
        for k, options in (("front_steering", ARCH_STEERING), ("rear_steering", ARCH_STEERING),
                           ("front_drive", ARCH_DRIVE), ("rear_drive", ARCH_DRIVE),
                           ("brakes", ARCH_BRAKES)):
            if getattr(self, k) not in options:
                raise ConfigError(source, f"{key}.{k}", f"one of {list(options)}",
                                  getattr(self, k))
        for a in AXLES:
            if self.steering(a) in ("sbtv", "combined") and self.drive(a) != "individual":
                raise ConfigError(source, f"{key}.{a}_drive",
                                  f"'individual' ({a}_steering = '{self.steering(a)}' is "
                                  "steered by the axle's left/right torque difference)",
                                  self.drive(a))
        if not self.driven:
            raise ConfigError(source, f"{key}.front_drive",
                              "motors on at least one axle (an envelope starts from steady "
                              "straight running, which needs drive against the resistances)",
                              "none on both axles")
        return self


def from_table(table: Any, source: str, key: str) -> Architecture:
    """An architecture from a study file's table ``{name, front_steering, ...}``; missing
    steering keys are ``fixed``, missing drive keys ``none``, brakes ``balance``."""
    if not isinstance(table, Mapping):
        raise ConfigError(source, key, "a table {name, front_steering, rear_steering, "
                          "front_drive, rear_drive, brakes} or a built-in name", table)
    unknown = sorted(set(table) - {"name", *KEYS})
    if unknown:
        import difflib

        near = difflib.get_close_matches(unknown[0], ["name", *KEYS], n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise ConfigError(source, f"{key}.{unknown[0]}", f"one of {['name', *KEYS]}{hint}")
    if "name" not in table:
        raise ConfigError(source, f"{key}.name", "a name (the key is missing)")
    for k in ("name", *KEYS):
        if k in table and not isinstance(table[k], str):
            raise ConfigError(source, f"{key}.{k}", "a string", table[k])
    return Architecture(**{k: table[k] for k in ("name", *KEYS) if k in table}).validate(
        source, key)


def of_vehicle(vehicle: Vehicle) -> Architecture:
    """The vehicle file's own architecture, named :data:`VEHICLE_ARCHITECTURE`."""
    spec = vehicle.architecture
    return Architecture(VEHICLE_ARCHITECTURE, **{k: getattr(spec, k) for k in KEYS}).validate(
        "<vehicle>", "architecture")


def _check_vehicle(vehicle: Vehicle) -> tuple[str, str, Any] | None:
    """The vehicle file's ``[architecture]`` as a validation (:func:`sbtv.model.params.
    register_check`)."""
    try:
        of_vehicle(vehicle)
    except ConfigError as exc:
        return exc.key, exc.expected, exc.got
    return None


register_check(_check_vehicle, numeric=False)


def builtin(name: str, vehicle: Vehicle) -> Architecture:
    """A thesis mode (``sbw``, ``sbtv``, ``combined``) as an architecture of ``vehicle``'s
    powertrain axle, or the vehicle's own (``vehicle``)."""
    if name == VEHICLE_ARCHITECTURE:
        return of_vehicle(vehicle)
    if name not in MODES:
        raise ConfigError("<mode>", "mode",
                          f"one of {[*MODES, VEHICLE_ARCHITECTURE]} or an Architecture", name)
    axle = vehicle.powertrain.driven_axle
    drive = "equal" if name == "sbw" else "individual"
    return Architecture(name, **{f"{axle}_steering": name, f"{axle}_drive": drive})


def resolve(mode: str | Architecture, vehicle: Vehicle) -> Architecture:
    """An :class:`Architecture` from a mode name, ``vehicle`` or an Architecture
    (validated)."""
    if isinstance(mode, Architecture):
        return mode.validate("<architecture>", mode.name)
    return builtin(mode, vehicle)


def kinematics_of(vehicle: Vehicle) -> tuple[str, str]:
    """(front, rear) kinematics of ``vehicle`` as the graph sees them: ``kingpin`` or the
    linkage kind."""
    return tuple(  # type: ignore[return-value]
        ax.linkage if ax.kinematics == "hardpoints" else "kingpin"
        for ax in (vehicle.front, vehicle.rear))


@dataclass(frozen=True)
class ModelStructure:
    """What an architecture changes in the model's graph (the rest are bounds and blocks):

    * ``rear_rack``: the rear rack's travel, force and equation (thesis eq. 2.26 for the
      rear uprights) are added;
    * ``second_motors``: the motors of the axle the powertrain does not drive are added;
    * ``brake_by_wire``: four brake torques are added (the balanced one is then held at 0).

    The front rack, the powertrain axle's two motors and the balanced brake are always in
    the graph (a ``fixed`` front holds the rack at centre, ``none`` holds the torques at
    zero, by bounds), so the thesis' modes keep their graph.
    """

    driven_axle: str = "front"
    rear_rack: bool = False
    second_motors: bool = False
    brake_by_wire: bool = False
    kinematics: tuple[str, str] = ("kingpin", "kingpin")
    """Each axle's kinematics (front, rear): ``kingpin`` or, with ``kinematics =
    "hardpoints"``, the linkage kind (:mod:`sbtv.model.linkage`): the graph differs."""

    @classmethod
    def of(cls, vehicle: Vehicle, arch: Architecture | None = None) -> ModelStructure:
        """The structure ``arch`` (default: the thesis modes') needs on ``vehicle``."""
        axle = vehicle.powertrain.driven_axle
        kin = kinematics_of(vehicle)
        if arch is None:
            return cls(driven_axle=axle, kinematics=kin)
        other = "rear" if axle == "front" else "front"
        return cls(driven_axle=axle, rear_rack=arch.rear_steering != "fixed",
                   second_motors=arch.drive(other) != "none",
                   brake_by_wire=arch.brakes == "by_wire", kinematics=kin)

    @property
    def second_axle(self) -> str:
        """The axle of the second motors."""
        return "rear" if self.driven_axle == "front" else "front"

    def motor_wheels(self) -> dict[int, tuple[str, str]]:
        """Motor wheel -> (input name, motor group) in input order."""
        first = (1, 2) if self.driven_axle == "front" else (3, 4)
        out = {first[0]: ("motor_torque_left", "powertrain"),
               first[1]: ("motor_torque_right", "powertrain")}
        if self.second_motors:
            second = (3, 4) if self.driven_axle == "front" else (1, 2)
            out[second[0]] = (f"motor_torque_left_{self.second_axle}", "second_motors")
            out[second[1]] = (f"motor_torque_right_{self.second_axle}", "second_motors")
        return out

    def state_names(self) -> list[str]:
        """QSS state names (:data:`sbtv.model.vehicle.STATE_NAMES` plus ``rack_rear``)."""
        return [*STATE_NAMES, *(["rack_rear"] if self.rear_rack else [])]

    def state_units(self) -> list[str]:
        """Units of :meth:`state_names`."""
        return [*STATE_UNITS, *(["m"] if self.rear_rack else [])]

    def input_names(self) -> list[str]:
        """Input names: the thesis modes' four, then the second motors, the rear rack force
        and the four brake-by-wire torques where present."""
        out = list(INPUT_NAMES)
        if self.second_motors:
            out += [n for n, g in self.motor_wheels().values() if g == "second_motors"]
        if self.rear_rack:
            out.append("rack_force_rear")
        if self.brake_by_wire:
            out += [f"brake_torque{i}" for i in (1, 2, 3, 4)]
        return out

    def input_units(self) -> list[str]:
        """Units of :meth:`input_names`."""
        return ["N" if n.startswith("rack_force") else "N m" for n in self.input_names()]

    def residual_names(self) -> list[str]:
        """Residual rows (:data:`sbtv.model.vehicle.RESIDUAL_NAMES` plus ``rack_rear``)."""
        return [*RESIDUAL_NAMES, *(["rack_rear"] if self.rear_rack else [])]


INSTALLED = ("as_built", "equal")
"""How an architecture's motors are sized: ``as_built`` (each motor group's own data) or
``equal`` (every motor scaled so that the installed totals equal the powertrain pair's:
:func:`equal_installed`)."""
MOTOR_LIMITS = {"motor_torque_max": True, "regen_torque_max": True,
                "motor_power_max": False, "regen_power_max": False}
"""Motor data an installed total sums (name -> whether it is a torque, counted at the wheel
through gear ratio and efficiency; powers are counted at the motor)."""


def equal_installed(vehicle: Vehicle, arch: Architecture) -> dict[str, float]:
    """Overrides that give ``arch`` the installed drive of the vehicle's own two powertrain
    motors (thesis Table 1-2: two front motors), so that architectures are ranked on what
    their actuators do, not on how much motor they carry.

    For each limit X of :data:`MOTOR_LIMITS` the total over the architecture's driven motors,
    2 w_p X_p + 2 w_s X_s (w = eta i for a torque at the wheel, 1 for a power; an undriven
    axle counts 0), is scaled to the powertrain pair's 2 w_p X_p: every driven motor's X is
    multiplied by k = 2 w_p X_p / total. A two-motor architecture of the powertrain axle has
    k = 1 (no overrides); four equal motors get k = 1/2 each; the second axle's pair alone
    gets the powertrain pair's totals. Gear ratios and efficiencies are kept.

    Parameters
    ----------
    vehicle : Vehicle
        The as-built vehicle.
    arch : Architecture
        The architecture whose motors are sized.

    Returns
    -------
    dict
        Dotted parameter path -> value (SI units); empty when nothing changes.
    """
    first = vehicle.powertrain.driven_axle
    second = "rear" if first == "front" else "front"
    groups = [(g, axle) for g, axle in (("powertrain", first), ("second_motors", second))
              if arch.drive(axle) != "none"]
    out: dict[str, float] = {}
    def weight(group: str, torque: bool) -> float:
        m = getattr(vehicle, group)
        return float(m.gear_ratio * m.gear_efficiency) if torque else 1.0

    for name, torque in MOTOR_LIMITS.items():
        base = 2 * weight("powertrain", torque) * float(getattr(vehicle.powertrain, name))
        total = sum(2 * weight(g, torque) * float(getattr(getattr(vehicle, g), name))
                    for g, _ in groups)
        if total <= 0 or base <= 0:
            continue
        k = base / total
        if abs(k - 1) < 1e-12:
            continue
        for g, _ in groups:
            out[f"{g}.{name}"] = float(getattr(getattr(vehicle, g), name)) * k
    return out
