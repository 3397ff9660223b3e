"""Stability of a QSS point: the vehicle's equations of motion linearised about it.

The thesis defines an envelope point as a feasible *and stable* driving condition (ch. 4,
ch. 9). The QSS residual R of :mod:`sbtv.model.vehicle` is the Jourdain sum
``Q_k = sum (dv/dz_k)^T (F - m a) + ...`` with the accelerations of the QSS motion;
:func:`~sbtv.model.vehicle.build_dynamic_residual` adds the terms of a motion away from it
(position rates and accelerations, side-slip, yaw and spin accelerations, dampers, rack
mass). Linearised at the point (``dyn = 0``, where it is the QSS residual),

    R_P dP + R_Pdot dPdot + R_V dV + R_Pddot dPddot + R_Vdot dVdot = 0,

with positions P = (heave, roll, pitch, z_1..z_4, rack) and velocities V = (side slip,
yaw rate, wheel spins 1..4), gives the first-order system ``E dz/dt = A z`` for
z = (dP, dPdot, dV):

    E = [[I, 0], [0, M]],   A = [[0, I, 0], [R_P, R_Pdot, R_V]],   M = -dR/d(Pddot, Vdot),

M the generalised mass matrix of the 14 rows (chassis z, roll, pitch, the four
suspensions, the rack; chassis y, yaw, the four spins). The speed is held: the chassis x
row and the speed are the slow, imposed longitudinal motion of the QSS point (a "frozen"
analysis at each a_x). The drive and brake torques are held unless a loop closes them.

Tyre dynamics (TMeasy's first order, Rill 2012 sec. 3.10; ``tyre.relaxation``): each tyre
sees lagged slips s_L = s_kin + d (:data:`sbtv.model.vehicle.LAG_NAMES`) with
tau s_L' = s_kin - s_L, tau = sigma / v, sigma = dF0(F_z) / c the relaxation length at the
wheel's load and c the carcass stiffness (:meth:`StabilityAnalyser.relaxation_times`). With
s_kin' = S_z z' (the kinematic slips' Jacobian in positions, their rates and the
velocities) the 8 lag states join the descriptor system:

    [[E, 0], [S_z, I]] [z; d]' = [[A, R_d], [0, -1/tau]] [z; d].

A lag cannot move a static divergence (at lambda = 0, d = 0) and vanishes as sigma -> 0
(both tested); it is what makes a free rack's shimmy-type mode visible.

The rack, per steering mode (:data:`LOOPS`):

* ``held`` (SbW): the rack position is imposed by its actuator: no rack state, no rack row;
* ``open`` (SbTV, combined): the rack is free and the torque difference dT is held (the
  rack's static friction band is not in the linear model: a rack that friction holds is a
  held rack, so ``open`` is the sliding, worst case);
* ``closed``: dT closes a proportional-derivative loop on rack position,
  ``dT = -(K du + D du/dt) / (dQ_u/d dT)``, i.e. the loop adds a rack stiffness K and a
  rack damping D through the torque difference's steering moment (:class:`RackFeedback`;
  results depend on this controller, which is a stated simple choice, not the thesis').

A point is stable when every eigenvalue has a real part below :data:`STABILITY_TOL`.
Reported with it: the frozen rack self-centring stiffness ``dQ_u/du`` (the rack row
differentiated by rack travel, everything else held; negative = self-centring), and the
yaw stability margin, the decay rate ``-Re(lambda)`` of the least-damped lateral/yaw mode
(the modes whose participation factors in side slip and yaw rate sum to at least
:data:`YAW_PARTICIPATION`; participation factors are unit-free, Verghese, Perez-Arriaga &
Schweppe, IEEE PAS-101, 1982).
"""

from __future__ import annotations

import math
import threading
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg.lapack import dgeev as _dgeev

from sbtv.buffered import in_place
from sbtv.model.architecture import RACKS, ModelStructure
from sbtv.model.params import Vehicle
from sbtv.model.vehicle import (
    DYN_VELOCITIES,
    dyn_names,
    dyn_positions,
)

LOOPS = ("held", "open", "closed")
"""How the rack is treated: held by its actuator, free with dT held, or in a dT loop."""
STABILITY_TOL = 1e-3
"""Largest real part (1/s) of a stable point's eigenvalues: a mode growing more slowly than
e-fold in 1000 s is neutral for a driver (engineering choice)."""
YAW_PARTICIPATION = 0.25
"""Summed participation of side slip and yaw rate that makes a mode a lateral/yaw mode."""

_POSITION_ROWS = ["chassis_z", "chassis_roll", "chassis_pitch", "susp1", "susp2", "susp3",
                  "susp4", "rack"]
"""The rows of DYN_POSITIONS (the rear rack's row, ``rack_rear``, has its state's name)."""
RACK_OF_AXLE = {axle: state for axle, (state, _) in RACKS.items()}
"""The state (and residual row) of each axle's rack."""
_VELOCITY_ROWS = ["chassis_y", "chassis_yaw", "spin1", "spin2", "spin3", "spin4"]


@dataclass(frozen=True)
class RackFeedback:
    """The closed loop's dT controller on rack position (see module docstring)."""

    stiffness: float = 2.0e5
    """K (N/m): of the order of the default vehicle's own self-centring stiffness
    (-193 to -694 kN/m at its SbTV points, docs/stability.md), so the loop helps without
    dominating (engineering choice)."""
    damping: float = 4.0e3
    """D (N s/m): about 0.3 of critical for K plus the tyres' own stiffness with the
    steered masses reduced to the rack (~100 kg: kingpin inertia ~1 kg m^2 over a steering
    arm of ~0.1 m) (engineering choice)."""


@dataclass
class PointStability:
    """The linearised stability of one QSS point."""

    loop: str
    """``held``, ``open`` or ``closed`` (:data:`LOOPS`)."""
    eigenvalues: np.ndarray
    """Complex eigenvalues (1/s), sorted by descending real part."""
    max_real: float
    """Largest real part (1/s); NaN when it could not be computed (see ``reason``)."""
    stable: bool
    """max_real < STABILITY_TOL."""
    rack_stiffness: float
    """Frozen self-centring stiffness dQ_u/du of the rack row (N/m; < 0 self-centres): of
    the first free rack (front, else rear), of the front rack when none is free."""
    yaw_margin: float
    """-Re of the least-damped lateral/yaw mode (1/s; > 0 decays); NaN with a reason when
    no mode is lateral/yaw dominated."""
    reason: str = ""
    """Why a value is NaN (empty when all were computed)."""

    @classmethod
    def unknown(cls, loop: str, reason: str, k_rack: float = float("nan")) -> PointStability:
        """A stability that could not be computed: NaN values and the reason."""
        return cls(loop=loop, eigenvalues=np.zeros(0, complex), max_real=float("nan"),
                   stable=False, rack_stiffness=k_rack, yaw_margin=float("nan"),
                   reason=reason)

    @property
    def status(self) -> str:
        """``stable``, ``unstable`` or ``unknown``."""
        if not math.isfinite(self.max_real):
            return "unknown"
        return "stable" if self.stable else "unstable"


class StabilityAnalyser:
    """Linearises QSS points of one vehicle structure (one set of Jacobian Functions per
    structure, evaluated for any parameter values, in place and per thread).

    ``compile`` (e.g. :func:`sbtv.solvers.jit.compiled`, which the problem layer passes)
    turns the Jacobian Function into a compiled twin: 0.28 against 0.55 ms a call."""

    def __init__(self, template: Vehicle,
                 compile: Callable[[Any], Any] | None = None,
                 structure: ModelStructure | None = None) -> None:
        import casadi as ca

        from sbtv.model.vehicle import build_dynamic_residual, build_qss_model

        self.model = build_qss_model(template, structure)
        self.structure = self.model.structure
        fn = build_dynamic_residual(template, self.structure)
        self.dyn_names = dyn_names(self.structure)
        x = ca.SX.sym("x", len(self.model.state_names))
        u = ca.SX.sym("u", len(self.model.input_names))
        op = ca.SX.sym("op", 2)
        p = ca.SX.sym("p", len(self.model.param_names))
        dyn = ca.SX.sym("dyn", len(self.dyn_names))
        r, slips = fn(x, u, op, p, dyn)
        fn = ca.Function(
            "qss_linearisation", [x, u, op, p, dyn],
            [ca.densify(ca.jacobian(r, x)), ca.densify(ca.jacobian(r, dyn)),
             ca.densify(ca.jacobian(r, u)), ca.densify(ca.jacobian(slips, x)),
             ca.densify(ca.jacobian(slips, dyn))])
        self.jacobians = compile(fn) if compile is not None else fn
        self._zeros = np.zeros(len(self.dyn_names))
        self._indices: dict[tuple[str, tuple[str, ...]], _Indices] = {}

    def linearise(self, x: np.ndarray, u: np.ndarray, speed: float, mu: float,
                  veh: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """dR/dx (15 x 15), dR/d dyn (15 x 30), dR/du (15 x 4) at a QSS point (more rows
        and columns with a rear rack, second motors or brake-by-wire)."""
        jx, jd, ju, _, _ = self.linearise_all(x, u, speed, mu, veh)
        return jx, jd, ju

    def linearise_all(self, x: np.ndarray, u: np.ndarray, speed: float, mu: float,
                      veh: Vehicle) -> tuple[np.ndarray, ...]:
        """:meth:`linearise` and d(kinematic slips)/dx, d(kinematic slips)/d dyn (8 rows:
        s_x1..4, s_y1..4)."""
        jac = in_place(self, "jacobians", lambda: self.jacobians)
        return tuple(jac(np.asarray(x, float), np.asarray(u, float), np.array([speed, mu]),
                         self.model.param_vector(veh), self._zeros))

    def relaxation_times(self, x: np.ndarray, u: np.ndarray, speed: float, mu: float,
                         veh: Vehicle, loads: Sequence[float] | None = None
                         ) -> np.ndarray | None:
        """tau = sigma / v (s) of the 8 lagged slips (s_x1..4, s_y1..4), or None when every
        tyre has ``relaxation`` off. TMeasy's first-order tyre dynamics (Rill, Road Vehicle
        Dynamics, 2012, sec. 3.10): the carcass, of stiffness c, deflects until its force
        meets the characteristic's, so the slip lags with the relaxation length
        sigma = dF0(F_z) / c at the wheel's load (the small-slip slope: where the local
        slope is lower, at large slip, the true lag is shorter, so this errs towards more
        lag), c = ``carcass_ratio`` x the vertical stiffness (Chrono's
        ChTMeasyTire::GuessPassCar70Par: 0.9 longitudinal, 0.8 lateral); v the speed.
        ``loads`` (F_z1..4, N) saves evaluating the model for them."""
        from sbtv.model.tyre import load_dependence

        if speed <= 0 or not (veh.front.tyre.relaxation > 0 or veh.rear.tyre.relaxation > 0):
            return None
        if loads is None:
            _, outs = self.model.evaluate(x, u, speed, mu, veh)
            loads = [float(outs[f"fz{i}"]) for i in range(1, 5)]
        taus = np.zeros(8)
        for i in range(1, 5):
            tp = (veh.front if i <= 2 else veh.rear).tyre
            lt = load_dependence(tp, max(float(loads[i - 1]), 1.0), mu)
            cx = tp.carcass_ratio_x * tp.vertical_stiffness
            cy = tp.carcass_ratio_y * tp.vertical_stiffness
            taus[i - 1] = tp.relaxation * float(lt.dfx0) / cx / speed
            taus[i + 3] = tp.relaxation * float(lt.dfy0) / cy / speed
        return taus

    def analyse(self, x: np.ndarray, u: np.ndarray, speed: float, mu: float, veh: Vehicle,
                loop: str, feedback: RackFeedback | None = None,
                free: Sequence[str] = ("front",)) -> PointStability:
        """The stability of the QSS point (x, u) at ``speed`` (m/s) and ``mu`` (see module
        docstring); ``feedback`` is the closed loop's controller (default
        :class:`RackFeedback`); ``free``: the axles whose rack is free in the ``open`` and
        ``closed`` loops (the others are held)."""
        return self.analyse_loops(x, u, speed, mu, veh, (loop,), feedback, free)[0]

    def analyse_loops(self, x: np.ndarray, u: np.ndarray, speed: float, mu: float,
                      veh: Vehicle, loops: Sequence[str],
                      feedback: RackFeedback | None = None,
                      free: Sequence[str] = ("front",),
                      loads: Sequence[float] | None = None) -> list[PointStability]:
        """:meth:`analyse` for several loops from one linearisation (``loads``: the
        wheels' F_z, N, if known: :meth:`relaxation_times`)."""
        for loop in loops:
            if loop not in LOOPS:
                raise ValueError(f"loop must be one of {LOOPS}, got {loop!r}")
        free = tuple(free)
        for axle in free:
            if RACK_OF_AXLE.get(axle) not in self.model.state_names:
                raise ValueError(f"free rack {axle!r}: this structure has no such rack")
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
            return [PointStability.unknown(loop, "the point's state is not finite (failed "
                                           "solve)") for loop in loops]
        jx, jd, ju, sx, sd = self.linearise_all(x, u, speed, mu, veh)
        taus = self.relaxation_times(x, u, speed, mu, veh, loads)
        lag = (taus, sx, sd) if taus is not None else None
        first = RACK_OF_AXLE[free[0]] if free else "rack"
        k_rack = float(jx[self.model.residual_names.index(first),
                          self.model.state_names.index(first)])
        systems: dict[str, np.ndarray | str] = {}
        if "held" in loops:
            systems.update(self._systems(jx, jd, ju, ("held",), feedback, free, lag))
        rest = tuple(loop for loop in ("open", "closed") if loop in loops)
        if rest:
            systems.update(self._systems(jx, jd, ju, rest, feedback, free, lag))
        out = []
        for loop in loops:
            system = systems[loop]
            if isinstance(system, str):
                out.append(PointStability.unknown(loop, system, k_rack))
            else:
                out.append(self._modes(system, self._index(loop, free).k, loop, k_rack))
        return out

    def _systems(self, jx: np.ndarray, jd: np.ndarray, ju: np.ndarray,
                 loops: tuple[str, ...], feedback: RackFeedback | None,
                 free: tuple[str, ...],
                 lag: tuple[np.ndarray, np.ndarray, np.ndarray] | None
                 ) -> dict[str, np.ndarray | str]:
        """E^-1 A of each loop (``held``, or ``open`` and/or ``closed``, which share their
        blocks), or the reason it has none."""
        names = self.model
        ix = self._index(loops[0], free)
        k, n, rows = ix.k, ix.n, ix.rows
        size = n + (8 if lag is not None else 0)
        # E z' = A z with E = [[I, 0], [0, M]] and A's first k rows [0, I, 0]: only the
        # rows k..n need M^-1, so E^-1 A is built by blocks (one (k+6)-row solve); the
        # blocks are gathered from [dR/dx, dR/d dyn] in one take each
        jac = np.concatenate((jx, jd), axis=1)
        low = jac[ix.low_lag if lag is not None else ix.low]
        out: dict[str, np.ndarray | str] = {}
        gains: list[tuple[int, float, float]] = []  # (position, K, D) / authority per rack
        cols: list[np.ndarray] = []
        if "closed" in loops:
            fb = feedback or RackFeedback()
            wheels = self.structure.motor_wheels()
            for axle in free:
                pair = (1, 2) if axle == "front" else (3, 4)
                if not all(w in wheels for w in pair):
                    out["closed"] = (f"the {axle} axle has no motors: no torque-difference "
                                     "loop")
                    break
                left = names.input_names.index(wheels[pair[0]][0])
                right = names.input_names.index(wheels[pair[1]][0])
                rack = RACK_OF_AXLE[axle]
                # dT = T_left - T_right about the held torques: T_left/right +- dT / 2
                d_dt = 0.5 * (ju[:, left] - ju[:, right])
                authority = float(d_dt[names.residual_names.index(rack)])
                if not abs(authority) > 1e-9:
                    out["closed"] = (f"the {axle} torque difference has no steering moment "
                                     "here (dQ_u/d dT = 0): no closed loop")
                    break
                # the feedback dT = -(K u + D u') / authority adds d_dt K and D columns
                gains.append((ix.positions.index(rack), -fb.stiffness / authority,
                              -fb.damping / authority))
                cols.append(d_dt[rows])
        if "closed" in out:
            gains, cols = [], []
        abar = np.zeros((size, size))
        abar[ix.eye_rows, ix.eye_cols] = 1.0
        try:
            solved = np.linalg.solve(-jac[ix.mass],
                                     np.column_stack([low, *cols]) if cols else low)
        except np.linalg.LinAlgError as exc:
            return {loop: f"singular linearisation ({exc})" for loop in loops}
        abar[k:n] = solved[:, :size]
        if lag is not None:
            # lagged slips s_L = s_kin + d: tau s_L' = s_kin - s_L, i.e. s_kin' + d' = -d/tau,
            # with s_kin' = dS/dP P' + dS/dP' P'' + dS/dV V' (= S_z z'); the residual
            # rows see d through the tyres. In [[E, 0], [S_z, I]] [z; d]' = [[A, R_d],
            # [0, -1/tau]] [z; d] the lag rows are d' = -d/tau - S_z z'.
            taus, sx, sd = lag
            s_z = np.concatenate((sx, sd), axis=1)[:, ix.slip_columns]
        for loop in loops:
            if loop in out:
                continue
            mat = abar
            if loop == "closed":
                mat = abar.copy()
                for j, (iu, kk, dd) in enumerate(gains):
                    mat[k:n, iu] += solved[:, size + j] * kk
                    mat[k:n, k + iu] += solved[:, size + j] * dd
            if lag is not None:  # assigned: the open loop's rows are not the closed one's
                mat[n:] = -(s_z @ mat[:n])
                mat[ix.lag_diagonal] -= 1.0 / taus
            out[loop] = mat if np.isfinite(mat).all() else "non-finite linearisation"
        return out

    def _modes(self, abar: np.ndarray, k: int, loop: str, k_rack: float
               ) -> PointStability:
        """The eigenvalues of E^-1 A and the yaw margin (``k``: positions, the side slip
        and yaw rate rows follow their rates)."""
        # LAPACK's dgeev: eigenvalues with their right and left eigenvectors (a complex
        # pair j, j+1 as v = v_j +- i v_{j+1}, the one of positive imaginary part first)
        wr, wi, vl, vr, info = _dgeev(abar, compute_vl=1, compute_vr=1)
        if info != 0 or not (np.isfinite(wr).all() and np.isfinite(wi).all()):
            return PointStability.unknown(
                loop, f"the eigen-decomposition failed (LAPACK dgeev info {info})", k_rack)
        lateral = _participation(vl, vr, wi, (2 * k, 2 * k + 1)) >= YAW_PARTICIPATION
        order = np.argsort(-wr, kind="stable")
        lam = (wr + 1j * wi)[order]
        lateral = lateral[order]
        max_real = float(wr[order[0]])
        reason = ""
        if lateral.any():
            yaw_margin = float(-lam.real[lateral].max())
        else:
            yaw_margin = float("nan")
            reason = f"no mode has a side-slip/yaw participation >= {YAW_PARTICIPATION}"
        return PointStability(loop=loop, eigenvalues=lam, max_real=max_real,
                              stable=max_real < STABILITY_TOL, rack_stiffness=k_rack,
                              yaw_margin=yaw_margin, reason=reason)

    def _index(self, loop: str, free: tuple[str, ...]) -> _Indices:
        """Where a loop's E and A blocks sit in the Jacobians (computed once per loop and
        set of free racks): ``held`` holds every rack, ``open``/``closed`` the racks not in
        ``free``."""
        key = (loop, free)
        hit = self._indices.get(key)
        if hit is None:
            m = self.model
            all_pos = dyn_positions(self.structure)
            free_states = set() if loop == "held" else {RACK_OF_AXLE[a] for a in free}
            held = {r for r in RACK_OF_AXLE.values() if r not in free_states}
            pos = [q for q in all_pos if q not in held]
            rows_of = dict(zip(_position_rows(all_pos), all_pos, strict=True))
            rows_p = [r for r, q in rows_of.items() if q in pos]
            rows = np.array([m.residual_names.index(r) for r in rows_p + _VELOCITY_ROWS])
            cp = np.array([m.state_names.index(q) for q in pos])
            cv = np.array([m.state_names.index(q) for q in DYN_VELOCITIES])
            rate = np.array([all_pos.index(q) for q in pos])
            n_all = len(all_pos)
            accel = np.concatenate([n_all + rate, 2 * n_all + np.arange(6)])
            k = len(pos)
            n = 2 * k + len(DYN_VELOCITIES)
            lag_cols = 2 * n_all + 6 + np.arange(8)  # the lags' dyn columns
            nx = len(m.state_names)  # dR/d dyn's columns follow dR/dx's in [jx, jd]
            low = np.concatenate([cp, nx + rate, cv])
            hit = self._indices[key] = _Indices(
                k=k, n=n, rows=rows, mass=np.ix_(rows, nx + accel),
                low=np.ix_(rows, low),
                low_lag=np.ix_(rows, np.concatenate([low, nx + lag_cols])),
                positions=pos, slip_columns=low,  # dS/dx has dR/dx's state columns
                eye_rows=np.arange(k), eye_cols=k + np.arange(k),
                lag_diagonal=(n + np.arange(8), n + np.arange(8)))
        return hit


def _position_rows(positions: Sequence[str]) -> list[str]:
    """The residual row of each position state (its own name for the racks)."""
    return [_POSITION_ROWS[i] if i < len(_POSITION_ROWS) else q
            for i, q in enumerate(positions)]


@dataclass(frozen=True)
class _Indices:
    """Where a loop's E and A blocks sit in the Jacobians (computed once per loop), as
    indices into [dR/dx, dR/d dyn] (and [dS/dx, dS/d dyn] for the slips)."""

    k: int
    n: int
    rows: np.ndarray
    """The residual rows of the positions and velocities."""
    mass: tuple[np.ndarray, ...]
    """M: the rows' columns of the rates of the positions and velocities."""
    low: tuple[np.ndarray, ...]
    """The rows' columns of the positions (stiffness), their rates (damping) and the
    velocities: A's rows k..n."""
    low_lag: tuple[np.ndarray, ...]
    """``low`` and the columns of the 8 slip lags."""
    positions: list[str]
    slip_columns: np.ndarray
    """The kinematic slips' columns of the positions, their rates and the velocities."""
    eye_rows: np.ndarray
    eye_cols: np.ndarray
    """Where E^-1 A's identity block (dP' = dPdot) sits."""
    lag_diagonal: tuple[np.ndarray, np.ndarray]
    """The lag states' diagonal (-1/tau) in E^-1 A."""


def _participation(vl: np.ndarray, vr: np.ndarray, wi: np.ndarray,
                   rows: tuple[int, ...]) -> np.ndarray:
    """The summed participation of the states ``rows`` in each mode, from LAPACK's real
    packing of the left (``vl``) and right (``vr``) eigenvectors.

    The participation factor of state i in mode j is p_ij = l_ji r_ij with l_j the row of
    R^-1 (Verghese, Perez-Arriaga & Schweppe, IEEE Trans. PAS-101, 1982); l_j is LAPACK's
    left eigenvector u_j^H scaled by 1 / (u_j^H r_j), so the factors normalised to a unit
    sum over the states are |u_ij| |r_ij| / sum_i |u_ij| |r_ij|, with no inverse. A complex
    pair's moduli squared, v_j^2 + v_{j+1}^2, are both modes' (summed by one product)."""
    sq_l, sq_r = vl * vl, vr * vr
    pair = np.flatnonzero(wi > 0)
    if pair.size:
        both = np.eye(len(wi))
        both[pair + 1, pair] = 1.0
        both[pair, pair + 1] = 1.0
        sq_l, sq_r = sq_l @ both, sq_r @ both
    part = np.sqrt(sq_l * sq_r)
    return part[list(rows)].sum(axis=0) / np.maximum(part.sum(axis=0), 1e-300)


_ANALYSERS: dict[int, tuple[Any, StabilityAnalyser]] = {}
"""Analysers by ``id`` of their QSS model, with a weak reference proving the id still names
that model (QSSModel is an unhashable dataclass)."""
_ANALYSERS_LOCK = threading.Lock()


def analyser_for(model: Any, compile: Callable[[Any], Any] | None = None
                 ) -> StabilityAnalyser:
    """The analyser of a :class:`~sbtv.model.vehicle.QSSModel`'s structure, built once per
    model (``compile``: see :class:`StabilityAnalyser`)."""
    with _ANALYSERS_LOCK:
        hit = _ANALYSERS.get(id(model))
        if hit is not None and hit[0]() is model:
            return hit[1]
        for key in [k for k, (ref, _) in _ANALYSERS.items() if ref() is None]:
            del _ANALYSERS[key]
        an = StabilityAnalyser(model.template, compile, model.structure)
        _ANALYSERS[id(model)] = (weakref.ref(model), an)
        return an
