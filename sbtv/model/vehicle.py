"""Nine-body quasi-steady-state (QSS) vehicle equations as CasADi expressions.

Bodies: chassis, four uprights, four wheels (thesis §2.1). Generalised
coordinates (thesis eq. 2.16, yaw-frame form) ``q = [x, y, z, roll, pitch, yaw,
z_1..z_4, u]`` plus the four wheel rotation angles; generalised velocities are
their rates and the wheel spin rates Omega_i (eq. 2.17 with the rack rate added,
§2.2). The equations of motion follow from Jourdain's principle (eqs. 2.3,
2.18-2.21): for every generalised velocity k

    Q_k = sum_bodies [ (dv_b/dz_k)^T (F_b - m_b a_b)
                       + (dw_b/dz_k)^T (T_b - Theta_b alpha_b - w_b x Theta_b w_b) ] = 0,

with the partial velocities dv_b/dz_k, dw_b/dz_k taken by CasADi automatic
differentiation of the body positions and orientations with respect to q. The
rack row (eqs. 2.22-2.26) is the same sum for k = u plus the rack force
(actuator and friction); the reduced rack masses drop out because u'' = 0.
Suspension force elements (springs, anti-roll bars, bump stops) depend only on
the travels z_i, so they enter as Q_zi = -dV/dz_i. Dampers carry no force in a
QSS state (eq. 5.9).

QSS conditions (thesis §5.1). Everything is written in the yaw frame H (z up, x
along the chassis heading, yaw = 0 and x = y = 0 without loss of generality):

* chassis heave, roll, pitch, suspension travels and rack are constant
  (eqs. 5.6-5.9, 5.11-5.15), so all accelerations follow from the motion of the
  kinematic reference point G (chassis-fixed, at the design CoG of the whole
  vehicle) and the yaw rate r, with r' = 0 (eq. 5.13);
* G moves with speed v = |v_G| (eq. 5.1, imposed exactly by construction) at the
  side-slip angle beta, v_G = v (cos beta, sin beta, 0), and the speed changes at
  the rate v'. With beta and r held constant while v changes, the acceleration of
  G is

      a_G = (v' cos beta - r v sin beta,  v' sin beta + r v cos beta, 0),

  and a_x, a_y are its components along the chassis heading and across it (an
  accelerometer at G, gravity removed). At v' = 0 this is the steady corner
  a_y = r v cos beta; a point X of the chassis then accelerates with
  a_X = a_G + r e_z x (r e_z x (X - G));
* wheel spin accelerations from constant slip (eq. 5.5): with all contact-point
  speeds scaling with v'/v, Omega_i' = Omega_i v'/v.

Applied forces: tyre forces and torques at the contact points (TMeasy,
:mod:`sbtv.model.tyre`), gravity on every body, aerodynamic drag at the centre of
pressure and lift at the axles, drive torques of inboard motors acting on the
wheel about its spin axis with the reaction on the chassis (half-shafts), and
friction-brake torques acting between wheel and upright.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sbtv.buffered import densified, in_place
from sbtv.model.architecture import ModelStructure
from sbtv.model.builders import (
    BUMP_STOP_SMOOTH as BUMP_STOP_SMOOTH,  # re-exported: the model's constants live there
)
from sbtv.model.builders import FZ_SMOOTH as FZ_SMOOTH
from sbtv.model.builders import NUMERICAL_SLIP_SPEED as NUMERICAL_SLIP_SPEED
from sbtv.model.builders import SPIN_SIGN_EPS as SPIN_SIGN_EPS
from sbtv.model.builders import (
    Context,
    MotionTerms,
    SteadyTerms,
    chassis_and_aero,
    chassis_body,
    corner,
    corner_kinematics,
    force_elements,
    powertrain_and_brakes,
    racks,
)
from sbtv.model.builders import kingpin_moment as kingpin_moment
from sbtv.model.builders import smooth_pos as smooth_pos
from sbtv.model.kinematics import (
    design_loaded_radius,
)
from sbtv.model.names import (
    CORNERS,
    DYN_POSITIONS,
    INPUT_NAMES,
    INPUT_UNITS,
    LAG_NAMES,
    RESIDUAL_NAMES,
    STATE_NAMES,
    STATE_UNITS,
    WHEELS,
)
from sbtv.model.names import (
    DYN_NAMES as DYN_NAMES,  # re-exported: the equations' names are read from here too
)
from sbtv.model.names import DYN_VELOCITIES as DYN_VELOCITIES
from sbtv.model.names import OPERATING_UNITS as OPERATING_UNITS
from sbtv.model.params import Vehicle

_CSE = {"cse": True}
"""Common subexpressions of the model's graph merged when its Functions are made: the
kinematics' derivatives repeat subgraphs (the hardpoint linkages' Newton steps most), and
every NLP Function inlines this graph (exact: merged nodes compute the same operation on the
same operands)."""


@dataclass
class QSSModel:
    """The QSS equations of one vehicle structure as CasADi Functions.

    Every numeric vehicle parameter is a CasADi parameter (``param_names`` in
    :meth:`Vehicle.numeric_paths` order), so one model serves every parameter
    value; structure (which axle is driven) is fixed at build time.

    Attributes
    ----------
    function : casadi.Function
        ``(x[15], u[4], op[2], p[n]) -> (residual[15], out[m])``; names in
        ``STATE_NAMES``, ``INPUT_NAMES``, ``OPERATING_NAMES``, ``param_names``,
        ``RESIDUAL_NAMES`` and ``output_names``.
    """

    template: Vehicle
    """The vehicle the graph was built from: only its structure counts; no method takes
    its values as a default."""
    function: ca.Function
    param_names: list[str]
    output_names: list[str]
    output_units: list[str]
    structure: ModelStructure = field(default_factory=ModelStructure)
    """What the actuator architecture put in the graph (rear rack, second motors,
    brake-by-wire); the names below follow it."""
    state_names: list[str] = field(default_factory=lambda: list(STATE_NAMES))
    input_names: list[str] = field(default_factory=lambda: list(INPUT_NAMES))
    residual_names: list[str] = field(default_factory=lambda: list(RESIDUAL_NAMES))
    state_units: list[str] = field(default_factory=lambda: list(STATE_UNITS))
    input_units: list[str] = field(default_factory=lambda: list(INPUT_UNITS))
    _vectors: dict[int, tuple[Any, np.ndarray]] = field(default_factory=dict, repr=False,
                                                        compare=False)
    """Parameter vectors of live vehicles by ``id`` (with a weak reference that proves the
    id still names that vehicle): a Vehicle is immutable, and reading its 270 values by
    path took 0.6 ms per envelope point."""

    def param_vector(self, veh: Vehicle) -> np.ndarray:
        """Numeric parameter vector of ``veh`` (a vehicle of this model's structure; the
        template's values are never a default), read-only, computed once per vehicle."""
        hit = self._vectors.get(id(veh))
        if hit is not None and hit[0]() is veh:
            return hit[1]
        vec = np.array([float(veh.get(p)) for p in self.param_names])
        vec.setflags(write=False)
        if len(self._vectors) > 256:  # drop the vehicles that are gone
            for k in [k for k, (ref, _) in self._vectors.items() if ref() is None]:
                del self._vectors[k]
        self._vectors[id(veh)] = (weakref.ref(veh), vec)
        return vec

    def evaluate(self, x: Any, u: Any, speed: float, mu: float, veh: Vehicle
                 ) -> tuple[dict[str, float], dict[str, float]]:
        """Residuals and outputs by name at a numeric point of ``veh`` (evaluated in place,
        :class:`sbtv.buffered.Buffered`: 57 against 170 us a call, the same numbers)."""
        numeric = in_place(self.function, "dense", lambda: densified(self.function))
        r, o = numeric(np.asarray(x, float), np.asarray(u, float),
                       np.array([speed, mu], float), self.param_vector(veh))
        r, o = r.ravel().tolist(), o.ravel().tolist()  # Python floats
        return dict(zip(self.residual_names, r, strict=True)), dict(
            zip(self.output_names, o, strict=True))

    def design_state(self, speed: float, veh: Vehicle) -> np.ndarray:
        """Design-position straight-running state of ``veh`` at ``speed`` (free rolling
        guess)."""
        x = np.zeros(len(self.state_names))
        for i in WHEELS:
            axle = CORNERS[i][0]
            r_s = float(design_loaded_radius(veh, axle))
            r0 = getattr(veh, axle).tyre.unloaded_radius
            x[self.state_names.index(f"omega{i}")] = speed / ((2 * r0 + r_s) / 3)
        return x

    def embed(self, state: dict[str, float], inputs: dict[str, float]
              ) -> tuple[np.ndarray, np.ndarray]:
        """State and input vectors of this structure from values by name (a point of
        another architecture's structure: names it lacks are 0, names this one lacks are
        dropped); for reduction and dominance checks between architectures."""
        return (np.array([state.get(n, 0.0) for n in self.state_names], float),
                np.array([inputs.get(n, 0.0) for n in self.input_names], float))

    def straight_line(self) -> StraightLineModel:
        """The symmetric straight-line reduction (thesis eqs. 5.19-5.24)."""
        return StraightLineModel.from_full(self)


def dyn_positions(structure: ModelStructure) -> list[str]:
    """The position states of the linearised equations of motion of ``structure``:
    :data:`DYN_POSITIONS` and the rear rack where there is one."""
    return [*DYN_POSITIONS, *(["rack_rear"] if structure.rear_rack else [])]


def dyn_names(structure: ModelStructure) -> list[str]:
    """The ``dyn`` inputs of :func:`build_dynamic_residual` for ``structure``
    (:data:`DYN_NAMES` without a rear rack)."""
    pos = dyn_positions(structure)
    return ([f"{n}_rate" for n in pos] + [f"{n}_acc" for n in pos]
            + ["sideslip_rate", "yaw_acc"] + [f"omega{i}_acc" for i in WHEELS] + LAG_NAMES)


def build_qss_model(vehicle: Vehicle, structure: ModelStructure | None = None) -> QSSModel:
    """Build the QSS residual of ``vehicle``'s structure with symbolic parameters.

    Parameters
    ----------
    vehicle : Vehicle
        Supplies the driven axle and the default parameter values.
    structure : ModelStructure, optional
        What the actuator architecture adds to the graph (default: nothing, the thesis'
        modes: :mod:`sbtv.model.architecture`).

    Returns
    -------
    QSSModel
    """
    return _build(vehicle, dynamic=False, structure=structure)  # type: ignore[return-value]


def build_dynamic_residual(vehicle: Vehicle, structure: ModelStructure | None = None
                           ) -> ca.Function:
    """The equations of motion about a QSS state, for their linearisation
    (:mod:`sbtv.model.stability`): ``(x[15], u[4], op[2], p[n], dyn[30]) -> (residual[15],
    slips[8])``,
    the QSS residual (:func:`build_qss_model`) with the terms a motion away from the QSS
    state adds, in the same Jourdain sums:

    * position rates Pdot and accelerations Pddot of DYN_POSITIONS (heave, roll, pitch,
      suspension travels, rack) move every body point X by J_X Pdot (J_X = dX/dq, the
      partial velocities): its velocity gains J_X Pdot and its acceleration
      J_X Pddot + 2 w x (J_X Pdot) - w x (J_G Pdot) + rdot e_z x (X - G) + v betadot
      (-sin beta, cos beta, 0) (w = r e_z: the yaw frame's rotation; G: the reference
      point, whose velocity defines v and beta);
    * body angular velocities gain Jw Pdot, angular accelerations rdot e_z + Jw Pddot +
      w x (Jw Pdot); the wheels' spin accelerations gain omega_i_acc; Euler terms
      Theta alpha + w x Theta w of chassis, uprights (isotropic ``upright_inertia``) and
      wheels;
    * tyre slips see the velocity of the upright point at the contact (wheel-centre
      velocity plus upright rotation), so suspension and steering rates damp through the
      tyres; tyre forces follow slip without lag (no relaxation length);
    * dampers ``damper_rate`` on the travels and the rack's mass ``rack_mass``;
    * the tyres see lagged slips, the kinematic ones plus the last 8 ``dyn`` inputs
      (:data:`LAG_NAMES`); the second output is the kinematic slips (s_x1..4, s_y1..4),
      whose rates drive the lag (:mod:`sbtv.model.stability`).

    Terms of second order in the rates are kept as they fall out; they vanish in the
    linearisation at dyn = 0, where the residual is the QSS one (tested). The speed is
    held (the chassis_x row has no speed acceleration: the longitudinal motion is the
    slow, imposed one of the QSS point).

    With a rear rack (``structure``) its rate and acceleration are two more ``dyn``
    inputs (:func:`dyn_names`)."""
    return _build(vehicle, dynamic=True, structure=structure)  # type: ignore[return-value]


def _build(vehicle: Vehicle, dynamic: bool, structure: ModelStructure | None = None
           ) -> QSSModel | ca.Function:
    """The QSS model, or with ``dynamic`` the residual of :func:`build_dynamic_residual`:
    the subsystems of :mod:`sbtv.model.builders` in order over one context, with the steady
    state's terms or the motion's (which only add to them, so the QSS graph is the same in
    both)."""
    st = structure or ModelStructure.of(vehicle)
    if st.driven_axle != vehicle.powertrain.driven_axle:
        raise ValueError(f"structure {st} does not match the vehicle's powertrain axle "
                         f"{vehicle.powertrain.driven_axle!r}")
    ctx = Context.make(vehicle, st)
    dyn = ca.SX.sym("dyn", len(dyn_names(st))) if dynamic else None
    corner_kinematics(ctx)
    terms = MotionTerms(ctx, dyn) if dyn is not None else SteadyTerms(ctx)
    chassis_and_aero(ctx, terms)
    powertrain_and_brakes(ctx, terms)
    for i in WHEELS:
        corner(ctx, terms, i)
    chassis_body(ctx, terms)
    force_elements(ctx, terms)
    racks(ctx, terms)
    # rows in residual_names() order: the 11 of the thesis' modes, the spins, the rear rack
    gen = ctx.gen
    residual = ca.vertcat(gen[0:11], *ctx.spin, gen[11:])
    if isinstance(terms, MotionTerms):
        residual, slips = ctx.solved([residual, ca.vertcat(*terms.kinematic_slips)])
        return ca.Function("qss_dynamic", [ctx.x, ctx.u_in, ctx.op, ctx.p, terms.dyn],
                           [residual, slips], ["x", "u", "op", "p", "dyn"],
                           ["residual", "slips"], _CSE)
    outputs = ctx.outputs
    outputs["ax"] = (terms.a_g[0], "m/s^2")
    outputs["ay"] = (terms.a_g[1], "m/s^2")
    # the same acceleration in the velocity (path) frame: with the side slip held, the
    # velocity turns at the yaw rate, so a_t = v' along the path and a_n = r v across it
    outputs["a_tangential"] = (terms.v_dot, "m/s^2")
    outputs["a_normal"] = (terms.r_yaw * ctx.speed, "m/s^2")
    outputs["lateral_velocity"] = (ctx.speed * ca.sin(terms.beta), "m/s")
    out_names = list(outputs)
    residual, out_expr = ctx.solved(
        [residual, ca.vertcat(*[outputs[n][0] for n in out_names])])
    fn = ca.Function("qss", [ctx.x, ctx.u_in, ctx.op, ctx.p], [residual, out_expr],
                     ["x", "u", "op", "p"], ["residual", "out"], _CSE)
    return QSSModel(template=vehicle, function=fn, param_names=vehicle.numeric_paths(),
                    output_names=out_names, output_units=[outputs[n][1] for n in out_names],
                    structure=st, state_names=st.state_names(),
                    input_names=st.input_names(), residual_names=st.residual_names(),
                    state_units=st.state_units(), input_units=st.input_units())


# ------------------------------------------------------------------------- straight line
SL_STATE_NAMES = ["heave", "pitch", "z_front", "z_rear", "omega_front", "omega_rear",
                  "speed_rate"]
SL_FROM_FULL = ["heave", "pitch", "z1", "z3", "omega1", "omega3", "speed_rate"]
"""The full-state entry (STATE_NAMES) each reduced state stands for."""
SL_INPUT_NAMES = ["motor_torque", "brake_torque"]
SL_RESIDUAL_ROWS = ["chassis_x", "chassis_z", "chassis_pitch", "susp1", "susp3",
                    "spin1", "spin3"]


def sl_input_names(structure: ModelStructure) -> list[str]:
    """Inputs of the straight-line reduction of ``structure``: one torque per motor pair and
    the balanced brake (:data:`SL_INPUT_NAMES`), then the second motors' torque and the
    brake-by-wire torques per front and rear wheel where present."""
    return [*SL_INPUT_NAMES, *(["motor_torque_second"] if structure.second_motors else []),
            *(["brake_torque_front", "brake_torque_rear"] if structure.brake_by_wire else [])]


@dataclass
class StraightLineModel:
    """Symmetric straight-line reduction (thesis eqs. 5.19-5.24).

    roll = 0, yaw rate = 0, side slip = 0 (eqs. 5.19, 5.20, 5.22, 5.23),
    z_1 = z_2, z_3 = z_4 (5.21), Omega_1 = Omega_2, Omega_3 = Omega_4 (5.24), equal
    motor torques per axle, equal brake torques per axle and centred racks. By mirror
    symmetry the lateral, roll, yaw and rack rows vanish identically and the right-hand
    rows repeat the left-hand ones, so seven rows remain.
    """

    full: QSSModel
    function: ca.Function
    state_names: list[str] = field(default_factory=lambda: list(SL_STATE_NAMES))
    input_names: list[str] = field(default_factory=lambda: list(SL_INPUT_NAMES))
    residual_names: list[str] = field(default_factory=lambda: list(SL_RESIDUAL_ROWS))

    @classmethod
    def from_full(cls, full: QSSModel) -> StraightLineModel:
        """Compose the reduction from the full model's Function."""
        names = sl_input_names(full.structure)
        xs = ca.SX.sym("xs", len(SL_STATE_NAMES))
        us = ca.SX.sym("us", len(names))
        op = ca.SX.sym("op", 2)
        p = ca.SX.sym("p", len(full.param_names))
        xf = cls.expand_state(xs, len(full.state_names))
        uf = cls.expand_inputs(us, full)
        r, o = full.function(xf, uf, op, p)
        rows = [full.residual_names.index(n) for n in SL_RESIDUAL_ROWS]
        fn = ca.Function("qss_straight", [xs, us, op, p], [r[rows], o],
                         ["x", "u", "op", "p"], ["residual", "out"])
        return cls(full=full, function=fn, input_names=names)

    @staticmethod
    def expand_inputs(us: Any, full: QSSModel) -> Any:
        """Full inputs from the reduced ones (SX or numpy): each pair's torque on both of
        its motors, brakes per axle on both wheels, rack forces zero."""
        red = dict(zip(sl_input_names(full.structure), [us[i] for i in range(
            len(sl_input_names(full.structure)))], strict=True))
        wheel_axle = {1: "front", 2: "front", 3: "rear", 4: "rear"}
        parts = []
        for n in full.input_names:
            if n in ("motor_torque_left", "motor_torque_right"):
                parts.append(red["motor_torque"])
            elif n.startswith("motor_torque_"):
                parts.append(red["motor_torque_second"])
            elif n == "brake_torque":
                parts.append(red["brake_torque"])
            elif n.startswith("brake_torque"):
                parts.append(red[f"brake_torque_{wheel_axle[int(n[-1])]}"])
            else:  # rack forces
                parts.append(0.0)
        if isinstance(us, ca.SX | ca.MX | ca.DM):
            return ca.vertcat(*parts)
        return np.array(parts, dtype=float)

    @staticmethod
    def reduce_state(x_full: np.ndarray) -> np.ndarray:
        """The reduced state of a full (numeric) QSS state (the entries of SL_FROM_FULL)."""
        return np.asarray(x_full)[[STATE_NAMES.index(n) for n in SL_FROM_FULL]]

    @staticmethod
    def expand_state(xs: Any, n_full: int = len(STATE_NAMES)) -> Any:
        """Full QSS state from the reduced one (works for SX and numpy); ``n_full`` > 15
        appends the rear rack, centred."""
        h, pitch, zf, zr, of, orr, vd = (xs[i] for i in range(7))
        parts = [h, 0, pitch, zf, zf, zr, zr, 0, of, of, orr, orr, 0, 0, vd]
        parts += [0] * (n_full - len(parts))
        if isinstance(xs, ca.SX | ca.MX | ca.DM):
            return ca.vertcat(*parts)
        return np.array(parts, dtype=float)
