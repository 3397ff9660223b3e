"""Yaw-moment diagrams (Milliken moment method) from the QSS model.

Milliken & Milliken, *Race Car Vehicle Dynamics* (1995), ch. 8: at a speed (constant-speed
diagram) or on a path radius (constant-radius diagram) the car is placed at a body slip
angle beta and a steering input, its lateral force balance is solved, and the yaw moment
left over is plotted against the lateral acceleration. Where that moment is zero the car
is in trim (a steady corner); its slope in beta is the directional stability, in the
steering input the control authority.

Here every diagram point is a QSS condition of the nine-body model (thesis ch. 5,
:mod:`sbtv.model.vehicle`) with the chassis yaw row of the residual left free and read as
the yaw moment N (N m, ISO 8855: positive turns the nose left). Every other row holds: the
longitudinal and lateral force balance with the steady-corner kinematics (beta and r
constant, r' = 0, thesis 5.13; at v' = 0 the lateral acceleration is a_y = r v cos beta),
the heave, roll and pitch moments, the suspension and spin rows and the rack row. N is
thus the generalised force of the yaw coordinate, sum of the applied yaw moments minus
the inertial ones of the steady motion: the moment that would start a yaw acceleration
r' = N / I_zz,total out of this condition.
The yaw row of the model is the moment about the chassis frame's origin (at the front
axle); the diagram's N is the moment about the CoG, the row plus cog_x times the lateral
row, the same number wherever the lateral balance holds.
The NLP (one per :class:`sbtv.problem.qss.QSSStructure`, :func:`ymd_problem`) has

* variables: the QSS state and inputs of the structure and the speed v;
* rows: the residual without ``chassis_yaw``; block ``speed_imposed`` (v = v_des) for the
  constant-speed diagram or ``radius_imposed`` (r - kappa v = 0: a path of curvature
  kappa = 1/R) for the constant-radius one; ``ax_imposed`` (a_t = v' = a_x,des in the
  velocity frame, default 0: the motors hold the speed steady against the resistances;
  or the vehicle frame's a_x; the brakes are held at zero as in the steering
  characteristic); ``beta_imposed``;
  ``steer_imposed`` (the mean front road-wheel angle delta = (delta_1 + delta_2)/2, the
  kinematic steer of the wheels, so the rack follows from the kinematics); ``dT_front`` /
  ``dT_rear`` (each driven axle's wheel-torque difference right minus left held at
  dT_des, which holds an ``equal`` axle's torques equal at 0); ``yaw_balance`` (N = 0,
  the trim and limit points); the slip, motor torque / power and rack travel rows of the
  envelope problem;
* objective: maximise ``w_n N / N_REF + w_ay a_y - w_alloc sum_i (T_i / TORQUE_SCALE)^2``.
  A diagram point is a square system in SbW and SbTV (the objective then only chooses
  among nothing); on an axle-pair of motors whose front/rear split the rows leave free
  (a four-motor car at imposed dT on both axles) the least squared motor torque picks
  the split (w_alloc = 1: the allocation of least actuator effort, a stated control
  choice, the same on every point of a diagram).

Which input steers: ``road_wheel_angle`` (delta imposed; the front rack is free and its
actuator carries the force, SbW and combined) or ``torque_difference`` (the front axle's
dT imposed, the rack held only by the moments about the kingpin axes: SbTV). Every other
actuator is held where a driver or controller at rest would hold it: the other axle's
torque difference at zero, a rear rack steered by wire (or combined) at centre, a free
rear rack (rear SbTV) at its own equilibrium.

The derivatives are the diagram's own, along its grid lines: dN/dbeta at constant steering
input and dN/d(delta or dT) at constant beta, each with the lateral balance (and so r)
following, by the implicit-function theorem on the point's KKT system
(:meth:`sbtv.problem.declare.CompiledProblem.solution_sensitivity`); for a linear bicycle
model they are the closed forms of :func:`bicycle_derivatives`. They are reported at
straight running (beta = 0, steer 0) and at the limit: the trim point of largest a_y
(maximise a_y subject to N = 0, beta and the steering input free within the input's
limits).

The control-authority diagram (for an architecture with individually driven axles): at each
beta of the grid and the steering input at centre (delta = 0; SbTV: its rack free), the
largest and the smallest N over every torque difference the motors' torque and power
limits allow (maximise / minimise N, every individual axle's dT free): the yaw moment
torque vectoring can command at that slip, the quantity the thesis' torque-difference
demand draws on. Without drivability limits those points keep the ``off`` preset's guard
on the slips (:data:`sbtv.problem.qss.OFF_GUARD`), so a maximum cannot run a wheel into
the flat sliding range where its force has no slope.

Normalisation (Milliken): N / (m g l) against a_y / g, m the vehicle mass, l the
wheelbase. a_y is the vehicle frame's (across the chassis), as in the g-g envelopes.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sbtv.errors import ConfigError
from sbtv.model.architecture import Architecture
from sbtv.model.params import Vehicle
from sbtv.model.vehicle import QSSModel
from sbtv.problem.declare import CompiledProblem, Model, Solution
from sbtv.problem.qss import (
    _RESIDUAL_SCALE,
    TORQUE_SCALE,
    QSSProblem,
    QSSStructure,
    _drive_limits,
    _state_scale_bounds,
)
from sbtv.solvers import INF, available_solvers, second_solver
from sbtv.solvers.base import compile_parts, jit_enabled

LOG = logging.getLogger(__name__)

KINDS = ("constant_speed", "constant_radius")
"""The diagram kinds (Milliken ch. 8.2 and 8.3)."""
STEER_INPUTS = ("auto", "road_wheel_angle", "torque_difference")
"""What steers a diagram (module docstring); ``auto``: the road-wheel angle where the front
rack has an actuator (sbw, combined), the front torque difference where it is free
(sbtv)."""
YMD_SLIP = ("none", "drivable", "tight", "off")
"""Slip limits of the diagram points: ``none`` (the default: a diagram maps the tyres'
whole range, so no row bounds the slips) or a preset of :data:`sbtv.problem.qss.SLIP_PRESETS`."""
N_REF = 1.0e3
"""Yaw moment (N m) that weighs as much as 1 m/s^2 of a_y in the objective (scale only)."""
SPEED_BOUNDS = (0.5, 100.0)
"""Bounds of the speed variable (m/s): finite, only to keep a constant-radius iterate
physical (the QSS slips divide by the wheel speed)."""
ALLOCATION_WEIGHT = 1.0
"""w_alloc of a diagram point (module docstring)."""
MIN_GRID = 2
"""Fewest values of a diagram axis."""
MAX_GRID_POINTS = 10_000
"""Most grid points of one diagram (100 x 100; a 15 x 15 diagram takes 2-4 s): a larger
grid is refused before any work rather than left running for hours."""
HOMOTOPY_STEPS = 4
"""Steps in the path curvature that carry a constant-speed point onto a constant-radius
diagram's radius."""


def _axle_wheels(axle: str) -> tuple[int, int]:
    return (1, 2) if axle == "front" else (3, 4)


def build_ymd_problem(qm: QSSModel) -> CompiledProblem:
    """The yaw-moment-diagram NLP of the model ``qm``'s structure (module docstring)."""
    st = qm.structure
    m = Model("qss_ymd" + "".join(f"_{k}" for k, on in (
        ("rr", st.rear_rack), ("m4", st.second_motors), ("bbw", st.brake_by_wire)) if on)
        + "".join(f"_{axle[0]}{kind[:2]}" for axle, kind in
                  zip(("front", "rear"), st.kinematics, strict=True) if kind != "kingpin"))
    sc, lb, ub = _state_scale_bounds(qm.state_names)
    x = m.variable("state", len(qm.state_names), lb=lb, ub=ub, scale=sc,
                   labels=qm.state_names, unit=",".join(qm.state_units))
    u_names = qm.input_names
    u = m.variable("inputs", len(u_names),
                   lb=[0.0 if n.startswith("brake") else -INF for n in u_names], ub=INF,
                   scale=[TORQUE_SCALE if n.startswith("motor") else 3000.0 for n in u_names],
                   labels=u_names, unit=",".join(qm.input_units))
    v = m.variable("speed", 1, *SPEED_BOUNDS, scale=10.0, unit="m/s")
    p_veh = m.parameter("vehicle", len(qm.param_names), np.nan, labels=qm.param_names)
    mu = m.parameter("mu", 1, 1.0, "-")
    speed_des = m.parameter("speed_des", 1, 13.9, "m/s")
    curvature = m.parameter("curvature", 1, 0.02, "1/m")
    ax_des = m.parameter("ax_des", 1, 0.0, "m/s^2")
    beta_des = m.parameter("beta_des", 1, 0.0, "rad")
    delta_des = m.parameter("delta_des", 1, 0.0, "rad")
    w = m.parameter("weights", 3, (0.0, 0.0, ALLOCATION_WEIGHT), "-",
                    labels=["w_n", "w_ay", "w_alloc"])
    r, o = qm.function(x, u, ca.vertcat(v, mu), p_veh)
    out = {n: o[k] for k, n in enumerate(qm.output_names)}
    pv = {n: p_veh[k] for k, n in enumerate(qm.param_names)}
    yaw = qm.residual_names.index("chassis_yaw")
    lat = qm.residual_names.index("chassis_y")
    keep = [k for k in range(len(qm.residual_names)) if k not in (yaw, lat)]
    # the yaw row is the moment about the chassis frame's origin (the front axle, G lies
    # cog_x behind it); about G it gains cog_x times the lateral row, which is zero
    # wherever the lateral balance holds (every point but the linear derivatives')
    n_yaw = r[yaw] + pv["chassis.cog_x"] * r[lat]
    delta = 0.5 * (out["steer1"] + out["steer2"])
    state = {n: x[k] for k, n in enumerate(qm.state_names)}
    m.equal("residual", r[keep], 0.0, scale=_RESIDUAL_SCALE,
            labels=[qm.residual_names[k] for k in keep])
    with m.block("lateral_balance"):  # on at every point but the stability derivatives'
        m.equal("lateral_balance", r[lat], 0.0, scale=_RESIDUAL_SCALE, unit="N")
    r_des = m.parameter("yaw_rate_des", 1, 0.0, "rad/s")
    with m.block("yaw_rate_imposed"):
        m.equal("yaw_rate_imposed", state["yaw_rate"] - r_des, 0.0, scale=0.01,
                unit="rad/s")
    with m.block("speed_imposed"):
        m.equal("speed_imposed", v - speed_des, 0.0, scale=1.0, unit="m/s")
    with m.block("radius_imposed"):  # the path's curvature r / v = 1/R (steady beta)
        m.equal("radius_imposed", state["yaw_rate"] - curvature * v, 0.0, scale=0.01,
                unit="rad/s")
    frame = m.parameter("frame", 1, 1.0, "-", doc="1: a_t = v' imposed (steady speed "
                        "along the path, the diagram's default); 0: the vehicle frame's a_x "
                        "(along the chassis, as the steering characteristic)")
    with m.block("ax_imposed"):
        m.equal("ax", out["ax"] + frame * (out["a_tangential"] - out["ax"]) - ax_des, 0.0,
                unit="m/s^2")
    with m.block("beta_imposed"):
        m.equal("beta_imposed", state["sideslip"] - beta_des, 0.0, scale=0.01, unit="rad")
    with m.block("steer_imposed"):
        m.equal("steer_imposed", delta - delta_des, 0.0, scale=0.01, unit="rad")
    with m.block("yaw_balance"):
        m.equal("yaw_balance", n_yaw, 0.0, scale=_RESIDUAL_SCALE, unit="N m")
    wheels = st.motor_wheels()
    dts = {}
    for axle in ("front", "rear"):
        left, right = _axle_wheels(axle)
        if left in wheels:
            dt = out[f"wheel_torque{right}"] - out[f"wheel_torque{left}"]
            dts[axle] = dt
            des = m.parameter(f"dT_{axle}_des", 1, 0.0, "N m")
            with m.block(f"dT_{axle}"):
                m.equal(f"dT_{axle}", dt - des, 0.0, scale=100.0, unit="N m")
    m.subject_to("sx", ca.vertcat(*[out[f"sx{i}"] for i in (1, 2, 3, 4)]), -INF, INF,
                 scale=0.1, labels=[f"sx{i}" for i in (1, 2, 3, 4)])
    m.subject_to("sy", ca.vertcat(*[out[f"sy{i}"] for i in (1, 2, 3, 4)]), -INF, INF,
                 scale=0.1, labels=[f"sy{i}" for i in (1, 2, 3, 4)])
    first = [i for i, (_, g) in wheels.items() if g == "powertrain"]
    _drive_limits(m, pv, out, [u[0], u[1]], tuple(first))
    second = [n for n, g in wheels.values() if g == "second_motors"]
    ui = {n: u[k] for k, n in enumerate(u_names)}
    if second:
        _drive_limits(m, pv, out, [ui[n] for n in second],
                      tuple(i for i, (_, g) in wheels.items() if g == "second_motors"),
                      group="second_motors", suffix=f"_{st.second_axle}")
    rack = state["rack"]
    m.at_most("rack_travel", ca.vertcat(rack - pv["steering.rack_travel_max"],
                                        -rack - pv["steering.rack_travel_max"]), 0.0,
              scale=0.01, labels=["rack+", "rack-"], unit="m")
    if st.rear_rack:
        rr = state["rack_rear"]
        m.at_most("rack_travel_rear", ca.vertcat(rr - pv["rear_steering.rack_travel_max"],
                                                 -rr - pv["rear_steering.rack_travel_max"]),
                  0.0, scale=0.01, labels=["rack_rear+", "rack_rear-"], unit="m")
    m.output("yaw_moment", n_yaw)
    m.output("lateral_force", r[lat])
    m.output("ay", out["ay"])
    m.output("ax", out["ax"])
    m.output("road_wheel_angle", delta)
    m.output("speed", v)
    m.output("yaw_rate", state["yaw_rate"])
    m.output("sideslip", state["sideslip"])
    for axle, dt in dts.items():
        m.output(f"dT_{axle}", dt)
    effort = sum((ui[n] / TORQUE_SCALE) ** 2 for n in u_names if n.startswith("motor"))
    m.maximize(w[0] * n_yaw / N_REF + w[1] * out["ay"] - w[2] * effort, scale=10.0)
    return m.compile()


_PROBLEMS: dict[QSSStructure, CompiledProblem] = {}
_LOCK = threading.Lock()


def ymd_problem(prob: QSSProblem) -> CompiledProblem:
    """The compiled yaw-moment-diagram NLP of ``prob``'s structure (built and compiled on
    first use, once per process and structure; the compiled library is cached on disk like
    the envelope problem's, :mod:`sbtv.solvers.jit`)."""
    with _LOCK:
        cp = _PROBLEMS.get(prob.structure)
        if cp is None:
            cp = build_ymd_problem(prob.model)
            if jit_enabled():
                compile_parts([cp.nlp])
            _PROBLEMS[prob.structure] = cp
        return cp


# ---------------------------------------------------------------------- settings, results
@dataclass
class YMDSettings:
    """What one yaw-moment diagram computes (angles in rad, torques in N m, SI units)."""

    kind: str = "constant_speed"
    """:data:`KINDS`."""
    betas: tuple[float, ...] = tuple(np.deg2rad(np.linspace(-8.0, 8.0, 9)))
    """Body slip angles of the grid (rad)."""
    steers: tuple[float, ...] = tuple(np.deg2rad(np.linspace(-4.0, 4.0, 9)))
    """Steering inputs of the grid: road-wheel angles (rad) or torque differences (N m),
    as :attr:`steer_input` says."""
    steer_input: str = "auto"
    """:data:`STEER_INPUTS`."""
    radius: float = 50.0
    """Path radius of a constant-radius diagram (m)."""
    ax: float = 0.0
    """Imposed longitudinal acceleration (m/s^2)."""
    slip_limits: str = "none"
    """:data:`YMD_SLIP`."""
    frame: str = "velocity"
    """The frame of the imposed :attr:`ax`: ``velocity`` (a_t = v', the default: at a_t = 0
    the speed is steady, Milliken's constant-speed condition) or ``vehicle`` (a_x along
    the chassis, as the envelope and the steering characteristic impose it; at a body slip
    the speed then changes at v' = r v tan(beta))."""
    authority: bool = True
    """Compute the control-authority points where the architecture has individually driven
    axles."""
    solver: str = "ipopt"
    fallback_solver: str = "auto"
    """As :attr:`sbtv.problem.envelope.EnvelopeSettings.fallback_solver`."""

    def validate(self, src: str = "<ymd settings>") -> None:
        """Raise ConfigError on settings that cannot make a diagram."""
        if self.kind not in KINDS:
            raise ConfigError(src, "kind", f"one of {list(KINDS)}", self.kind)
        if self.steer_input not in STEER_INPUTS:
            raise ConfigError(src, "steer_input", f"one of {list(STEER_INPUTS)}",
                              self.steer_input)
        if self.slip_limits not in YMD_SLIP:
            raise ConfigError(src, "slip_limits", f"one of {list(YMD_SLIP)}",
                              self.slip_limits)
        for key, vals in (("betas", self.betas), ("steers", self.steers)):
            a = np.asarray(vals, float)
            if a.ndim != 1 or a.size < MIN_GRID or not np.all(np.isfinite(a)) \
                    or np.unique(a).size != a.size:
                raise ConfigError(src, key, f"at least {MIN_GRID} distinct finite values",
                                  vals)
        if len(self.betas) * len(self.steers) > MAX_GRID_POINTS:
            raise ConfigError(src, "betas", f"at most {MAX_GRID_POINTS} grid points (beta x "
                              "steer) a diagram", f"{len(self.betas)} x {len(self.steers)}")
        if np.max(np.abs(self.betas)) > np.deg2rad(25.0):
            raise ConfigError(src, "betas", "body slip angles within +-25 deg", self.betas)
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ConfigError(src, "radius", "a positive radius (m)", self.radius)
        if self.solver not in available_solvers():
            raise ConfigError(src, "solver", f"one of {available_solvers()}", self.solver)
        if self.fallback_solver not in ("none", "auto", *available_solvers()):
            raise ConfigError(src, "fallback_solver",
                              f"'none', 'auto' or one of {available_solvers()}",
                              self.fallback_solver)
        if self.frame not in ("velocity", "vehicle"):
            raise ConfigError(src, "frame", "velocity or vehicle", self.frame)
        if not np.isfinite(self.ax):
            raise ConfigError(src, "ax", "a finite acceleration (m/s^2)", self.ax)

    def steer_input_of(self, arch: Architecture) -> str:
        """The steering input for ``arch`` (``auto`` resolved; refused where the front axle
        has no such input)."""
        front = arch.steering("front")
        want = self.steer_input
        if want == "auto":
            want = "torque_difference" if front == "sbtv" else "road_wheel_angle"
        if want == "road_wheel_angle" and front not in ("sbw", "combined"):
            raise ConfigError("<ymd>", "steer_input", "torque_difference for an architecture "
                              f"whose front rack has no actuator ({arch.name}: front "
                              f"{front})", want)
        if want == "torque_difference" and (front == "fixed" or arch.drive("front")
                                            != "individual"):
            raise ConfigError("<ymd>", "steer_input", "road_wheel_angle for an architecture "
                              f"whose front torque difference does not steer ({arch.name})",
                              want)
        return want


POINT_KINDS = ("grid", "straight", "trim", "limit", "limit_point", "authority_max",
               "authority_min")
"""What a diagram point is: ``grid`` (a (beta, steer) grid point), ``straight`` (beta = 0,
steer 0: straight running, the derivatives' first place), ``trim`` (N = 0 at a grid
steering input, beta free), ``limit`` (the trim point of largest a_y), ``limit_point`` (the
limit's beta and steer with N free: the derivatives' second place), ``authority_max`` /
``authority_min`` (the largest / smallest N over the torque differences at a grid beta)."""


@dataclass
class YMDPoint:
    """One point of a yaw-moment diagram (SI units)."""

    kind: str
    beta: float
    """Imposed (or, trim and limit, found) body slip angle (rad)."""
    steer: float
    """Imposed (or found) steering input: road-wheel angle (rad) or torque difference (N m)."""
    success: bool
    status: str
    message: str
    solver: str
    iterations: int
    solve_time: float
    kkt_max: float
    values: dict[str, float]
    """The NLP's outputs (``yaw_moment``, ``ay``, ``ax``, ``road_wheel_angle``, ``speed``,
    ``yaw_rate``, ``sideslip``, ``dT_front`` / ``dT_rear``), NaN where not converged."""
    state: dict[str, float]
    inputs: dict[str, float]
    solution: Solution | None = field(default=None, repr=False)

    @property
    def yaw_moment(self) -> float:
        """N (N m); NaN for a point that did not converge (drawn as a gap)."""
        return self.values["yaw_moment"] if self.success else float("nan")

    @property
    def ay(self) -> float:
        """a_y (m/s^2); NaN for a point that did not converge."""
        return self.values["ay"] if self.success else float("nan")


DERIVATIVE_KEYS = ("dN_dbeta", "dN_dsteer", "day_dbeta", "day_dsteer")
"""The derivatives reported at straight running and at the limit (N m/rad, N m per steering
unit, m/s^2/rad, m/s^2 per steering unit)."""


LINEAR_KEYS = ("N_beta", "N_r", "N_steer", "Y_beta", "Y_r", "Y_steer")
"""Milliken's stability and control derivatives (N m/rad, N m s/rad, N m per steering
unit; N/rad, N s/rad, N per steering unit)."""


@dataclass
class YawMomentDiagram:
    """A computed yaw-moment diagram of one vehicle, architecture and operating point."""

    architecture: str
    kind: str
    steer_input: str
    speed: float
    """Speed of a constant-speed diagram (m/s; NaN for constant radius)."""
    radius: float
    """Radius of a constant-radius diagram (m; NaN for constant speed)."""
    mu: float
    mass: float
    wheelbase: float
    gravity: float
    betas: np.ndarray
    steers: np.ndarray
    grid: list[YMDPoint]
    """Row-major over (beta, steer)."""
    trims: list[YMDPoint]
    straight: YMDPoint
    limit: YMDPoint | None
    limit_point: YMDPoint | None
    authority: list[YMDPoint]
    derivatives: dict[str, float]
    """``<key>_straight`` and ``<key>_limit`` for :data:`DERIVATIVE_KEYS` (NaN where the
    point did not converge, with the reason in :attr:`reasons`)."""
    linear: dict[str, float] = field(default_factory=dict)
    """Milliken's derivatives at straight running (:data:`LINEAR_KEYS`,
    :meth:`YMDComputer.linear_derivatives`)."""
    reasons: list[str] = field(default_factory=list)
    wall_time: float = float("nan")

    @property
    def normaliser(self) -> float:
        """m g l (N m): Milliken's yaw-moment normalisation."""
        return self.mass * self.gravity * self.wheelbase

    def matrix(self, what: str = "yaw_moment") -> np.ndarray:
        """A (n_beta, n_steer) array of a grid value, NaN where the point did not converge."""
        vals = [p.values[what] if p.success else np.nan for p in self.grid]
        return np.array(vals, float).reshape(len(self.betas), len(self.steers))

    @property
    def points(self) -> list[YMDPoint]:
        """Every point: the grid, straight running, the trims, the limit and authority."""
        out = [*self.grid, self.straight, *self.trims]
        out += [p for p in (self.limit, self.limit_point) if p is not None]
        return out + self.authority

    @property
    def n_failed(self) -> int:
        """Grid points that did not converge (the gaps)."""
        return sum(not p.success for p in self.grid)

    @property
    def limit_ay(self) -> float:
        """The limit a_y on the trim line (m/s^2; NaN when the limit did not converge)."""
        return self.limit.ay if self.limit is not None else float("nan")

    def trim_ay(self) -> np.ndarray:
        """a_y of the trim point of each grid steering input (NaN where none converged)."""
        return np.array([p.ay for p in self.trims], float)


# ---------------------------------------------------------------------- computing
class YMDComputer:
    """Computes yaw-moment diagrams of one vehicle, architecture and friction."""

    def __init__(self, problem: QSSProblem, vehicle: Vehicle, mode: str | Architecture,
                 speed: float, mu: float, settings: YMDSettings) -> None:
        settings.validate()
        problem.check_vehicle(vehicle)
        self.prob = problem
        self.cp = ymd_problem(problem)
        self.veh = vehicle
        self.arch = problem.architecture(mode)
        self.s = settings
        self.speed = float(speed)
        self.mu = float(mu)
        self.steer_input = settings.steer_input_of(self.arch)
        model = problem.model
        self.state_names, self.input_names = model.state_names, model.input_names
        st = problem.structure.model
        self.driven = [a for a in ("front", "rear") if f"dT_{a}" in self.cp.blocks
                       and self.arch.drive(a) != "none"]
        self.individual = [a for a in self.driven if self.arch.drive(a) == "individual"]
        lo, hi = problem.input_bounds(vehicle, self.arch, "none")
        for k, n in enumerate(self.input_names):
            if n.startswith("brake_torque"):
                hi[k] = 0.0  # steady speed is held by the motors (module docstring)
        self._inputs = (lo, hi)
        slo, shi = problem.state_bounds(self.arch)
        if st.rear_rack and self.arch.steering("rear") in ("sbw", "combined"):
            k = self.state_names.index("rack_rear")
            slo[k] = shi[k] = 0.0
        self._state = (slo, shi)
        if settings.slip_limits == "none":
            self._slip = {"sx": (-INF, INF), "sy": (-INF, INF)}
        else:
            self._slip = problem.slip_bounds(vehicle, settings.slip_limits, mu)
        self._guard = problem.slip_bounds(vehicle, "off", mu) \
            if settings.slip_limits == "none" else self._slip
        # the diagram's own path row; straight running and the beta = 0 anchors are at the
        # case speed whatever the kind (_blocks(path="speed"))
        self._path = "radius" if settings.kind == "constant_radius" else "speed"
        self.fallback = second_solver(settings.solver, settings.fallback_solver)

    # ---------------------------------------------------------------- one point
    def _bounds(self, blocks: list[str], guard: bool = False) -> Any:
        var_b = {"inputs": (self._inputs[0].copy(), self._inputs[1].copy()),
                 "state": (self._state[0].copy(), self._state[1].copy())}
        con_b = dict(self._guard if guard else self._slip)
        return self.cp.bounds(blocks, var_b, con_b)

    def _blocks(self, beta: bool = True, steer: bool = True, yaw: bool = False,
                free_dt: bool = False, path: str | None = None) -> list[str]:
        out = ["radius_imposed" if (path or self._path) == "radius" else "speed_imposed",
               "ax_imposed", "lateral_balance"]
        if beta:
            out.append("beta_imposed")
        if yaw:
            out.append("yaw_balance")
        for axle in self.driven:
            is_input = axle == "front" and self.steer_input == "torque_difference"
            if free_dt and axle in self.individual:
                continue
            if is_input and not steer:
                continue
            out.append(f"dT_{axle}")
        if steer and self.steer_input == "road_wheel_angle":
            out.append("steer_imposed")
        return out

    def _params(self, beta: float, steer: float, weights: tuple[float, float, float],
                curvature: float | None = None) -> dict[str, Any]:
        """The point's parameters (``curvature``: the path's, default 1/R)."""
        out: dict[str, Any] = {
            "vehicle": self.prob.model.param_vector(self.veh), "mu": self.mu,
            "speed_des": self.speed,
            "curvature": 1.0 / self.s.radius if curvature is None else curvature,
            "ax_des": self.s.ax,
            "beta_des": beta, "delta_des": steer if self.steer_input == "road_wheel_angle"
            else 0.0, "weights": np.asarray(weights, float),
            "frame": 1.0 if self.s.frame == "velocity" else 0.0}
        for axle in self.driven:
            out[f"dT_{axle}_des"] = steer if (axle == "front" and self.steer_input
                                              == "torque_difference") else 0.0
        return out

    def solve(self, kind: str, beta: float, steer: float, start: YMDPoint | dict[str, Any],
              blocks: list[str], weights: tuple[float, float, float] = (
                  0.0, 0.0, ALLOCATION_WEIGHT), guard: bool = False,
              curvature: float | None = None) -> YMDPoint:
        """One diagram point from a start (a solved point, or initial values by name),
        with the fallback solver from the same start when the first does not converge
        (``curvature``: of a radius row, default 1/R)."""
        params = self._params(beta, steer, weights, curvature)
        bounds = self._bounds(blocks, guard)
        sol = None
        for name in dict.fromkeys([self.s.solver, self.fallback]):
            if name == "none":
                continue
            if isinstance(start, YMDPoint) and start.solution is not None:
                sol = self.cp.solve(start.solution, params, bounds, solver=name,
                                    duals=False)
            else:
                sol = self.cp.solve(start if isinstance(start, dict) else None, params,
                                    bounds, solver=name)
            if sol.success:
                break
        assert sol is not None
        return self._record(sol, kind, beta, steer)

    def _record(self, sol: Solution, kind: str, beta: float, steer: float) -> YMDPoint:
        res = sol.result
        ok = bool(np.all(np.isfinite(res.x)))
        vals = self.cp.outputs(res.x, sol.instance.p) if ok else {}
        values = {n: float(vals.get(n, np.nan)) for n in self.cp.output_names}
        if kind in ("trim", "limit"):  # found, not imposed
            beta = values["sideslip"]
            steer = values["road_wheel_angle"] if self.steer_input == "road_wheel_angle" \
                else values.get("dT_front", np.nan)
        return YMDPoint(kind=kind, beta=float(beta), steer=float(steer), success=res.success,
                        status=res.status.value, message=res.message, solver=res.solver,
                        iterations=res.iterations, solve_time=res.solve_time,
                        kkt_max=float(res.kkt.max()), values=values,
                        state=dict(zip(self.state_names, map(float, sol.x["state"]),
                                       strict=True)),
                        inputs=dict(zip(self.input_names, map(float, sol.x["inputs"]),
                                        strict=True)),
                        solution=sol)

    def derivatives(self, pt: YMDPoint) -> dict[str, float]:
        """dN/dbeta, dN/dsteer, da_y/dbeta, da_y/dsteer at a converged grid-kind point (N
        free, beta and the steering input imposed): implicit-function theorem."""
        nan = float("nan")
        if not pt.success or pt.solution is None:
            return dict.fromkeys(DERIVATIVE_KEYS, nan)
        steer_p = "delta_des" if self.steer_input == "road_wheel_angle" else "dT_front_des"
        idx = [self.cp.parameter_index("beta_des"), self.cp.parameter_index(steer_p)]
        d = self.cp.solution_sensitivity(pt.solution, idx)
        return {"dN_dbeta": float(d["yaw_moment"][0]), "dN_dsteer": float(d["yaw_moment"][1]),
                "day_dbeta": float(d["ay"][0]), "day_dsteer": float(d["ay"][1])}

    def linear_derivatives(self, straight: YMDPoint) -> dict[str, float]:
        """Milliken's stability and control derivatives at straight running: the partial
        derivatives of N and of the lateral force residual Y (applied lateral force minus
        m a_y) in beta, r and the steering input, each with the others held (the lateral
        balance left free, r imposed), by the implicit-function theorem. Y_r holds the
        steady turn's inertia -m v cos(beta) besides the tyres' derivative."""
        nan = float("nan")
        keys = [f"{q}_{x}" for q in ("N", "Y") for x in ("beta", "r", "steer")]
        if not straight.success:
            return dict.fromkeys(keys, nan)
        blocks = [b for b in self._blocks(path="speed")  # straight running: case speed
                  if b != "lateral_balance"] + ["yaw_rate_imposed"]
        pt = self.solve("straight", 0.0, 0.0, straight, blocks)
        if not pt.success or pt.solution is None:
            return dict.fromkeys(keys, nan)
        steer_p = "delta_des" if self.steer_input == "road_wheel_angle" else "dT_front_des"
        idx = [self.cp.parameter_index(n) for n in ("beta_des", "yaw_rate_des", steer_p)]
        d = self.cp.solution_sensitivity(pt.solution, idx)
        out = {}
        for q, name in (("N", "yaw_moment"), ("Y", "lateral_force")):
            for k, x in enumerate(("beta", "r", "steer")):
                out[f"{q}_{x}"] = float(d[name][k])
        return out

    # ---------------------------------------------------------------- the diagram
    def seed(self) -> YMDPoint:
        """Straight running (beta = 0, steer 0) at the case speed, from the straight-line
        equilibrium (also the straight-running point of a constant-radius diagram, which
        has none of its own)."""
        from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings, _as_full_init

        comp = EnvelopeComputer(self.prob, self.veh, self.arch, self.speed, self.mu, "off",
                                EnvelopeSettings(solver=self.s.solver, stability=False))
        eq = comp.solve_straight(0.0, None, "equilibrium", brake_free=False)
        init = _as_full_init(eq, self.prob.model)
        init["speed"] = self.speed
        return self.solve("straight", 0.0, 0.0, init, self._blocks(path="speed"))

    def to_radius(self, pt: YMDPoint, steer: float) -> YMDPoint:
        """A constant-speed point at beta = 0 carried onto the diagram's radius: a homotopy
        in the path curvature from the point's own r / v to 1/R in
        :data:`HOMOTOPY_STEPS` steps, the speed free (the last step's result, failed or
        not)."""
        k1 = 1.0 / self.s.radius
        k0 = pt.values["yaw_rate"] / pt.values["speed"] if pt.success else k1
        cur = pt
        for t in np.linspace(0.0, 1.0, HOMOTOPY_STEPS + 1)[1:]:
            cur = self.solve("grid", 0.0, steer, cur, self._blocks(),
                             curvature=k0 + t * (k1 - k0))
            if not cur.success:
                break
        return cur

    def run(self) -> YawMomentDiagram:
        """The whole diagram (module docstring): the grid by continuation from straight
        running, outward along beta = 0 in the steering input, then outward in beta along
        each steering line; the trims, the limit, the derivatives and the authority."""
        t0 = time.perf_counter()
        betas = np.sort(np.asarray(self.s.betas, float))
        steers = np.sort(np.asarray(self.s.steers, float))
        reasons: list[str] = []
        straight = self.seed()
        grid: dict[tuple[int, int], YMDPoint] = {}
        anchors: dict[int, YMDPoint] = {}
        at_speed = self._blocks(path="speed")  # the beta = 0 line at the case speed
        for j in _outward(steers):
            near = _nearest_solved(anchors, j)
            start = near or straight
            pt = self.solve("grid", 0.0, float(steers[j]), start, at_speed)
            if not pt.success and start is not straight:
                pt = self.solve("grid", 0.0, float(steers[j]), straight, at_speed)
            anchors[j] = pt
        blocks = self._blocks()
        if self._path == "radius":  # then onto R
            onto: dict[int, YMDPoint] = {}
            for j in _outward(steers):
                pt = self.to_radius(anchors[j], float(steers[j]))
                near = _nearest_solved(onto, j)
                if not pt.success and near:  # from the nearest line already on R
                    pt = self.solve("grid", 0.0, float(steers[j]), near, blocks)
                onto[j] = pt
            anchors = onto
        for j in range(steers.size):
            for i in _outward(betas):
                b = float(betas[i])
                if b == 0.0:
                    grid[i, j] = anchors[j]
                    continue
                # from the nearest converged point inward on this line (its anchor at the
                # latest), then the same beta's on the line before: two starts, as the
                # outward march past the feasible edge would otherwise pay every start
                # for each point beyond it
                step = -1 if b > 0 else 1
                inward = [grid[k, j] for k in range(i + step, -1 if b > 0 else betas.size,
                                                    step)
                          if (k, j) in grid and grid[k, j].success and betas[k] * b > 0]
                prev = inward[0] if inward else anchors[j]
                cands = [q for q in (prev, grid.get((i, j - 1))) if q is not None and q.success]
                got: YMDPoint | None = None
                for q in _unique(cands):
                    got = self.solve("grid", b, float(steers[j]), q, blocks)
                    if got.success:
                        break
                if got is None:
                    got = self.solve("grid", b, float(steers[j]), straight, blocks)
                grid[i, j] = got
        # trims: N = 0 on each steering line, from its point of least |N|
        trims = []
        for j in range(steers.size):
            line = [grid[i, j] for i in range(betas.size) if grid[i, j].success]
            start = min(line, key=lambda q: abs(q.values["yaw_moment"])) if line else straight
            trims.append(self.solve("trim", 0.0, float(steers[j]), start,
                                    self._blocks(beta=False, yaw=True)))
        # the limit: the trim point of largest a_y
        ok_trims = [q for q in trims if q.success]
        limit = limit_point = None
        if ok_trims:
            start = max(ok_trims, key=lambda q: q.values["ay"])
            limit = self.solve("limit", 0.0, 0.0, start,
                               self._blocks(beta=False, steer=False, yaw=True),
                               weights=(0.0, 1.0, 0.0))
            if limit.success:
                limit_point = self.solve("limit_point", limit.beta, limit.steer, limit,
                                         blocks)
            else:
                reasons.append(f"the limit did not converge: {limit.status} "
                               f"({limit.message})")
        else:
            reasons.append("no trim point converged, so the limit was not computed")
        at_limit = self.derivatives(limit_point) if limit_point is not None else \
            dict.fromkeys(DERIVATIVE_KEYS, float("nan"))  # NaN too where it did not converge
        der = {f"{k}_straight": v for k, v in self.derivatives(straight).items()}
        der.update({f"{k}_limit": v for k, v in at_limit.items()})
        if not straight.success:
            reasons.append(f"straight running did not converge: {straight.status}")
        linear = self.linear_derivatives(straight)
        authority = self.authority(betas, steers, grid) if self.s.authority else []
        return YawMomentDiagram(
            architecture=self.arch.name, kind=self.s.kind, steer_input=self.steer_input,
            speed=self.speed if self.s.kind == "constant_speed" else float("nan"),
            radius=self.s.radius if self.s.kind == "constant_radius" else float("nan"),
            mu=self.mu, mass=float(self.veh.chassis.total_mass),
            wheelbase=float(self.veh.wheelbase), gravity=float(self.veh.gravity),
            betas=betas, steers=steers,
            grid=[grid[i, j] for i in range(betas.size) for j in range(steers.size)],
            trims=trims, straight=straight, limit=limit, limit_point=limit_point,
            authority=authority, derivatives=der, linear=linear, reasons=reasons,
            wall_time=time.perf_counter() - t0)

    def authority(self, betas: np.ndarray, steers: np.ndarray,
                  grid: dict[tuple[int, int], YMDPoint]) -> list[YMDPoint]:
        """The control-authority points (module docstring): at each beta, the largest and
        the smallest N over the individually driven axles' torque differences, the
        steering input at centre (empty without an individually driven axle)."""
        if not self.individual:
            return []
        j0 = int(np.argmin(np.abs(steers)))
        blocks = self._blocks(free_dt=True, steer=self.steer_input == "road_wheel_angle")
        out = []
        for i in range(betas.size):
            start = grid[i, j0]
            for kind, w in (("authority_max", 1.0), ("authority_min", -1.0)):
                starts = [q for q in (start, grid.get((i, 0)), grid.get((i, steers.size - 1)))
                          if q is not None and q.success] or [start]
                best = None
                for q in _unique(starts):
                    pt = self.solve(kind, float(betas[i]), 0.0, q, blocks,
                                    weights=(w, 0.0, 0.0), guard=True)
                    if pt.success and (best is None or not best.success
                                       or w * pt.values["yaw_moment"]
                                       > w * best.values["yaw_moment"]):
                        best = pt
                    elif best is None:
                        best = pt
                assert best is not None
                out.append(best)
        return out


def _nearest_solved(done: dict[int, YMDPoint], j: int) -> YMDPoint | None:
    """The converged point of ``done`` (by steering index) nearest to index ``j``, or
    None."""
    near = [done[k] for k in sorted(done, key=lambda k: abs(k - j)) if done[k].success]
    return near[0] if near else None


def _unique(points: list[YMDPoint]) -> list[YMDPoint]:
    """``points`` without repeats (by identity), in order."""
    seen: set[int] = set()
    return [p for p in points if not (id(p) in seen or seen.add(id(p)))]  # type: ignore[func-returns-value]


def _outward(values: np.ndarray) -> list[int]:
    """Indices of sorted ``values`` ordered outward from the one nearest zero (the positive
    side first at equal distance), each side in order."""
    j0 = int(np.argmin(np.abs(values)))
    up = list(range(j0, values.size))
    down = list(range(j0 - 1, -1, -1))
    out = []
    for k in range(max(len(up), len(down))):
        if k < len(up):
            out.append(up[k])
        if k < len(down):
            out.append(down[k])
    return out


def bicycle_derivatives(cf: float, cr: float, a: float, b: float, mass: float, speed: float,
                        trail_front: float = 0.0, trail_rear: float = 0.0
                        ) -> dict[str, float]:
    """The constant-speed diagram's derivatives of the linear single-track model at beta = 0,
    delta = 0 (Milliken ch. 8): axle cornering stiffnesses ``cf``, ``cr`` (N/rad, both
    wheels), CoG to front and rear axle ``a``, ``b`` (m), mass (kg), speed (m/s).

    Slip angles alpha_f = beta + a r / v - delta, alpha_r = beta - b r / v, forces
    F = -C alpha (ISO 8855). The lateral balance m v r = F_f + F_r gives
    r = (C_f delta - (C_f + C_r) beta) / (m v + (a C_f - b C_r) / v); N = a F_f - b F_r.
    The tyres' pneumatic trails ``trail_front``, ``trail_rear`` (m) move each axle's force
    behind its contact point (the aligning torque -n F_y): N = (a - n_f) F_f - (b + n_r) F_r.
    Returns dN/dbeta, dN/ddelta (N m/rad) and da_y/dbeta, da_y/ddelta (m/s^2/rad), a_y = r v,
    each along its grid line (the other input held, r following), and Milliken's partial
    derivatives N_beta, N_r, N_steer (r or beta held, the lateral balance open).
    """
    den = mass * speed + (a * cf - b * cr) / speed
    dr_db, dr_dd = -(cf + cr) / den, cf / den
    la, lb = a - trail_front, b + trail_rear
    # N = la F_f - lb F_r = -la C_f (beta + a r/v - delta) + lb C_r (beta - b r/v)
    n_beta, n_r, n_delta = -la * cf + lb * cr, -(la * a * cf + lb * b * cr) / speed, la * cf
    return {"dN_dbeta": n_beta + n_r * dr_db, "dN_dsteer": n_delta + n_r * dr_dd,
            "day_dbeta": speed * dr_db, "day_dsteer": speed * dr_dd,
            "N_beta": n_beta, "N_r": n_r, "N_steer": n_delta}
