"""Performance envelope (thesis 5.4-5.5) and performance index (eq. 4.1).

Order of computation:

1. straight-line equilibrium at v_des (square system, free rolling at a_x = 0);
2. characteristic points: a_x,max and a_x,min on the straight-line reduction
   (a_y = 0, thesis 5.4.2), a_y at a_x = 0 (5.4.3) and the absolute a_y,max with a_x
   free (5.4.1), both on the full model, continued from the equilibrium;
3. ``n_initial`` equidistant a_x points between the limits, solved outward from
   a_x = 0, each warm-started (primal and multipliers) from its nearest solved
   neighbour;
4. adaptive refinement (5.5) in normalised arc length, splitting the segment whose
   squared length times turning angle (its trapezoid error) is largest (bends and
   kinks where a limit switches on); steep segments near the a_x ends are split at
   imposed a_y with a_x maximised or minimised (:meth:`EnvelopeComputer._refine`).

A point that fails is retried from its second-nearest neighbour, then by a
homotopy in the imposed a_x (or a_y) from the nearest one; if it still fails it is
kept with its solver status (never dropped, never interpolated) and PI is flagged incomplete.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sbtv.conventions import FRAMES, RACK_FRICTION, REQUIREMENTS
from sbtv.model.architecture import RACKS, Architecture
from sbtv.model.params import Vehicle
from sbtv.model.stability import PointStability, analyser_for
from sbtv.model.vehicle import StraightLineModel
from sbtv.problem.declare import Bounds, Solution
from sbtv.problem.qss import ENVELOPE_WEIGHTS, SELF_CENTRING_MARGIN, QSSProblem, SlipLimits
from sbtv.solvers import INF

CRITERION_NAMES = {
    **{f"sx{i}": f"s_x{i}" for i in range(1, 5)},
    **{f"sy{i}": f"s_y{i}" for i in range(1, 5)},
    "TL": "T", "TR": "T", "TL_regen": "T", "TR_regen": "T",
    "PL": "P", "PR": "P", "PL_regen": "P", "PR_regen": "P",
    "rack+": "rack", "rack-": "rack", "F_rack": "F_rack",
    **{f"{k}{s}_{a}{r}": k for k in ("T", "P") for s in ("L", "R") for a in ("front", "rear")
       for r in ("", "_regen")},
    "rack_rear+": "rack_rear", "rack_rear-": "rack_rear", "F_rack_rear": "F_rack_rear",
    **{f"brake_torque{i}": "B" for i in range(1, 5)},
}
"""Active-row labels -> border criteria as named in the thesis figures (5.6, 5.7, 7.1)."""

def stability_loops(arch: Architecture) -> tuple[str, ...]:
    """How the racks are treated in a point's stability (:mod:`sbtv.model.stability`):
    ``held`` (every rack held by its actuator or linkage: SbW) when no axle is steered by
    the torque difference, else ``open`` (the free racks of ``sbtv``/``combined`` axles with
    dT held, the others held: SbTV, combined) and ``closed`` (the stated dT loop on each
    free rack's position; the issue's definition, thesis ch. 9)."""
    return ("open", "closed") if arch.free_racks else ("held",)

MIN_AREA_POINTS = 3
"""Fewest converged points an envelope area is computed from (two are one trapezoid: the
straight-line end and a single corner say nothing of the curve between)."""
HOMOTOPY_STEPS = 4
"""Sub-steps in a_x of the retry homotopy from the nearest solved neighbour."""


@dataclass
class EnvelopeSettings:
    """Settings of the envelope algorithm (thesis 5.5)."""

    n_initial: int = 9
    """Equidistant a_x points between the limits (thesis: 'a fixed amount')."""
    max_points: int = 41
    """Upper limit of envelope points including the characteristic points. With 9 initial
    points, 41 keep PI and PI_acc within 0.17 % of a 300-point adaptive reference on the
    default vehicle (3 modes x 50/100 km/h x mu 1/0.33; ``benchmarks/envelope.py``)."""
    refine_tol: float = 1e-5
    """No refinement of a segment whose score (squared normalised length times turning
    angle, of the order of its area error relative to the a_x range times a_y,max; see
    :meth:`EnvelopeComputer._refine`) is below this (-)."""
    min_spacing: float = 0.02
    """No split closer than this to a neighbour, in a_x or (at the ends) a_y (m/s^2)."""
    accelerating_only: bool = False
    """Only the a_x >= 0 side, as thesis chapter 8 does."""
    solver: str = "ipopt"
    """NLP solver name (see :func:`sbtv.solvers.available_solvers`)."""
    fallback_solver: str = "auto"
    """A second solver for an envelope point that ``solver`` failed after its retries
    (``none``: no second try; ignored when it is ``solver``; ``auto``: the other family,
    sqp-daqp after IPOPT and IPOPT after any other solver): started from the nearest solved
    neighbour, then the second, then the homotopy (the first solver's retries), its result
    verified like any (KKT residuals recomputed) and recorded with its solver. IPOPT
    reports local infeasibility at points the SQP solves (one of the two points
    studies/hardpoints/steering_geometry_scan.toml lost; the other neither solves), and the
    SQP's elastic mode stops at local minimisers of the violation from starts IPOPT's
    restoration leaves (the braking points of combined envelopes without slip limits: over
    benchmarks/envelope.py's 12 envelopes the SQP alone fails 13 points, with IPOPT after
    it 4, IPOPT alone 3); a solver comparison sets ``none``."""
    solver_options: dict[str, Any] = field(default_factory=dict)
    stability: bool = True
    """Linearise every point's equations of motion (:mod:`sbtv.model.stability`, ~1 ms a
    point): SbW with the rack held, SbTV and combined with it free (dT held) and in the
    stated dT loop on rack position (:class:`sbtv.model.stability.RackFeedback`)."""
    require: str = "none"
    """What an envelope point must be besides feasible (:data:`REQUIREMENTS`):
    ``self_centring`` adds dQ_u/du <= -``self_centring_margin`` to every SbTV and combined
    point's NLP (the frozen rack stiffness of the free rack; SbW's rack is held by its
    actuator), so the optimum cannot buy PI with a rack that steers itself in;
    ``stable`` rejects a converged point whose linearised motion is unstable in its
    mode's first loop (SbW: rack held; SbTV, combined: rack free, dT held), recorded with
    success false and status ``unstable``, never dropped."""
    self_centring_margin: float = SELF_CENTRING_MARGIN
    """k (N/m) of ``require = "self_centring"``."""
    multistart: bool = True
    """Solve a point again from other starts where its neighbours disagree (a dent below
    their chord or a rack of another sign: :meth:`EnvelopeComputer._multistart`), keeping
    the best verified optimum; counted in :attr:`Envelope.multistart`."""
    rack_friction: str = "none"
    """How the rack's static friction band ``steering.rack_friction_max`` enters a point
    (:data:`sbtv.conventions.RACK_FRICTION`). ``none``, the nominal: a stationary rack's
    static friction takes any value in its band, its sign set by the history (which way
    the rack last moved), so a steering system cannot count on it to hold a corner, and a
    rating must not gain from it. ``opposing`` (the front rack's friction resists the steer
    into the turn: what the torque difference must overcome on turn-in) and ``assisting``
    (any force in the band at the optimiser's choice, the pre-0.2 model) bracket the
    nominal (docs/stability.md)."""
    frame: str = "vehicle"
    """Frame of the envelope's a_x and a_y (:data:`sbtv.conventions.FRAMES`): ``vehicle``
    (along and across the chassis heading, thesis ch. 5) or ``velocity`` (a_t = v' along
    the path, a_n = r v across it). A front-steered car's side slip is a few degrees, so
    the two nearly agree; a rear-steered one can crab (-6 deg at the all-in architecture's
    a_x,max end at 100 km/h), and its vehicle-frame a_x then holds part of the centripetal
    acceleration (-r v sin beta): 4.03 against the power limit's 3.83 m/s^2 there
    (docs/architectures.md). The steering characteristic is always in the vehicle frame."""

    @property
    def second_solver(self) -> str:
        """The fallback solver :attr:`fallback_solver` names (``auto`` resolved:
        :func:`sbtv.solvers.second_solver`)."""
        from sbtv.solvers import second_solver

        return second_solver(self.solver, self.fallback_solver)

    def validate(self) -> None:
        """Raise ConfigError on inconsistent settings."""
        from sbtv.errors import ConfigError

        if self.n_initial < 1:
            raise ConfigError("<envelope settings>", "n_initial", "an integer >= 1",
                              self.n_initial)
        if self.max_points < self.n_initial + 5:
            raise ConfigError("<envelope settings>", "max_points",
                              f"at least n_initial + 5 = {self.n_initial + 5}", self.max_points)
        if self.min_spacing <= 0 or self.refine_tol <= 0:
            raise ConfigError("<envelope settings>", "min_spacing/refine_tol",
                              "positive values")
        if self.require not in REQUIREMENTS:
            raise ConfigError("<envelope settings>", "require", f"one of {list(REQUIREMENTS)}",
                              self.require)
        if self.require == "stable" and not self.stability:
            raise ConfigError("<envelope settings>", "stability",
                              "true when require = 'stable' (stability decides the points)",
                              self.stability)
        if self.rack_friction not in RACK_FRICTION:
            raise ConfigError("<envelope settings>", "rack_friction",
                              f"one of {list(RACK_FRICTION)}", self.rack_friction)
        if self.fallback_solver not in ("none", "auto"):
            from sbtv.solvers import available_solvers

            if self.fallback_solver not in available_solvers():
                raise ConfigError("<envelope settings>", "fallback_solver",
                                  f"'none', 'auto' or one of {available_solvers()}",
                                  self.fallback_solver)
        if self.frame not in FRAMES:
            raise ConfigError("<envelope settings>", "frame", f"one of {list(FRAMES)}",
                              self.frame)
        if not (self.self_centring_margin >= 0 and np.isfinite(self.self_centring_margin)):
            raise ConfigError("<envelope settings>", "self_centring_margin",
                              "a finite stiffness >= 0 (N/m)", self.self_centring_margin)


@dataclass(frozen=True)
class FullPoint:
    """What a full-model point solves (its NLP instance is built from this, the vehicle
    and the operating point): maximise ``weights`` . (a_y, a_x, -rack term) with a_x
    imposed at ``ax_target`` (None: free), a_y at ``ay_target`` (None: free), the rack
    at ``rack`` (None: free); ``left_hand`` keeps the a_y >= 0 row, ``brake`` False holds
    the brake torque at zero."""

    ax_target: float | None
    ay_target: float | None = None
    rack: float | None = None
    weights: tuple[float, float, float] = ENVELOPE_WEIGHTS
    left_hand: bool = True
    brake: bool = True
    hold_tv: bool = False
    """Hold the torque-vectoring yaw moment at zero: equal torques on every individually
    driven axle the torque difference does not steer (a steering point of a redundant
    architecture, :data:`sbtv.problem.steering.TV_YAW`)."""

    @property
    def turn(self) -> float:
        """Which way the point turns: +1 left (an envelope point, a_y >= 0), -1 right, 0
        straight (a steering point at imposed a_y = 0)."""
        return 1.0 if self.ay_target is None else float(np.sign(self.ay_target))

    @property
    def bounds_key(self) -> tuple[Any, ...]:
        """What the bounds depend on (points with equal keys have equal bounds)."""
        return ("full", self.ax_target is None, self.rack, self.ay_target is not None,
                self.left_hand, self.brake, self.turn, self.hold_tv)


@dataclass(frozen=True)
class StraightPoint:
    """A straight-line point (thesis 5.4.2): ``weight`` +1 maximises a_x, -1 minimises
    it, 0 is the equilibrium at imposed a_x = 0; ``brake_free`` False holds the brake
    torque at zero."""

    weight: float
    brake_free: bool = True

    @property
    def bounds_key(self) -> tuple[Any, ...]:
        """What the bounds depend on."""
        return ("straight", self.weight, self.brake_free)


PointSpec = FullPoint | StraightPoint
"""The typed recipe of an envelope or steering point."""


@dataclass
class PointResult:
    """One envelope (or steering-characteristic) point."""

    kind: str
    """``ax_min``, ``ax_max``, ``ay_at_ax0``, ``ay_max``, ``grid``, ``refined``, ``steering``."""
    ax_target: float | None
    ax: float
    ay: float
    success: bool
    status: str
    termination: str
    message: str
    solver: str
    iterations: int
    solve_time: float
    kkt_max: float
    attempts: int
    state: dict[str, float]
    inputs: dict[str, float]
    outputs: dict[str, float]
    border: list[str]
    active_rows: list[str]
    spec: PointSpec
    """What was solved (:class:`FullPoint` or :class:`StraightPoint`)."""
    solution: Solution = field(repr=False)
    """The solve as read back by name, with the NLP instance it solved (lets the
    sensitivities differentiate it and the solver comparison re-solve it)."""
    ay_target: float | None = None
    """Imposed a_y (m/s^2) of an end-cap envelope point or a steering point, else None."""
    stability: PointStability | None = None
    """The point's linearised stability (the first of :func:`stability_loops`);
    None when not computed (``EnvelopeSettings.stability`` off)."""
    stability_closed: PointStability | None = None
    """SbTV and combined: the same with the stated dT loop on rack position closed."""
    mesh: tuple[Any, ...] = ()
    """How the imposed value was chosen (the exact sensitivities follow it): ``("grid",
    t, i_lo, i_hi)``: a_x = lo + t (hi - lo) with lo, hi the a_x of points i_lo, i_hi
    (i_lo None: lo = 0); ``("mid", i, j)``: the mean of points i and j's a_x (or a_y at
    imposed a_y); empty: a characteristic point or a fixed value."""

    @property
    def full_model(self) -> bool:
        """True for a point of the full model (False: the straight-line reduction)."""
        return isinstance(self.spec, FullPoint)

    @property
    def x_scaled(self) -> np.ndarray:
        """The NLP's (scaled) primal solution."""
        return self.solution.result.x

    @property
    def lam_g(self) -> np.ndarray:
        """Constraint multipliers (scaled, CasADi signs)."""
        return self.solution.result.lam_g

    @property
    def lam_x(self) -> np.ndarray:
        """Variable-bound multipliers (scaled, CasADi signs)."""
        return self.solution.result.lam_x

    @property
    def torque_difference(self) -> float:
        """Drive-torque difference at the wheels, right minus left (N m)."""
        return self.outputs.get("wheel_torque2", 0.0) - self.outputs.get("wheel_torque1", 0.0)


@dataclass
class Envelope:
    """A computed performance envelope."""

    mode: str
    """The architecture's name (a thesis mode: ``sbw``, ``sbtv``, ``combined``)."""
    speed: float
    mu: float
    slip_limits: SlipLimits
    settings: EnvelopeSettings
    points: list[PointResult]
    build_time: float
    wall_time: float
    vehicle_name: str
    vehicle: Vehicle | None = field(default=None, repr=False)
    """The vehicle as computed (the exact sensitivities rebuild its bounds)."""
    architecture: Architecture | None = None
    """The actuator architecture computed (None: the thesis mode ``mode``)."""
    multistart: dict[str, float] = field(default_factory=dict)
    """What the multi-start did: points ``checked``, ``improved``, ``largest_gain`` in a_y
    (m/s^2) (:meth:`EnvelopeComputer._multistart`)."""

    @property
    def solved(self) -> list[PointResult]:
        """Successful points sorted by a_x."""
        return sorted([p for p in self.points if p.success], key=lambda p: p.ax)

    @property
    def failed(self) -> list[PointResult]:
        """Points that did not converge (kept with their status)."""
        return [p for p in self.points if not p.success]

    @property
    def complete(self) -> bool:
        """True when every point converged."""
        return not self.failed

    def _point(self, kind: str) -> PointResult | None:
        return next((p for p in self.points if p.kind == kind), None)

    @property
    def ax_min(self) -> float:
        """Largest deceleration (m/s^2, negative); nan if not computed."""
        p = self._point("ax_min")
        return p.ax if p and p.success else float("nan")

    @property
    def ax_max(self) -> float:
        """Largest acceleration (m/s^2)."""
        p = self._point("ax_max")
        return p.ax if p and p.success else float("nan")

    @property
    def ay_max(self) -> float:
        """Absolute largest lateral acceleration (m/s^2)."""
        p = self._point("ay_max")
        return p.ay if p and p.success else float("nan")

    @property
    def ay_at_ax0(self) -> float:
        """Largest steady-state lateral acceleration at a_x = 0 (m/s^2)."""
        p = self._point("ay_at_ax0")
        return p.ay if p and p.success else float("nan")

    def pi_reason(self, accelerating: bool = False) -> str:
        """Why PI (``accelerating``: PI_acc) cannot be computed, or "" when it can.

        The rule: the area needs the envelope's ends on its side (a_x,max, and a_x,min for
        PI; a_y at a_x = 0 for PI_acc, whose side starts there) converged and at least
        :data:`MIN_AREA_POINTS` converged points on that side. A PI over an envelope with
        failed points in between is computed over the converged ones, and the case says
        so (status ``partial``)."""
        if not accelerating and self.settings.accelerating_only:
            return "the envelope was computed for a_x >= 0 only"
        ends = ["ax_max", "ay_at_ax0"] if accelerating else ["ax_min", "ax_max"]
        bad = [k for k in ends if not ((p := self._point(k)) is not None and p.success)]
        if bad:
            return f"the envelope's {', '.join(bad)} point did not converge"
        n = len([p for p in self.solved if not accelerating or p.ax >= -1e-9])
        if n < MIN_AREA_POINTS:
            return f"only {n} converged points (an area needs {MIN_AREA_POINTS})"
        return ""

    @property
    def pi(self) -> float:
        """Performance index PI = integral of a_y over a_x (eq. 4.1), (m/s^2)^2; NaN when it
        cannot be computed (:meth:`pi_reason`)."""
        if self.pi_reason():
            return float("nan")
        pts = self.solved
        return envelope_area([p.ax for p in pts], [p.ay for p in pts])

    @property
    def pi_acc(self) -> float:
        """PI over the accelerating side a_x >= 0 only, (m/s^2)^2; NaN when it cannot be
        computed (:meth:`pi_reason`)."""
        if self.pi_reason(accelerating=True):
            return float("nan")
        pts = [p for p in self.solved if p.ax >= -1e-9]
        return envelope_area([max(p.ax, 0.0) for p in pts], [p.ay for p in pts])

    def border_criteria(self) -> list[tuple[float, float, list[str]]]:
        """(a_x, a_y, criteria) of every solved point."""
        return [(p.ax, p.ay, p.border) for p in self.solved]

    def plot(self, path: str | None = None, ax: Any = None, label: str | None = None) -> Any:
        """g-g plot with each point marked by its border criterion (see sbtv.report)."""
        from sbtv.problem.plotting import plot_envelope

        return plot_envelope(self, path=path, ax=ax, label=label)


def envelope_area(ax: list[float] | np.ndarray, ay: list[float] | np.ndarray) -> float:
    """Area under a_y(a_x) by the trapezoidal rule over points sorted by a_x (eq. 4.1); NaN
    for fewer than two points (no area can be computed, which is not an area of zero)."""
    a = np.asarray(ax, float)
    b = np.asarray(ay, float)
    if a.size < 2:
        return float("nan")
    order = np.argsort(a)
    a, b = a[order], b[order]
    return float(np.sum(0.5 * (b[1:] + b[:-1]) * np.diff(a)))


class EnvelopeComputer:
    """Runs the envelope algorithm for one vehicle, mode and operating point."""

    def __init__(self, problem: QSSProblem, vehicle: Vehicle, mode: str | Architecture,
                 speed: float, mu: float, slip: SlipLimits, settings: EnvelopeSettings,
                 hold: dict[str, float] | None = None, extra_blocks: tuple[str, ...] = ()
                 ) -> None:
        """``hold``: state or input names of the full problem held at a value (a held rack
        gets a free force: a fixed linkage; e.g. ``{"rack_rear": 0.0,
        "motor_torque_left_rear": 0.0, ...}`` reduces an architecture to a smaller one);
        ``extra_blocks``: blocks switched on besides the architecture's (e.g.
        ``brake_balance``, in the straight-line problem too where it has the block)."""
        settings.validate()
        problem.check_vehicle(vehicle)
        self.prob = problem
        self.veh = vehicle
        self.arch = problem.architecture(mode)
        self.mode = self.arch.name
        self.frame = 1.0 if settings.frame == "velocity" else 0.0
        self.speed = speed
        self.mu = mu
        self.slip = slip
        self.s = settings
        self.full = problem.full
        self.points: list[PointResult] = []
        self.multistart: dict[str, float] = {"checked": 0, "improved": 0, "largest_gain": 0.0}
        """What the multi-start did (:meth:`_multistart`)."""
        self._repaired: list[tuple[PointResult, PointResult, PointResult]] = []
        """The (point, neighbours) the multi-start has looked at (compared by identity)."""
        self._bounds: dict[tuple[Any, ...], Bounds] = {}
        """:meth:`full_bounds` by :attr:`FullPoint.bounds_key` (fixed once built: the
        computer's vehicle, mode and settings do not change)."""
        self.blocks = problem.blocks(mode)
        self.blocks_free = problem.blocks(mode, ax_imposed=False)
        self.tv_blocks = problem.tv_blocks(mode)
        if settings.require == "self_centring":
            if not problem.structure.self_centring:
                from sbtv.errors import ConfigError

                raise ConfigError("<envelope settings>", "require",
                                  "a problem built with the self-centring row "
                                  "(sbtv.api.get_problem(vehicle, settings=...))",
                                  settings.require)
            # an actuator or a fixed linkage holds an sbw or fixed rack
            for axle in self.arch.free_racks:
                block = "self_centring" if axle == "front" else "self_centring_rear"
                self.blocks.append(block)
                self.blocks_free.append(block)
        for b in extra_blocks:
            if b not in self.full.blocks:
                from sbtv.errors import ConfigError

                raise ConfigError("<envelope>", "extra_blocks",
                                  f"blocks of this problem {self.full.blocks}", b)
        self.blocks += list(extra_blocks)
        self.blocks_free += list(extra_blocks)
        self.straight_blocks = [b for b in extra_blocks if b in problem.straight.blocks]
        self.slip_bounds = problem.slip_bounds(vehicle, slip, mu)
        self.rack_limits = problem.rack_force_limits(vehicle, self.arch, settings.rack_friction)
        self._input_bounds = problem.input_bounds(vehicle, self.arch, settings.rack_friction)
        # the opposing friction's sign follows the turn (a right-hand steering point's is
        # the mirror): input index -> the band's centre in a left-hand turn
        offsets = problem.rack_friction_offsets(vehicle, self.arch, settings.rack_friction)
        self._friction_centre = {problem.model.input_names.index(RACKS[axle][1]): c
                                 for axle, c in offsets.items() if c}
        lo, hi = problem.state_bounds(self.arch)
        self.hold = dict(hold or {})
        self.equilibrium: PointResult | None = None
        """The straight-line equilibrium (:meth:`run`; the start of :meth:`line_start`)."""
        model = problem.model
        held_racks = {state: (axle, force) for axle, (state, force) in RACKS.items()}
        for name, value in self.hold.items():
            if name in model.state_names:
                lo[model.state_names.index(name)] = hi[model.state_names.index(name)] = value
                if name in held_racks:  # a held rack: a fixed linkage takes any force
                    axle, force = held_racks[name]
                    k = model.input_names.index(force)
                    self._input_bounds[0][k], self._input_bounds[1][k] = -INF, INF
                    self.rack_limits[axle] = INF
                    self._friction_centre.pop(k, None)
            elif name in model.input_names:
                k = model.input_names.index(name)
                self._input_bounds[0][k] = self._input_bounds[1][k] = value
            else:
                from sbtv.errors import ConfigError

                raise ConfigError("<envelope>", "hold", "state or input names of the problem "
                                  f"{model.state_names + model.input_names}", name)
        v = self.full.model.variables["state"]
        self._state_bounds = None if (np.array_equal(lo, v.lb) and np.array_equal(hi, v.ub)) \
            else (lo, hi)

    # ------------------------------------------------------------------ primitives
    def _var_default(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        v = self.full.model.variables[name]
        return v.lb.copy(), v.ub.copy()

    def full_bounds(self, spec: FullPoint) -> Bounds:
        """Scaled bounds of a full-model point: the mode's blocks, the call vehicle's torque
        box and rack force limit, the slip limits at this mu; ``spec.rack`` imposes the
        rack, ``spec.ay_target`` switches on the a_y = a_y,des row, ``spec.left_hand``
        False drops the a_y >= 0 row (a steering point at a_y = 0 would otherwise hold it
        twice), ``spec.brake`` False holds the brake torque at zero. Built once per
        :attr:`FullPoint.bounds_key` (the targets are parameters, not bounds: every grid
        point of an envelope has the same bounds) and handed out as copies."""
        key = spec.bounds_key
        hit = self._bounds.get(key)
        if hit is None:
            hit = self._bounds[key] = self._full_bounds(spec)
        return Bounds(hit.lbx.copy(), hit.ubx.copy(), hit.lbg.copy(), hit.ubg.copy())

    def _full_bounds(self, spec: FullPoint) -> Bounds:
        """:meth:`full_bounds`, built."""
        ax_free = spec.ax_target is None
        lo, hi = (b.copy() for b in self._input_bounds)
        names = self.prob.model.input_names
        turn = spec.turn
        for k, c in self._friction_centre.items():  # bounds hold +c (a left-hand turn)
            lo[k] += (turn - 1.0) * c
            hi[k] += (turn - 1.0) * c
        if not spec.brake:
            for k, n in enumerate(names):
                if n.startswith("brake_torque"):
                    hi[k] = 0.0
        var_b = {"inputs": (lo, hi)}
        if self._state_bounds is not None:
            var_b["state"] = (self._state_bounds[0].copy(), self._state_bounds[1].copy())
        if spec.rack is not None:
            lo, hi = var_b.get("state") or self._var_default("state")
            k = self.prob.model.state_names.index("rack")
            lo[k] = hi[k] = spec.rack
            var_b["state"] = (lo, hi)
        con_b = dict(self.slip_bounds)
        if not spec.left_hand:
            con_b["left_hand"] = (-INF, INF)
        blocks = list(self.blocks_free if ax_free else self.blocks)
        if ax_free and self.s.accelerating_only:  # a_x free, but on the a_x >= 0 side
            con_b["ax"] = (0.0, INF)
            blocks = list(self.blocks)
        if spec.ay_target is not None:
            blocks.append("ay_imposed")
        if spec.hold_tv:
            blocks += [b for b in self.tv_blocks if b not in blocks]
        return self.full.bounds(blocks, var_b, con_b)

    def full_params(self, spec: FullPoint) -> dict[str, Any]:
        """Named parameters of a full-model point for this vehicle and operating point."""
        return self.prob.params(self.veh, self.speed, self.mu, spec.ax_target or 0.0,
                                spec.ay_target or 0.0, spec.weights,
                                self.s.self_centring_margin, self.frame)

    def solve_full(self, ax_target: float | None, start: PointResult | dict[str, Any],
                   kind: str, rack: float | None = None, ay_target: float | None = None,
                   weights: tuple[float, float, float] = ENVELOPE_WEIGHTS,
                   left_hand: bool = True, brake: bool = True, hold_tv: bool = False,
                   solver: str | None = None) -> PointResult:
        """Solve one full-model point from a neighbour point or named initial values.

        ``ax_target`` None leaves a_x free; ``ay_target`` imposes a_y; ``weights`` are
        the objective's (w_ay, w_ax, w_rack) (:mod:`sbtv.problem.qss`); ``hold_tv`` holds
        the torque-vectoring yaw moment at zero (:attr:`FullPoint.hold_tv`); ``solver``
        replaces the settings' (the fallback, without their options)."""
        w_ay, w_ax, w_rack = weights
        spec = FullPoint(ax_target, ay_target, rack, (w_ay, w_ax, w_rack), left_hand, brake,
                         hold_tv)
        params, bounds = self.full_params(spec), self.full_bounds(spec)
        name = solver or self.s.solver
        opts = (self.s.solver_options or None) if name == self.s.solver else None
        if isinstance(start, PointResult) and isinstance(start.spec, FullPoint):
            # multipliers of another objective mislead the warm start
            same = start.spec.weights == spec.weights
            sol = self.full.solve(start.solution, params, bounds, solver=name,
                                  duals=same, options=opts)
        else:
            init = start if isinstance(start, dict) else _as_full_init(start, self.prob.model)
            sol = self.full.solve(init, params, bounds, solver=name, options=opts)
        pt = self._record(sol, kind, spec)
        pt.ay_target = ay_target
        return pt

    def solve_straight(self, weight: float, start: PointResult | None, kind: str,
                       brake_free: bool = True, solver: str | None = None) -> PointResult:
        """Solve a straight-line point (equilibrium, a_x,max or a_x,min); ``solver``
        replaces the settings' (the fallback, without their options)."""
        st = self.prob.straight
        spec = StraightPoint(weight, brake_free)
        params, bounds = self.straight_params(spec), self.straight_bounds(spec)
        name = solver or self.s.solver
        opts = (self.s.solver_options or None) if name == self.s.solver else None
        if start is None:
            xs = self.prob.model.design_state(self.speed, self.veh)
            init = {"state": StraightLineModel.reduce_state(xs)}
            sol = st.solve(init, params, bounds, solver=name, options=opts)
        else:  # primal only: the straight-line problems differ in objective and blocks
            sol = st.solve(start.solution, params, bounds, solver=name, duals=False,
                           options=opts)
        return self._record(sol, kind, spec)

    def _with_fallback(self, solve: Callable[[str | None], PointResult]) -> PointResult:
        """``solve(None)`` (the settings' solver); where that fails, ``solve(fallback)``
        (:attr:`EnvelopeSettings.second_solver`), kept if it converges; with no fallback,
        the first. ``attempts`` sums both. Every point goes through it: the grid and
        refined points with their retries (:meth:`_solve_with_retries`), and the points
        the envelope solves once (the straight-line ones, a_y at a_x = 0, the absolute
        a_y,max), which had no fallback: the SQP's slow zig-zag at an a_y,max point (no
        progress after 30 iterations, where IPOPT takes 3) left whole envelopes incomplete
        without it."""
        pt = solve(None)
        fb = self.s.second_solver
        if pt.success or fb in ("none", self.s.solver):
            return pt
        second = solve(fb)
        if second.success:
            second.attempts += pt.attempts
            return second
        pt.attempts += second.attempts
        return pt

    def straight_bounds(self, spec: StraightPoint) -> Bounds:
        """Scaled bounds of a straight-line point (``spec.weight`` 0: the equilibrium, a_x
        imposed; ``spec.brake_free`` False holds the brake torque at zero)."""
        var_b = self.prob.straight_input_bounds(self.veh, self.arch, spec.brake_free)
        for name, value in self.hold.items():  # the straight line's share of the holds
            reduced = {"motor_torque_left": "motor_torque",
                       "motor_torque_right": "motor_torque"}.get(name)
            if reduced is None and name.startswith("motor_torque_"):
                reduced = "motor_torque_second"
            if reduced is not None and reduced in var_b:
                var_b[reduced] = (value, value)
        blocks = (["ax_imposed"] if spec.weight == 0 else []) + self.straight_blocks
        return self.prob.straight.bounds(
            blocks, var_b, self.prob.slip_bounds(self.veh, self.slip, self.mu, straight=True))

    def straight_params(self, spec: StraightPoint) -> dict[str, Any]:
        """Named parameters of a straight-line point."""
        return self.prob.straight_params(self.veh, self.speed, self.mu, spec.weight)

    def _expand_straight(self, sol: Solution) -> tuple[np.ndarray, np.ndarray]:
        """The full model's state and input vectors of a straight-line solution (the
        symmetric embedding, thesis eqs. 5.19-5.24)."""
        model = self.prob.model
        state = StraightLineModel.expand_state(sol.x["state"], len(model.state_names))
        reduced = np.array([float(sol.x[n][0]) for n in self.prob.straight.model.variables
                            if n != "state"])
        return state, StraightLineModel.expand_inputs(reduced, model)

    def line_start(self, ax: float, solver: str | None = None) -> dict[str, Any] | None:
        """A start for a full-model point at imposed a_x = ``ax`` (m/s^2) that is feasible
        whatever the neighbours are: the straight line at the same a_x (the reduction at
        imposed a_x, from the straight-line equilibrium), embedded in the full model (a_y =
        0, rack centred). Between a_x,min and a_x,max the straight line is feasible, so the
        full point starts inside its feasible set instead of past a fold of the neighbours'
        branch (a stationary point of the violation, where a first-order step cannot reach
        it: seen on the combined ``off`` envelopes, the inner rear wheel's spin balance
        beyond its friction as a_x falls at high a_y). The equilibrium, not the a_x,min
        point, is the reduction's start: at a_x,min the gradient of a_x vanishes on the
        feasible set, so no linearised step can move a_x from there. None if the straight
        line does not converge."""
        if self.equilibrium is None or not self.equilibrium.success:
            return None
        name = solver or self.s.solver
        opts = (self.s.solver_options or None) if name == self.s.solver else None
        params = self.prob.straight_params(self.veh, self.speed, self.mu, 0.0, ax_des=ax)
        sol = self.prob.straight.solve(self.equilibrium.solution, params,
                                       self.straight_bounds(StraightPoint(0.0, True)),
                                       solver=name, duals=False, options=opts)
        if not sol.success:
            return None
        state, inputs = self._expand_straight(sol)
        return {"state": state, "inputs": inputs}

    def point_bounds(self, pt: PointResult) -> Bounds:
        """The bounds ``pt`` was solved with, rebuilt for this computer's vehicle and
        operating point (the sensitivities differentiate them)."""
        spec = pt.spec
        if isinstance(spec, FullPoint):
            return self.full_bounds(spec)
        return self.straight_bounds(spec)

    def point_params(self, pt: PointResult) -> np.ndarray:
        """The parameter vector of ``pt``'s NLP for this computer's vehicle and operating
        point."""
        spec = pt.spec
        if isinstance(spec, FullPoint):
            return self.full.p(self.full_params(spec))
        return self.prob.straight.p(self.straight_params(spec))

    def _record(self, sol: Solution, kind: str, spec: PointSpec) -> PointResult:
        res = sol.result
        full_model = isinstance(spec, FullPoint)
        if full_model:
            state = sol.x["state"]
            inputs = sol.x["inputs"]
        else:
            state, inputs = self._expand_straight(sol)
        finite = bool(np.all(np.isfinite(state)) and np.all(np.isfinite(inputs)))
        if finite:
            _, outs = self.prob.model.evaluate(state, inputs, self.speed, self.mu, self.veh)
        else:
            outs = {n: float("nan") for n in self.prob.model.output_names}
        active = list(sol.active)
        for axle, (_, force) in RACKS.items():
            lim = self.rack_limits.get(axle, INF)
            # a zero limit (SbTV, no friction) is the mode itself; INF: a fixed linkage
            if full_model and 0 < lim < INF and force in sol.active_bounds:
                active.append("F_rack" if axle == "front" else "F_rack_rear")
        if full_model:  # a brake-by-wire torque at its limit (not at zero)
            active += [n for n in sol.active_bounds if n.startswith("brake_torque")
                       and n[-1].isdigit() and float(sol.x["inputs"][
                           self.prob.model.input_names.index(n)]) > 0]
        border = sorted({CRITERION_NAMES.get(a, a) for a in active})
        ax_key, ay_key = ("a_tangential", "a_normal") if self.frame else ("ax", "ay")
        ay = 0.0 if not full_model else float(outs[ay_key])
        stab: list[PointStability | None] = [None, None]
        loops = stability_loops(self.arch)
        if self.s.stability and not res.success:  # no QSS state to linearise about
            stab[:len(loops)] = [PointStability.unknown(
                loop, f"the point did not converge ({res.status.value})") for loop in loops]
        elif self.s.stability:
            from sbtv.solvers.jit import compiled

            an = analyser_for(self.prob.model, compiled)
            stab[:len(loops)] = an.analyse_loops(
                state, inputs, self.speed, self.mu, self.veh, loops,
                free=self.arch.free_racks, loads=[outs[f"fz{i}"] for i in range(1, 5)])
        first = stab[0]
        rejected = bool(self.s.require == "stable" and res.success and first is not None
                        and first.status == "unstable")
        return PointResult(
            kind=kind, ax_target=spec.ax_target if isinstance(spec, FullPoint) else None,
            ax=float(outs[ax_key]), ay=ay, success=res.success and not rejected,
            status="unstable" if rejected else res.status.value,
            termination=res.termination.value,
            message=(f"rejected: unstable ({first.loop} loop, largest real part "
                     f"{first.max_real:.3g} 1/s); solver: {res.message}")
            if rejected and first is not None else res.message,
            solver=res.solver, iterations=res.iterations, solve_time=res.solve_time,
            kkt_max=res.kkt.max(), attempts=1,
            state=dict(zip(self.prob.model.state_names, np.asarray(state, float).tolist(),
                           strict=True)),
            inputs=dict(zip(self.prob.model.input_names, np.asarray(inputs, float).tolist(),
                            strict=True)),
            outputs=dict(outs), border=border,  # Python floats (QSSModel.evaluate)
            active_rows=list(sol.active), spec=spec, solution=sol, stability=first,
            stability_closed=stab[1])

    # ------------------------------------------------------------------ strategy
    def _solve_target(self, target: tuple[str, float, float], start: PointResult | dict,
                      kind: str, solver: str | None = None) -> PointResult:
        """Solve at ``("ax", a_x, 0)`` (max a_y) or ``("ay", a_y, side)`` (a_y imposed,
        max a_x for side +1, min a_x for side -1), by ``solver`` (default the settings')."""
        if target[0] == "ax":
            return self.solve_full(target[1], start, kind, solver=solver)
        return self.solve_full(None, start, kind, ay_target=target[1],
                               weights=(0.0, float(target[2]), 0.0), solver=solver)

    def _solve_with_retries(self, target: tuple[str, float, float], kind: str,
                            near: list[PointResult] | None = None) -> PointResult:
        """A point from its nearest solved neighbour, then the second nearest, then by a
        homotopy in the imposed value from the nearest one, then (imposed a_x) from the
        straight line at the same a_x (:meth:`line_start`) or (imposed a_y) from the solved
        point nearest in a_y (:meth:`_nearest_in_ay`); if all fail, the same again with the
        fallback solver (:attr:`EnvelopeSettings.fallback_solver`)."""
        if near is None:
            near = sorted([q for q in self.points if q.success and q.full_model],
                          key=lambda q: abs(q.ax - target[1]))
        if not near:
            raise RuntimeError("no solved full-model point to start from")

        def attempt(solver: str | None) -> PointResult:
            pt, attempts = self._retries(target, kind, near, solver)
            pt.attempts = attempts
            return pt

        return self._with_fallback(attempt)

    def _retries(self, target: tuple[str, float, float], kind: str, near: list[PointResult],
                 solver: str | None) -> tuple[PointResult, int]:
        """The retry sequence of :meth:`_solve_with_retries` by one solver: the point and
        the attempts it took."""
        axis, value, _ = target
        pt = self._solve_target(target, near[0], kind, solver)
        attempts = 1
        if not pt.success and len(near) > 1:
            attempts += 1
            pt2 = self._solve_target(target, near[1], kind, solver)
            pt = pt2 if pt2.success else pt
        if not pt.success:
            attempts += 1
            base = cur = near[0]
            v0 = base.ax if axis == "ax" else base.ay
            for k in range(1, HOMOTOPY_STEPS + 1):
                sub = (axis, v0 + (value - v0) * k / HOMOTOPY_STEPS, target[2])
                trial = self._solve_target(sub, cur, kind, solver)
                if not trial.success:
                    break
                cur = trial
            else:
                pt = cur
        if not pt.success and axis == "ax":
            attempts += 1
            start = self.line_start(value, solver)
            if start is not None:
                trial = self._solve_target(target, start, kind, solver)
                pt = trial if trial.success else pt
        if not pt.success and axis == "ay":
            other = self._nearest_in_ay(value, near)
            if other is not None:
                attempts += 1
                trial = self._solve_target(target, other, kind, solver)
                pt = trial if trial.success else pt
        return pt, attempts

    def _nearest_in_ay(self, ay: float, exclude: list[PointResult]) -> PointResult | None:
        """The solved full-model point nearest in a_y to ``ay`` that is not one of
        ``exclude`` (the neighbours already tried), or None: the start of an imposed-a_y
        point whose neighbours, along the envelope's edge, lie past a fold of the solution
        branch (the braking points next to a_x,min of the SbTV 'off' envelope at 100 km/h:
        from there the SQP's iterates run to an infeasible a_x with exploding multipliers,
        DAQP and ProxQP alike). At nearly the same a_y the other side of the envelope is
        a point of the same imposed row; the solve then only moves a_x."""
        tried = {id(q) for q in exclude}
        cands = [q for q in self.points
                 if q.success and q.full_model and id(q) not in tried]
        if not cands:
            return None
        return min(cands, key=lambda q: abs(q.ay - ay))

    def ay_at_ax0(self, eq: PointResult) -> PointResult:
        """The largest a_y at a_x = 0 (thesis 5.4.3) from the straight-line equilibrium
        ``eq``; if the direct solve fails, a continuation in imposed rack position from the
        straight line (as the steering characteristic does), then the rack released."""
        first = self.solve_full(0.0, eq, "ay_at_ax0")
        if first.success:
            return first
        # continuation in imposed rack position from the straight line (as in the
        # steering characteristic), then release the rack
        cur: PointResult = eq
        best: PointResult | None = None
        step = 0.1 * self.veh.steering.rack_travel_max
        for k in range(1, 11):
            trial = self.solve_full(0.0, cur, "ay_at_ax0", rack=k * step)
            if not trial.success or (best is not None and trial.ay < best.ay):
                break
            best = cur = trial
        if best is None:
            first.attempts = 2
            return first
        pt = self.solve_full(0.0, best, "ay_at_ax0")
        pt.attempts = 3
        return pt if pt.success else first

    def run(self) -> list[PointResult]:
        """Compute all envelope points."""
        eq = self.equilibrium = self._with_fallback(
            lambda s: self.solve_straight(0.0, None, "equilibrium", brake_free=False,
                                          solver=s))
        if not eq.success:
            eq.kind = "ax_max"
            self.points.append(eq)
            return self.points
        for weight, kind in ((+1.0, "ax_max"), (-1.0, "ax_min")):
            if kind == "ax_min" and self.s.accelerating_only:
                continue

            def straight(solver: str | None, w: float = weight, k: str = kind
                         ) -> PointResult:
                return self.solve_straight(w, eq, k, solver=solver)

            self.points.append(self._with_fallback(straight))
        # the settings' solver with the rack continuation, the fallback by the direct solve
        ax0 = self._with_fallback(lambda s: self.ay_at_ax0(eq) if s is None
                                  else self.solve_full(0.0, eq, "ay_at_ax0", solver=s))
        self.points.append(ax0)
        if not ax0.success:
            return self.points
        aymax = self._with_fallback(lambda s: self.solve_full(None, ax0, "ay_max", solver=s))
        self.points.append(aymax)
        lo = 0.0 if self.s.accelerating_only else self._limit("ax_min")
        hi = self._limit("ax_max")
        if not (np.isfinite(lo) and np.isfinite(hi)):
            return self.points
        i_lo = None if self.s.accelerating_only else self._index("ax_min")
        i_hi = self._index("ax_max")
        ts = np.linspace(0.0, 1.0, self.s.n_initial + 2)[1:-1]
        grid = [(t, lo + t * (hi - lo)) for t in ts if abs(lo + t * (hi - lo))
                > self.s.min_spacing / 2]
        for t, a in sorted(grid, key=lambda ta: abs(ta[1])):
            pt = self._solve_with_retries(("ax", float(a), 0.0), "grid")
            pt.mesh = ("grid", float(t), i_lo, i_hi)
            self.points.append(pt)
        self._recheck_ay_max()  # before refinement: the mesh follows the true peak
        self._refine()
        if self.s.multistart:  # a point whose neighbours changed since it was solved
            self._multistart()
        self._recheck_ay_max()  # a refined point may still lie above it
        return self.points

    DENT_TOL = 2e-2
    """How far (m/s^2) a point may lie below the chord of its converged neighbours before
    the multi-start solves it again. Smooth envelopes bend below their chords where they
    are locally convex: by up to 0.013 m/s^2 between 41-point mesh neighbours (the default
    vehicle's SbTV at 50 km/h, 2026-12-21); the branch jumps of brake-by-wire SbTV are
    0.06-0.12 m/s^2 (the solves' accuracy is ~1e-5)."""
    RACK_SIGN_TOL = 1e-4
    """Rack travel (m) below which a rack's sign says nothing about its branch."""

    def _multistart(self) -> None:
        """A cheap multi-start (issue #25, 8) where an envelope has several local optima
        (brake-by-wire envelopes, stress points, the combined mode's redundant actuators
        without slip limits): a converged point whose converged neighbours disagree with it
        is solved again from each neighbour and from its own solution with the rack mirrored
        (the other steer branch), and the best verified optimum is kept (same target and
        mesh; its ``attempts`` count the extra solves). At imposed a_x (a_y maximised) the
        neighbours are those in a_x: the point disagrees if it lies more than
        :data:`DENT_TOL` below their chord or its rack has the other sign than both of
        theirs (a branch jump; a rack crossing zero along a_x is not one). (The straight
        line at its a_x as one more start changed no PI of the 12 benchmark envelopes and
        cost 12 % more solves on 8-point envelopes: not used.) At imposed a_y (a_x
        maximised or minimised, the envelope's steep ends) the neighbours are the two
        points it was refined between, and after the refinement also its neighbours in a_y
        on the same steep end where they are nearer than those (refined around it later):
        it disagrees if its a_x is more than DENT_TOL less extreme than their chord at its
        a_y (seen: IPOPT's maximal a_x at a_y = 1.73 on the
        combined 'off' envelope at 50 km/h was a KKT point at -3.39 m/s^2 against 3.03
        beside it: from the straight line at the chord's a_x both solvers reach 3.03), and
        it is also solved from the point nearest in a_y (:meth:`_nearest_in_ay`) and from
        the straight line at the chord's a_x (:meth:`line_start`; None outside
        a_x,min..a_x,max). A point is not solved again from the same neighbours twice.
        ``self.multistart`` counts the points checked, improved, and the largest gain
        (m/s^2, in the maximised acceleration)."""
        order = sorted((i for i, p in enumerate(self.points) if p.success),
                       key=lambda i: self.points[i].ax)
        for j in range(1, len(order) - 1):
            self._repair(order[j], self.points[order[j - 1]], self.points[order[j + 1]])
        # imposed-a_y points also against their final neighbours in a_y on the same steep
        # end where those are nearer than the refinement parents it was judged by (the mesh
        # was refined around it later; seen: a point 0.18 m/s^2 inside the chord of its
        # final neighbours, outside its parents', on a random combined 'off' envelope, PI
        # 1.3e-3 below IPOPT's). Nearer neighbours only: DENT_TOL is a bend between close
        # points, and a chord over the parents' span was already checked.
        for side in (1.0, -1.0):
            steep = sorted((i for i, p in enumerate(self.points) if p.success
                            and p.full_model and p.ay_target is not None
                            and _side(p) == side), key=lambda i: self.points[i].ay)
            for j in range(1, len(steep) - 1):
                pt, lo, hi = (self.points[steep[i]] for i in (j, j - 1, j + 1))
                if not (pt.mesh and pt.mesh[0] == "mid"):
                    continue
                parents = abs(self.points[pt.mesh[2]].ay - self.points[pt.mesh[1]].ay)
                if hi.ay - lo.ay < parents:
                    self._repair(steep[j], lo, hi, along_ay=True)

    def _repair(self, k: int, lo: PointResult, hi: PointResult,
                along_ay: bool = False) -> None:
        """The multi-start of :meth:`_multistart` on ``self.points[k]``, whose neighbours in
        a_x are ``lo`` and ``hi`` (an imposed-a_y point uses its refinement neighbours);
        the refinement calls it on each new point, so that the mesh is refined around the
        best optimum found, not around a local one (counted in ``self.multistart``)."""
        pt = self.points[k]
        if not pt.success or not pt.full_model or pt.solution is None:
            return
        if pt.ay_target is not None and not along_ay:  # judged by its refinement parents
            lo = hi = pt
        if any(a is pt and b is lo and c is hi for a, b, c in self._repaired):
            return  # solved again from these starts already
        self._repaired.append((pt, lo, hi))
        if pt.ay_target is None and pt.ax_target is not None:
            found = self._ax_dent(pt, lo, hi)
        elif pt.ay_target is not None and along_ay:
            found = self._ay_dent(pt, (lo, hi))
        elif pt.ay_target is not None and pt.mesh and pt.mesh[0] == "mid":
            found = self._ay_dent(pt)
        else:
            return
        if found is None:
            return
        starts, score = found
        self.multistart["checked"] += 1
        best, best_score = pt, score(pt)
        for st in starts:
            trial = (self.solve_full(pt.ax_target, st, pt.kind) if pt.ay_target is None
                     else self._solve_target(("ay", pt.ay_target, _side(pt)), st, pt.kind))
            if trial.success and score(trial) > best_score + self.AY_MAX_TOL:
                best, best_score = trial, score(trial)
        if best is not pt:
            best.mesh = pt.mesh
            best.attempts = pt.attempts + len(starts)
            self.multistart["largest_gain"] = max(self.multistart["largest_gain"],
                                                  best_score - score(pt))
            self.points[k] = best
            self.multistart["improved"] += 1
        else:
            pt.attempts += len(starts)

    def _mirrored(self, pt: PointResult) -> dict[str, Any]:
        """``pt``'s solution with the rack mirrored: a start on the other steer branch."""
        assert pt.solution is not None
        x = np.array(pt.solution.x["state"], float)
        rack = self.prob.model.state_names.index("rack")
        x[rack] = -x[rack]
        return {"state": x, "inputs": np.array(pt.solution.x["inputs"], float)}

    def _ax_dent(self, pt: PointResult, lo: PointResult, hi: PointResult
                 ) -> tuple[list[PointResult | dict[str, Any]], _Score] | None:
        """(starts, score) of an imposed-a_x point its a_x neighbours ``lo`` and ``hi``
        disagree with (:meth:`_multistart`), or None."""
        t = (pt.ax - lo.ax) / (hi.ax - lo.ax) if hi.ax > lo.ax else 0.5
        chord = lo.ay + t * (hi.ay - lo.ay)
        sign = [np.sign(q.state["rack"]) if q.full_model
                and abs(q.state["rack"]) > self.RACK_SIGN_TOL else 0.0
                for q in (lo, pt, hi)]
        flipped = sign[0] == sign[2] != 0 and sign[1] == -sign[0]
        if chord - pt.ay <= self.DENT_TOL and not flipped:
            return None
        starts: list[PointResult | dict[str, Any]] = [q for q in (lo, hi) if q.full_model]
        starts.append(self._mirrored(pt))
        return starts, lambda q: q.ay

    def _ay_dent(self, pt: PointResult,
                 pair: tuple[PointResult, PointResult] | None = None
                 ) -> tuple[list[PointResult | dict[str, Any]], _Score] | None:
        """(starts, score) of an imposed-a_y point its refinement neighbours (or ``pair``,
        its neighbours in a_y on its steep end) disagree with (:meth:`_multistart`), or
        None."""
        assert pt.ay_target is not None
        side = _side(pt)
        if pair is None:
            assert pt.mesh is not None
            lo, hi = self.points[pt.mesh[1]], self.points[pt.mesh[2]]
        else:
            lo, hi = pair
        if not (lo.success and hi.success) or abs(hi.ay - lo.ay) < 1e-12:
            return None
        t = (pt.ay - lo.ay) / (hi.ay - lo.ay)
        chord = lo.ax + t * (hi.ax - lo.ax)
        if side * (chord - pt.ax) <= self.DENT_TOL:
            return None
        starts: list[PointResult | dict[str, Any]] = [q for q in (lo, hi) if q.full_model]
        starts.append(self._mirrored(pt))
        other = self._nearest_in_ay(pt.ay, [lo, hi, pt])
        if other is not None:
            starts.append(other)
        line = self.line_start(chord)
        if line is not None:
            starts.append(line)
        return starts, lambda q: side * q.ax

    AY_MAX_TOL = 1e-4
    """How far (m/s^2) a converged point's a_y may exceed the a_y,max point's before that
    point is solved again (the solves' own accuracy is ~1e-5)."""

    def _recheck_ay_max(self) -> None:
        """The absolute a_y,max point (a_x free) must be the envelope's largest a_y. Where a
        converged point lies above it, the solve ended in a local optimum (seen with
        brake-by-wire at 100 km/h: 4.4 against 6.2 m/s^2), so it is solved again from that
        point and kept if it converges higher (its ``attempts`` counts the extra solve)."""
        k = next((i for i, q in enumerate(self.points) if q.kind == "ay_max"), None)
        if k is None:
            return
        old = self.points[k]
        full = [q for q in self.points if q.success and q.full_model and q is not old]
        if not full:
            return
        top = max(full, key=lambda q: q.ay)
        if old.success and top.ay <= old.ay + self.AY_MAX_TOL:
            return

        def again(solver: str | None) -> PointResult:
            return self.solve_full(None, top, "ay_max", solver=solver)

        new = self._with_fallback(again) if not old.success else again(None)
        if new.success and (not old.success or new.ay > old.ay):
            new.attempts = old.attempts + 1
            self.points[k] = new

    def _index(self, kind: str) -> int:
        return next(k for k, q in enumerate(self.points) if q.kind == kind)

    def _limit(self, kind: str) -> float:
        p = self.points[self._index(kind)]
        return p.ax if p.success else float("nan")

    def _refine(self) -> None:
        """Adaptive refinement (thesis 5.5) in normalised arc length.

        The envelope is a polyline in (a_x / (a_x,max - a_x,min), a_y / a_y,max). Each
        segment scores its squared length times the larger turning angle at its two ends
        (at the straight-line ends against the vertical tangent of the mirrored curve):
        the area between a chord of length L and an arc turning by theta is about
        L^2 theta / 12, and a kink at a fraction t of a segment loses
        t (1 - t) L^2 theta / 2, so the score is the trapezoid's error up to a factor.
        The worst segment is split, at its mid-a_x with a_y maximised or, where it is
        steeper than 45 degrees in normalised units (the ends at a_x,max and a_x,min,
        where a_y(a_x) turns vertical), at its mid-a_y with a_x maximised (right of the
        a_y,max point) or minimised (left of it), until no score exceeds
        ``refine_tol``, ``max_points`` are used, or every remaining split would be
        closer than ``min_spacing``.
        """
        tried: set[tuple[str, float, float]] = set()
        while len(self.points) < self.s.max_points:
            order = sorted((i for i, p in enumerate(self.points) if p.success),
                           key=lambda i: self.points[i].ax)
            pts = [self.points[i] for i in order]
            if len(pts) < 3:
                return
            ax = np.array([p.ax for p in pts])
            ay = np.array([p.ay for p in pts])
            sx = max(float(ax[-1] - ax[0]), 1e-9)
            sy = max(float(ay.max()), 1e-9)
            dx, dy = np.diff(ax) / sx, np.diff(ay) / sy
            length = np.hypot(dx, dy)
            heading = np.arctan2(dy, dx)
            turn = np.abs(np.angle(np.exp(1j * np.diff(heading))))
            # at a straight-line end (a_y = 0) the mirror image a_y -> -a_y continues the
            # envelope, so its tangent there is vertical: the end node turns by the angle
            # between the end chord and the vertical
            first = abs(heading[0] - np.pi / 2) if pts[0].ay == 0.0 else 0.0
            last = abs(heading[-1] + np.pi / 2) if pts[-1].ay == 0.0 else 0.0
            node = np.concatenate([[first], turn, [last]])
            score = length ** 2 * np.maximum(node[:-1], node[1:])
            ax_peak = ax[int(np.argmax(ay))]
            for k in np.argsort(-score, kind="stable"):
                if score[k] < self.s.refine_tol:
                    return
                target: tuple[str, float, float]
                if abs(dy[k]) > abs(dx[k]):
                    if abs(ay[k + 1] - ay[k]) < 2 * self.s.min_spacing:
                        continue
                    side = 1.0 if 0.5 * (ax[k] + ax[k + 1]) >= ax_peak else -1.0
                    target = ("ay", round(0.5 * (ay[k] + ay[k + 1]), 9), side)
                else:
                    if ax[k + 1] - ax[k] < 2 * self.s.min_spacing:
                        continue
                    target = ("ax", round(0.5 * (ax[k] + ax[k + 1]), 9), 0.0)
                if target in tried:
                    continue
                tried.add(target)
                near = sorted([pts[k], pts[k + 1]],
                              key=lambda q: (not q.full_model, abs(q.ay - target[1])
                                             if target[0] == "ay" else abs(q.ax - target[1])))
                new = self._solve_with_retries(target, "refined", near)
                new.mesh = ("mid", order[k], order[k + 1])
                self.points.append(new)
                if self.s.multistart:
                    self._repair(len(self.points) - 1, pts[k], pts[k + 1])
                break
            else:  # no segment left to split
                return


_Score = Callable[["PointResult"], float]
"""What the multi-start maximises over a point's re-solves (a_y, or +-a_x)."""


def _side(pt: PointResult) -> float:
    """+1 where an imposed-a_y point maximises a_x, -1 where it minimises it."""
    spec = pt.spec
    return float(spec.weights[1]) if isinstance(spec, FullPoint) else 0.0


def _as_full_init(pt: PointResult, model: Any) -> dict[str, Any]:
    """Initial values of the full problem of ``model`` (a QSSModel) from any point (e.g. a
    straight-line one, or a point of another architecture: names it lacks start at 0)."""
    x, u = model.embed(pt.state, pt.inputs)
    return {"state": x, "inputs": u}
