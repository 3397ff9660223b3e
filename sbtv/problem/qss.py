"""The QSS point problem (thesis ch. 5) on the declarative layer.

One compiled NLP per vehicle *structure* serves every mode, point type and
parameter value: vehicle parameters, speed, road friction and the imposed a_x are
NLP parameters; modes and point types only change bounds (blocks).

Full problem, ``maximise w_ay a_y + w_ax a_x - w_rack (u / RACK_REF)^2 10 m/s^2`` (weights
are NLP parameters: (1, 0, 0) for an envelope point, thesis 5.4; (0, +-1, 0) for an
envelope point at imposed a_y near the a_x ends, where a_y(a_x) is nearly vertical;
(0, 0, 1) for a steering-characteristic point, least squared rack travel at imposed a_y)
subject to

* the 15 QSS residuals of :mod:`sbtv.model.vehicle` (= 0);
* a_x, a_y below are the vehicle frame's (along and across the chassis) at parameter
  ``frame`` = 0 and the velocity frame's (a_t = v', a_n = r v) at 1;
* block ``ax_imposed``: a_x = a_x,des (eq. 5.2; off for the absolute a_y,max point);
* block ``ay_imposed``: a_y = a_y,des (end-cap envelope points, steering characteristic);
* block ``equal_drive_torque`` (SbW): T_left = T_right, as with a differential; with the
  second axle's motors (:mod:`sbtv.model.architecture`) ``equal_drive_torque_2`` for them;
* rack force bounds (variable bounds, set per architecture by :meth:`QSSProblem.rack_force_limits`):
  |F_rack - c| <= b F_fr + w F_act, with w = 0 in SbTV (the moments about the kingpins
  alone hold the rack, eq. 5.15/7.5) and w = 1 in SbW and combined mode (the same bounded
  rack actuator, thesis 8.4), so the combined mode has every freedom of both single
  modes. The static friction F_fr (the stick-slip term of the thesis' Q_u, ch. 2.2) is the
  envelope setting ``rack_friction``: ``none`` (b = 0, c = 0: the nominal), ``opposing`` (b = 0,
  c = -F_fr: it resists the steer into the turn) or ``assisting`` (b = 1, c = 0: any force
  in the band at the optimiser's choice); only ``none`` is a rating, the other two bracket
  it (docs/stability.md). (As two inequality rows they would form an equality in SbTV without
  friction and violate LICQ, which showed as poor complementarity.) The rear rack, where
  an architecture steers the rear axle, has the same bound from ``rear_steering``; a
  ``fixed`` front holds the front rack at centre with a free force (the fixed linkage);
* brake-by-wire (where the architecture has it): four torques 0 <= T_b,i <= T_b,max,axle
  (variable bounds) and the balanced brake held at zero; block ``brake_balance`` holds
  them to the fixed front share instead (the thesis' brake, for reduction checks);
* drivability slip limits |s_x,i| <= s_x,lim and |s_y,i| <= s_y,lim per wheel
  (thesis 5.6.1, values from a preset; ``off`` relaxes them);
* motor torque and power limits and their regenerative counterparts (5.6.2),
  rack travel limits (rows ``rack_travel``, ``rack_travel_rear``); without brake-by-wire
  the brake balance is built into the model (one brake torque).

Straight-line problem (thesis 5.4.2, eqs. 5.19-5.24): the reduced model with equal
motor torques; ``maximise w a_x`` (w = +1 / -1 for a_x,max / a_x,min, 0 for the
equilibrium).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from sbtv.errors import ConfigError
from sbtv.model.architecture import RACKS, Architecture, ModelStructure, resolve
from sbtv.model.params import Vehicle
from sbtv.model.vehicle import (
    STATE_NAMES,
    WHEELS,
    QSSModel,
    StraightLineModel,
    build_qss_model,
)
from sbtv.problem.declare import CompiledProblem, Model
from sbtv.solvers import INF
from sbtv.solvers.base import compile_parts, jit_enabled

OFF_GUARD = 1.1
"""Slip guard of the ``off`` preset as a multiple of the largest peak slip s_M."""

SLIP_PRESETS: dict[str, dict[str, float]] = {
    # Drivability limits of thesis 5.6.1: below the peak-force slip for every load
    # (eq. 5.25), rear stricter than front. The thesis' TKP values are not public;
    # these are engineering estimates under the default tyre's s_xM = 0.139 and
    # s_yM = 0.149-0.185 (at F_zN-2F_zN).
    "drivable": {"sx_front": 0.12, "sy_front": 0.14, "sx_rear": 0.10, "sy_rear": 0.11},
    # a stricter set for sensitivity checks of the limits themselves
    "tight": {"sx_front": 0.08, "sy_front": 0.10, "sx_rear": 0.06, "sy_rear": 0.08},
    # no drivability limits: the tyres' own peaks bound the envelope. The slips keep a
    # guard at OFF_GUARD times the tyre set's largest peak slip (computed per axle), so
    # every tyre can reach its peak but the solver cannot fall down the far side of
    # the curve into the flat sliding range, where the force has no slope and local
    # optima with spinning or locked wheels appear (seen here with a fixed guard of
    # 0.3-0.5: a_x,max found at -1.7 m/s^2 with locked wheels at mu = 0.33).
    "off": {},
}

# scales of the NLP (typical magnitudes; measured on the default vehicle)
_STATE_SCALE = {"heave": 0.01, "roll": 0.05, "pitch": 0.01, "rack": 0.01,
                "sideslip": 0.05, "yaw_rate": 0.5, "speed_rate": 5.0}
_STATE_BOUNDS = {"heave": (-0.15, 0.15), "roll": (-0.25, 0.25), "pitch": (-0.15, 0.15),
                 "rack": (-0.2, 0.2), "sideslip": (-0.5, 0.5), "yaw_rate": (-3.0, 3.0),
                 "speed_rate": (-30.0, 30.0)}
RACK_REF = 0.01
"""Rack travel (m) that weighs as much as 10 m/s^2 of a_y in the objective (the rack's
variable scale)."""
SELF_CENTRING_MARGIN = 5.0e4
"""Default margin k (N/m) of ``require = "self_centring"``: dQ_u/du <= -k, a quarter of the
default vehicle's weakest SbTV self-centring stiffness (-193 kN/m at 50 km/h,
sbtv.model.stability, docs/stability.md), so the requirement binds only where a geometry
loses most of its self-aligning moment (engineering choice)."""
ENVELOPE_WEIGHTS = (1.0, 0.0, 0.0)
"""Objective weights (w_ay, w_ax, w_rack) of an envelope point: maximise a_y."""
_RESIDUAL_SCALE = 1e3
"""Residual rows are forces (N) and moments (N m) of order 1e3-1e4."""
TORQUE_SCALE = 300.0
"""Scale of the motor-torque variables (N m): a structural constant (the order of a
passenger-car motor's peak torque, the default's 305 N m), never a vehicle's value, so the
compiled NLP does not depend on which vehicle built it."""
TORQUE_BOX = 3.0
"""Motor-torque variable bounds as a multiple of the call vehicle's motor_torque_max: a
box well outside the torque rows (which hold |T| <= T_max), only to keep iterates finite."""


_KIN_TAG = {"double_wishbone": "dw", "split_lower": "sl", "mcpherson": "mp",
            "multilink": "ml"}
"""Short tags of the linkage kinds in compiled problem names."""


@dataclass(frozen=True)
class QSSStructure:
    """What is baked into a compiled QSS problem: everything else is an NLP parameter or a
    bound supplied per call from the vehicle being solved.

    Two vehicles with equal structures share one compiled problem and get identical
    results whichever of them was built first.
    """

    driven_axle: str
    """``front`` or ``rear``: which wheels the two motors drive (fixes the model's graph)."""
    self_centring: bool = False
    """Whether the full problem carries the ``self_centring`` row (block): the frozen rack
    stiffness dQ_u/du + margin <= 0 (:data:`SELF_CENTRING_MARGIN`; a third derivative of
    the model in the Hessian, so only problems that need it carry it)."""
    rear_rack: bool = False
    """The architecture steers the rear axle (:class:`sbtv.model.architecture.ModelStructure`)."""
    second_motors: bool = False
    """The architecture drives the axle the powertrain does not."""
    brake_by_wire: bool = False
    """One brake torque per wheel."""
    kinematics: tuple[str, str] = ("kingpin", "kingpin")
    """Each axle's kinematics (:attr:`sbtv.model.architecture.ModelStructure.kinematics`)."""

    @classmethod
    def of(cls, vehicle: Vehicle, self_centring: bool = False,
           architecture: Architecture | None = None) -> QSSStructure:
        """The structure of ``vehicle`` (with the self-centring row or not) for
        ``architecture`` (default: the thesis' modes, which share one structure)."""
        ms = ModelStructure.of(vehicle, architecture)
        return cls(driven_axle=ms.driven_axle, self_centring=self_centring,
                   rear_rack=ms.rear_rack, second_motors=ms.second_motors,
                   brake_by_wire=ms.brake_by_wire, kinematics=ms.kinematics)

    @property
    def model(self) -> ModelStructure:
        """What the model's graph holds."""
        return ModelStructure(self.driven_axle, self.rear_rack, self.second_motors,
                              self.brake_by_wire, self.kinematics)


SlipLimits = str | dict[str, float]
"""A slip-limit preset name (:data:`SLIP_PRESETS`) or explicit limits per axle."""


def slip_limits(preset: SlipLimits) -> dict[str, float]:
    """Resolve a slip-limit preset name (or an explicit dict) to limits per axle."""
    if isinstance(preset, dict):
        keys = {"sx_front", "sy_front", "sx_rear", "sy_rear"}
        if set(preset) != keys:
            raise ConfigError("<slip limits>", "slip_limits", f"a table with keys {sorted(keys)}",
                              preset)
        return dict(preset)
    if preset not in SLIP_PRESETS:
        raise ConfigError("<slip limits>", "slip_limits", f"one of {list(SLIP_PRESETS)}", preset)
    return SLIP_PRESETS[preset]


@dataclass
class QSSProblem:
    """Compiled full and straight-line QSS problems of one vehicle structure.

    Holds no vehicle values: every parameter vector, bound and initial guess is made from
    the vehicle passed to the call.
    """

    structure: QSSStructure
    model: QSSModel
    full: CompiledProblem
    straight: CompiledProblem
    build_time: float

    # ------------------------------------------------------------------ parameters
    def params(self, vehicle: Vehicle, speed: float, mu: float, ax_des: float = 0.0,
               ay_des: float = 0.0, weights: tuple[float, float, float] = ENVELOPE_WEIGHTS,
               margin: float = SELF_CENTRING_MARGIN, frame: float = 0.0) -> dict[str, Any]:
        """Full-problem parameters by name (``weights`` = (w_ay, w_ax, w_rack), see module
        docstring; ``margin``: the self-centring row's, N/m, where the structure has it;
        ``frame`` 0: vehicle frame, 1: velocity frame)."""
        out = {"vehicle": self.model.param_vector(vehicle), "speed": speed, "mu": mu,
               "ax_des": ax_des, "ay_des": ay_des, "weights": np.asarray(weights, float),
               "frame": frame}
        if self.structure.self_centring:
            out["self_centring_margin"] = margin
        return out

    def straight_params(self, vehicle: Vehicle, speed: float, mu: float, weight: float,
                        ax_des: float = 0.0) -> dict[str, Any]:
        """Straight-line parameters by name (``weight`` +1: max a_x, -1: min, 0: none)."""
        return {"vehicle": self.model.param_vector(vehicle), "speed": speed, "mu": mu,
                "ax_weight": weight, "ax_des": ax_des}

    def architecture(self, mode: str | Architecture) -> Architecture:
        """The architecture of a mode name (``sbw``, ``sbtv``, ``combined``, ``vehicle``)
        or an Architecture (an unknown name is refused by :func:`resolve`), checked against
        this problem's structure."""
        arch = resolve(mode, self.model.template)
        want = QSSStructure.of(self.model.template, self.structure.self_centring, arch)
        if want != self.structure:
            raise ConfigError("<architecture>", arch.name,
                              f"an architecture of structure {self.structure} (this one needs "
                              f"{want}: get its problem with sbtv.api.get_problem(vehicle, "
                              "architecture=...))", arch.describe())
        return arch

    def blocks(self, mode: str | Architecture, ax_imposed: bool = True) -> list[str]:
        """Active blocks of the full problem for a steering mode or architecture
        (``ay_imposed`` is added per point,
        :meth:`sbtv.problem.envelope.EnvelopeComputer.full_bounds`)."""
        arch = self.architecture(mode)
        st = self.structure.model
        out = ["ax_imposed"] if ax_imposed else []
        if arch.drive(st.driven_axle) == "equal":
            out.append("equal_drive_torque")
        if st.second_motors and arch.drive(st.second_axle) == "equal":
            out.append("equal_drive_torque_2")
        return out

    def tv_blocks(self, mode: str | Architecture) -> list[str]:
        """The equal-torque blocks that hold an architecture's torque-vectoring yaw moment at
        zero: one per individually driven axle whose torque difference does not steer a
        free rack (``sbw``, ``combined`` or ``fixed`` steering; an ``sbtv`` axle's torque
        difference is its steering and stays free)."""
        arch = self.architecture(mode)
        st = self.structure.model
        out = []
        for block, axle in (("equal_drive_torque", st.driven_axle),
                            ("equal_drive_torque_2", st.second_axle)):
            if block in self.full.blocks and arch.drive(axle) == "individual" \
                    and arch.steering(axle) != "sbtv":
                out.append(block)
        return out

    def rack_force_limits(self, vehicle: Vehicle, mode: str | Architecture,
                          friction: str = "none") -> dict[str, float]:
        """Half-width of the rack force band per steered axle of the structure (N): the
        actuator for ``sbw`` and ``combined`` (zero for ``sbtv``), plus the static friction
        band with ``friction = "assisting"`` (:data:`sbtv.conventions.RACK_FRICTION`; with
        ``opposing`` the band's centre moves instead, :meth:`rack_friction_offsets`); a
        ``fixed`` axle's rack is held at centre by its state bounds and its force is free
        (INF)."""
        arch = self.architecture(mode)
        out = {}
        for axle, st in (("front", vehicle.steering), ("rear", vehicle.rear_steering)):
            if axle == "rear" and not self.structure.rear_rack:
                continue
            kind = arch.steering(axle)
            band = st.rack_friction_max if friction == "assisting" else 0.0
            out[axle] = INF if kind == "fixed" else band + (
                0.0 if kind == "sbtv" else st.actuator_force_max)
        return out

    def rack_friction_offsets(self, vehicle: Vehicle, mode: str | Architecture,
                              friction: str = "none") -> dict[str, float]:
        """Centre of the rack force band per steered axle in a left-hand turn (N): with
        ``friction = "opposing"`` the front rack carries its whole static friction against
        the steer into the turn, ``-F_fr`` (a positive rack force steers left, eq. 7.5's
        M_r), so the torque difference (or the actuator) must hold the friction too, as it
        does while the rack moves from centre into the corner; zero otherwise, and zero for
        the rear rack, whose steer into a turn has no fixed sign (in or against phase)."""
        arch = self.architecture(mode)
        out = {axle: 0.0 for axle in self.rack_force_limits(vehicle, arch)}
        if friction == "opposing" and arch.steering("front") != "fixed":
            out["front"] = -vehicle.steering.rack_friction_max
        return out

    def rack_force_limit(self, vehicle: Vehicle, mode: str | Architecture,
                         friction: str = "none") -> float:
        """Half-width of the front rack force band of a mode (N), as
        :meth:`rack_force_limits`."""
        return self.rack_force_limits(vehicle, mode, friction)["front"]

    def check_vehicle(self, vehicle: Vehicle) -> None:
        """Refuse a vehicle of another structure (its graph is not this problem's)."""
        if vehicle.powertrain.driven_axle != self.structure.driven_axle:
            raise ConfigError("<vehicle>", "powertrain.driven_axle",
                              f"a vehicle of structure {self.structure}",
                              QSSStructure.of(vehicle, self.structure.self_centring))

    @staticmethod
    def torque_box(vehicle: Vehicle, group: str = "powertrain") -> float:
        """Half-width of the motor-torque variable box of ``vehicle``'s motors in ``group``
        (``powertrain`` or ``second_motors``) (N m)."""
        return TORQUE_BOX * float(getattr(vehicle, group).motor_torque_max)

    def input_bounds(self, vehicle: Vehicle, mode: str | Architecture = "sbtv",
                     friction: str = "none") -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the full problem's ``inputs`` for ``vehicle`` and an architecture in
        a left-hand turn: motor torques in their box (zero on an undriven axle), brake
        torques >= 0 (each within its limit with brake-by-wire, whose balanced brake is then
        zero), rack forces within :meth:`rack_force_limits` about
        :meth:`rack_friction_offsets`."""
        arch = self.architecture(mode)
        st = self.structure.model
        names = self.model.input_names
        lo, hi = np.full(len(names), -INF), np.full(len(names), INF)
        wheels = st.motor_wheels()
        racks = self.rack_force_limits(vehicle, arch, friction)
        centre = self.rack_friction_offsets(vehicle, arch, friction)
        force_of = {force: axle for axle, (_, force) in RACKS.items()}
        for k, n in enumerate(names):
            if n.startswith("motor_torque"):
                group = next(g for nm, g in wheels.values() if nm == n)
                axle = st.driven_axle if group == "powertrain" else st.second_axle
                t = 0.0 if arch.drive(axle) == "none" else self.torque_box(vehicle, group)
                lo[k], hi[k] = -t, t
            elif n == "brake_torque":
                lo[k], hi[k] = 0.0, 0.0 if st.brake_by_wire else INF
            elif n.startswith("brake_torque"):
                b = vehicle.brakes
                lo[k], hi[k] = 0.0, b.torque_max_front if int(n[-1]) <= 2 else b.torque_max_rear
            elif n in force_of:
                axle = force_of[n]
                lo[k], hi[k] = centre[axle] - racks[axle], centre[axle] + racks[axle]
        return lo, hi

    def state_bounds(self, mode: str | Architecture) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the full problem's ``state`` for an architecture: the declared ones,
        with a ``fixed`` axle's rack held at centre."""
        arch = self.architecture(mode)
        v = self.full.model.variables["state"]
        lo, hi = v.lb.copy(), v.ub.copy()
        names = self.model.state_names
        for axle, (rack, _) in RACKS.items():
            if rack in names and arch.steering(axle) == "fixed":
                lo[names.index(rack)] = hi[names.index(rack)] = 0.0
        return lo, hi

    def straight_input_bounds(self, vehicle: Vehicle, mode: str | Architecture,
                              brake: bool = True) -> dict[str, tuple[Any, Any]]:
        """Variable bounds of the straight-line problem's inputs (``brake`` False holds every
        brake at zero)."""
        arch = self.architecture(mode)
        st = self.structure.model
        out: dict[str, tuple[Any, Any]] = {}
        t = 0.0 if arch.drive(st.driven_axle) == "none" else self.torque_box(vehicle)
        out["motor_torque"] = (-t, t)
        if st.second_motors:
            t2 = 0.0 if arch.drive(st.second_axle) == "none" else self.torque_box(
                vehicle, "second_motors")
            out["motor_torque_second"] = (-t2, t2)
        if st.brake_by_wire or not brake:
            out["brake_torque"] = (0.0, 0.0)
        if st.brake_by_wire:
            b = vehicle.brakes
            out["brake_torque_front"] = (0.0, b.torque_max_front if brake else 0.0)
            out["brake_torque_rear"] = (0.0, b.torque_max_rear if brake else 0.0)
        return out

    def slip_bounds(self, vehicle: Vehicle, preset: SlipLimits, mu: float,
                    straight: bool = False) -> dict[str, tuple[Any, Any]]:
        """Constraint bounds of the slip rows for a preset at road friction ``mu``.

        Limits are stated at the tyres' reference friction mu_0 and scale with mu/mu_0,
        as the tyre's own peak slips do (TMeasy), so that eq. (5.25), s_lim <= s_max,
        holds on every road.
        """
        lim = dict(slip_limits(preset))
        for axle in ("front", "rear"):
            tp = getattr(vehicle, axle).tyre
            if not lim.get(f"sx_{axle}"):
                lim[f"sx_{axle}"] = OFF_GUARD * max(tp.sxm_n, tp.sxm_2n)
                lim[f"sy_{axle}"] = OFF_GUARD * max(tp.sym_n, tp.sym_2n)
            k = mu / tp.friction_ref
            lim[f"sx_{axle}"] *= k
            lim[f"sy_{axle}"] *= k
        if straight:
            v = np.array([lim["sx_front"], lim["sx_rear"]])
            return {"sx": (-v, v)}
        sx = np.array([lim["sx_front"]] * 2 + [lim["sx_rear"]] * 2)
        sy = np.array([lim["sy_front"]] * 2 + [lim["sy_rear"]] * 2)
        return {"sx": (-sx, sx), "sy": (-sy, sy)}


def build_qss_problem(vehicle: Vehicle, self_centring: bool = False,
                      architecture: Architecture | None = None,
                      compile_now: bool = True) -> QSSProblem:
    """Build the full and the straight-line QSS problems of ``vehicle``'s structure
    (``self_centring``: with the self-centring row, :class:`QSSStructure`) for
    ``architecture`` (default: the thesis' modes); ``compile_now``: compile their
    Functions now (else on first use).

    Only the structure (:class:`QSSStructure`) of ``vehicle`` is used; prefer
    :class:`ProblemCache` to build each structure once.
    """
    t0 = time.perf_counter()
    structure = QSSStructure.of(vehicle, self_centring, architecture)
    qm = build_qss_model(vehicle, structure.model)
    full = _build_full(qm, vehicle, self_centring)
    straight = _build_straight(qm, vehicle)
    if compile_now and jit_enabled():  # both problems' Functions in one batch
        compile_parts([full.nlp, straight.nlp])
    return QSSProblem(structure=structure, model=qm, full=full,
                      straight=straight, build_time=time.perf_counter() - t0)


class ProblemCache:
    """Compiled QSS problems, one per :class:`QSSStructure` (the key), built on first use.

    Thread-safe; one instance serves a process (``sbtv.api.PROBLEMS``), and a fresh
    instance gives a fresh build (tests of build-order independence use that).
    """

    def __init__(self) -> None:
        self._problems: dict[QSSStructure, QSSProblem] = {}
        self._lock = threading.Lock()

    def get(self, vehicle: Vehicle, self_centring: bool = False,
            architecture: Architecture | None = None) -> QSSProblem:
        """The compiled problem of ``vehicle``'s structure (with the self-centring row or
        not) for ``architecture`` (default: the thesis' modes)."""
        key = QSSStructure.of(vehicle, self_centring, architecture)
        with self._lock:
            if key not in self._problems:
                self._problems[key] = build_qss_problem(vehicle, self_centring, architecture)
            return self._problems[key]

    def __len__(self) -> int:
        return len(self._problems)


def _state_scale_bounds(names: list[str] | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    sc, lb, ub = [], [], []
    for n in names or STATE_NAMES:
        n = "rack" if n == "rack_rear" else n
        if n.startswith("z"):
            sc.append(0.02)
            lb.append(-0.2)
            ub.append(0.2)
        elif n.startswith("omega"):
            sc.append(40.0)
            lb.append(0.0)
            ub.append(1000.0)
        else:
            sc.append(_STATE_SCALE[n])
            lo, hi = _STATE_BOUNDS[n]
            lb.append(lo)
            ub.append(hi)
    return np.array(sc), np.array(lb), np.array(ub)


def _build_full(qm: QSSModel, vehicle: Vehicle, self_centring: bool = False
                ) -> CompiledProblem:
    st = qm.structure
    suffix = "".join(f"_{k}" for k, on in (("rr", st.rear_rack), ("m4", st.second_motors),
                                           ("bbw", st.brake_by_wire)) if on)
    suffix += "".join(f"_{axle[0]}{_KIN_TAG[kind]}" for axle, kind in
                      zip(("front", "rear"), st.kinematics, strict=True) if kind != "kingpin")
    m = Model(("qss_full_sc" if self_centring else "qss_full") + suffix)
    sc, lb, ub = _state_scale_bounds(qm.state_names)
    x = m.variable("state", len(qm.state_names), lb=lb, ub=ub, scale=sc,
                   labels=qm.state_names, unit=",".join(qm.state_units),
                   doc="QSS state (sbtv.model.vehicle.STATE_NAMES and the architecture's)")
    # bounds of the inputs come per call from the vehicle and the architecture
    # (QSSProblem.input_bounds)
    u_names = qm.input_names
    u = m.variable("inputs", len(u_names),
                   lb=[0.0 if n.startswith("brake") else -INF for n in u_names], ub=INF,
                   scale=[TORQUE_SCALE if n.startswith("motor") else 3000.0 for n in u_names],
                   labels=u_names, unit=",".join(qm.input_units))
    # no default values: a parameter vector is always made from the call's vehicle
    p_veh = m.parameter("vehicle", len(qm.param_names), np.nan,
                        labels=qm.param_names, doc="numeric vehicle parameters")
    speed = m.parameter("speed", 1, 13.9, "m/s")
    mu = m.parameter("mu", 1, 1.0, "-")
    ax_des = m.parameter("ax_des", 1, 0.0, "m/s^2")
    ay_des = m.parameter("ay_des", 1, 0.0, "m/s^2")
    w = m.parameter("weights", 3, ENVELOPE_WEIGHTS, "-", labels=["w_ay", "w_ax", "w_rack"],
                    doc="objective weights (see module docstring)")
    frame = m.parameter("frame", 1, 0.0, "-", doc="0: a_x, a_y along and across the chassis "
                        "heading (vehicle frame, the thesis'); 1: a_t = v', a_n = r v along "
                        "and across the path (velocity frame)")
    r, o = qm.function(x, u, ca.vertcat(speed, mu), p_veh)
    out = {n: o[k] for k, n in enumerate(qm.output_names)}
    # the envelope's a_x and a_y in the frame asked for (exactly the vehicle frame's at 0)
    out["ax"] = out["ax"] + frame * (out["a_tangential"] - out["ax"])
    out["ay"] = out["ay"] + frame * (out["a_normal"] - out["ay"])
    pv = {n: p_veh[k] for k, n in enumerate(qm.param_names)}

    m.equal("residual", r, 0.0, scale=_RESIDUAL_SCALE, labels=qm.residual_names)
    with m.block("ax_imposed"):
        m.equal("ax", out["ax"] - ax_des, 0.0, unit="m/s^2")
    with m.block("ay_imposed"):
        m.equal("ay", out["ay"] - ay_des, 0.0, unit="m/s^2")
    # envelopes are computed for left-hand corners (thesis ch. 5); this also keeps the
    # solver off the mirrored right-hand branch of the same problem
    m.at_least("left_hand", out["ay"], 0.0, unit="m/s^2")
    with m.block("equal_drive_torque"):
        m.equal("equal_drive_torque", u[0] - u[1], 0.0, scale=100.0, unit="N m")
    ui = {n: u[k] for k, n in enumerate(u_names)}
    second = [n for n, g in st.motor_wheels().values() if g == "second_motors"]
    if second:
        with m.block("equal_drive_torque_2"):
            m.equal("equal_drive_torque_2", ui[second[0]] - ui[second[1]], 0.0, scale=100.0,
                    unit="N m")
    if st.brake_by_wire:
        share = pv["brakes.front_share"]
        with m.block("brake_balance"):  # the thesis' fixed balance, three independent rows
            m.equal("brake_balance", ca.vertcat(
                ui["brake_torque1"] - ui["brake_torque2"],
                ui["brake_torque3"] - ui["brake_torque4"],
                (1 - share) * (ui["brake_torque1"] + ui["brake_torque2"])
                - share * (ui["brake_torque3"] + ui["brake_torque4"])), 0.0, scale=100.0,
                unit="N m", labels=["brake_left_right_front", "brake_left_right_rear",
                                    "brake_front_share"])
    m.subject_to("sx", ca.vertcat(*[out[f"sx{i}"] for i in WHEELS]), -INF, INF, scale=0.1,
                 labels=[f"sx{i}" for i in WHEELS])
    m.subject_to("sy", ca.vertcat(*[out[f"sy{i}"] for i in WHEELS]), -INF, INF, scale=0.1,
                 labels=[f"sy{i}" for i in WHEELS])
    wheels = st.motor_wheels()
    first = [i for i, (_, g) in wheels.items() if g == "powertrain"]
    _drive_limits(m, pv, out, [u[0], u[1]], tuple(first))
    if second:
        _drive_limits(m, pv, out, [ui[n] for n in second],
                      tuple(i for i, (_, g) in wheels.items() if g == "second_motors"),
                      group="second_motors", suffix=f"_{st.second_axle}")
    m.at_most("rack_travel", ca.vertcat(x[STATE_NAMES.index("rack")]
                                        - pv["steering.rack_travel_max"],
                                        -x[STATE_NAMES.index("rack")]
                                        - pv["steering.rack_travel_max"]), 0.0, scale=0.01,
              labels=["rack+", "rack-"], unit="m")
    rack = x[STATE_NAMES.index("rack")]
    rack_penalty = (rack / RACK_REF) ** 2
    if st.rear_rack:
        rack_r = x[qm.state_names.index("rack_rear")]
        m.at_most("rack_travel_rear",
                  ca.vertcat(rack_r - pv["rear_steering.rack_travel_max"],
                             -rack_r - pv["rear_steering.rack_travel_max"]), 0.0, scale=0.01,
                  labels=["rack_rear+", "rack_rear-"], unit="m")
        rack_penalty += (rack_r / RACK_REF) ** 2
    if self_centring:
        margin = m.parameter("self_centring_margin", 1, SELF_CENTRING_MARGIN, "N/m",
                             doc="required self-centring: dQ_u/du <= -margin")
        # apart: the row is a derivative of the model, so its Hessian holds third
        # derivatives; one C function for it and the rest took gcc 65 s and 2.2 GB
        with m.block("self_centring", compile_apart=True):
            m.at_most("self_centring",
                      rack_stiffness_function(qm)(x, u, ca.vertcat(speed, mu), p_veh) + margin,
                      0.0, scale=1e5, unit="N/m")
        if st.rear_rack:
            with m.block("self_centring_rear", compile_apart=True):
                m.at_most("self_centring_rear",
                          rack_stiffness_function(qm, "rack_rear")(
                              x, u, ca.vertcat(speed, mu), p_veh) + margin,
                          0.0, scale=1e5, unit="N/m")
    # outputs the exact sensitivities differentiate (sbtv.problem.sensitivity): a_y, a_x,
    # the slip-angle difference alpha_f - alpha_r of the steering index (eq. 4.2, axle
    # means) and the rack position
    m.output("ay", out["ay"])
    m.output("ax", out["ax"])
    m.output("slip_angle_difference",
             0.5 * (out["slip_angle1"] + out["slip_angle2"])
             - 0.5 * (out["slip_angle3"] + out["slip_angle4"]))
    m.output("rack", rack)
    m.maximize(w[0] * out["ay"] + w[1] * out["ax"] - w[2] * 10.0 * rack_penalty, scale=10.0)
    # with the self-centring row: the rest is the structure without it, declared in the same
    # order, so the two share their compiled Functions (tests/test_compile.py)
    return m.compile(base_name=("qss_full" + suffix) if self_centring else "")


def rack_stiffness_function(qm: QSSModel, rack: str = "rack") -> ca.Function:
    """``(x, u, op, p) -> dQ_u/du``: the rack row of the QSS residual differentiated by rack
    travel, everything else held (N/m; negative: the rack self-centres); ``rack`` names the
    front (``rack``) or rear (``rack_rear``) rack. The same quantity as
    :attr:`sbtv.model.stability.PointStability.rack_stiffness`."""
    f = qm.function
    x, u = ca.SX.sym("x", f.size1_in(0)), ca.SX.sym("u", f.size1_in(1))
    op, p = ca.SX.sym("op", 2), ca.SX.sym("p", f.size1_in(3))
    r, _ = f(x, u, op, p)
    k = ca.jacobian(r[qm.residual_names.index(rack)], x)[qm.state_names.index(rack)]
    return ca.Function("rack_stiffness", [x, u, op, p], [k])


def _drive_limits(m: Model, pv: dict[str, Any], out: dict[str, Any], motor: list[Any],
                  wheels: tuple[int, ...], group: str = "powertrain", suffix: str = "") -> None:
    """Motor torque/power limits (thesis 5.6.2) and regeneration limits, per motor, from the
    motor data of ``group`` (``powertrain`` or ``second_motors``); rows named ``torque`` and
    ``power`` plus ``suffix``."""
    tq = ca.vertcat(*motor)
    pw = ca.vertcat(*[out[f"motor_power{i}"] for i in wheels])
    t_max, t_reg = pv[f"{group}.motor_torque_max"], pv[f"{group}.regen_torque_max"]
    p_max, p_reg = pv[f"{group}.motor_power_max"], pv[f"{group}.regen_power_max"]
    side = [f"{s}{suffix}" for s in ["L", "R"][: len(wheels)]]
    m.at_most("torque" + suffix, ca.vertcat(tq - t_max, -tq - t_reg), 0.0, scale=100.0,
              labels=[f"T{s}" for s in side] + [f"T{s}_regen" for s in side], unit="N m")
    m.at_most("power" + suffix, ca.vertcat(pw - p_max, -pw - p_reg), 0.0, scale=1e4,
              labels=[f"P{s}" for s in side] + [f"P{s}_regen" for s in side], unit="W")


def _build_straight(qm: QSSModel, vehicle: Vehicle) -> CompiledProblem:
    slm = qm.straight_line()
    st = qm.structure
    m = Model("qss_straight" + "".join(f"_{k}" for k, on in (
        ("rr", st.rear_rack), ("m4", st.second_motors), ("bbw", st.brake_by_wire)) if on))
    sc_full, lb_full, ub_full = _state_scale_bounds()
    x = m.variable("state", 7, lb=StraightLineModel.reduce_state(lb_full),
                   ub=StraightLineModel.reduce_state(ub_full),
                   scale=StraightLineModel.reduce_state(sc_full), labels=slm.state_names)
    t = m.variable("motor_torque", 1, scale=TORQUE_SCALE, unit="N m")  # box per call
    b = m.variable("brake_torque", 1, 0.0, INF, scale=3000.0, unit="N m")
    extra = {n: m.variable(n, 1, *((0.0, INF) if n.startswith("brake") else (-INF, INF)),
                           scale=3000.0 if n.startswith("brake") else TORQUE_SCALE,
                           unit="N m") for n in slm.input_names[2:]}
    p_veh = m.parameter("vehicle", len(qm.param_names), np.nan, labels=qm.param_names)
    speed = m.parameter("speed", 1, 13.9, "m/s")
    mu = m.parameter("mu", 1, 1.0, "-")
    w = m.parameter("ax_weight", 1, 0.0, "-")
    ax_des = m.parameter("ax_des", 1, 0.0, "m/s^2")
    r, o = slm.function(x, ca.vertcat(t, b, *extra.values()), ca.vertcat(speed, mu), p_veh)
    out = {n: o[k] for k, n in enumerate(qm.output_names)}
    pv = {n: p_veh[k] for k, n in enumerate(qm.param_names)}
    m.equal("residual", r, 0.0, scale=_RESIDUAL_SCALE, labels=slm.residual_names)
    with m.block("ax_imposed"):
        m.equal("ax", out["ax"] - ax_des, 0.0)
    m.subject_to("sx", ca.vertcat(out["sx1"], out["sx3"]), -INF, INF, scale=0.1,
                 labels=["sx1", "sx3"])
    driven = 1 if vehicle.powertrain.driven_axle == "front" else 3
    # one motor stands for both (symmetry)
    _drive_limits(m, pv, out, [t], (driven,))
    if "motor_torque_second" in extra:
        _drive_limits(m, pv, out, [extra["motor_torque_second"]], (4 - driven,),
                      group="second_motors", suffix=f"_{st.second_axle}")
    if st.brake_by_wire:
        share = pv["brakes.front_share"]
        with m.block("brake_balance"):
            m.equal("brake_balance", (1 - share) * extra["brake_torque_front"]
                    - share * extra["brake_torque_rear"], 0.0, scale=100.0, unit="N m")
    m.maximize(w * out["ax"], scale=10.0)
    return m.compile(rarely_used=True)  # 3 solves an envelope: compiled at -O0
