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
from sbtv.model.kinematics import (
    contact_geometry,
    corner_pose,
    design_loaded_radius,
    design_points,
    rot_x,
    rot_y,
    rot_z,
    steer_angle,
)
from sbtv.model.linkage import corner_pose as linkage_pose
from sbtv.model.linkage import force_elements as linkage_elements
from sbtv.model.params import Vehicle
from sbtv.model.tyre import tmeasy

WHEELS = (1, 2, 3, 4)
"""Wheel indices as in the thesis: 1 FL, 2 FR, 3 RL, 4 RR."""
_CORNERS = {1: ("front", 1), 2: ("front", -1), 3: ("rear", 1), 4: ("rear", -1)}

STATE_NAMES = ["heave", "roll", "pitch", "z1", "z2", "z3", "z4", "rack",
               "omega1", "omega2", "omega3", "omega4", "sideslip", "yaw_rate", "speed_rate"]
STATE_UNITS = ["m", "rad", "rad", "m", "m", "m", "m", "m",
               "rad/s", "rad/s", "rad/s", "rad/s", "rad", "rad/s", "m/s^2"]
INPUT_NAMES = ["motor_torque_left", "motor_torque_right", "brake_torque", "rack_force"]
INPUT_UNITS = ["N m", "N m", "N m", "N"]
OPERATING_NAMES = ["speed", "mu"]
OPERATING_UNITS = ["m/s", "-"]
RESIDUAL_NAMES = ["chassis_x", "chassis_y", "chassis_z", "chassis_roll", "chassis_pitch",
                  "chassis_yaw", "susp1", "susp2", "susp3", "susp4", "rack",
                  "spin1", "spin2", "spin3", "spin4"]

NUMERICAL_SLIP_SPEED = 0.01
"""v_N in the slip denominators r_D|Omega| + v_N (m/s), Rill; range 0.01-0.5 in the notes."""
FZ_SMOOTH = 5e-4
"""Tyre deflection (m) over which F_z = c_z max(dz, 0) is rounded: error c_z*w/2 = 75 N at
lift-off, < 1 N at the static deflection."""
BUMP_STOP_SMOOTH = 2e-3
"""Travel (m) over which the bump-stop contact is rounded."""
SPIN_SIGN_EPS = 1e-2
"""Regularisation of |Omega| in the slip denominator (rad/s)."""


_CSE = {"cse": True}
"""Common subexpressions of the model's graph merged when its Functions are made: the
kinematics' derivatives repeat subgraphs (the hardpoint linkages' Newton steps most), and
every NLP Function inlines this graph (exact: merged nodes compute the same operation on the
same operands)."""


def smooth_pos(x: Any, width: float) -> Any:
    """C-infinity positive part 0.5 (x + sqrt(x^2 + w^2)); error w/2 at 0, w^2/(4x) far."""
    return 0.5 * (x + ca.sqrt(x**2 + width**2))


def kingpin_moment(axis_point: Any, axis_dir: Any, contact: Any, force: Any, torque: Any
                   ) -> Any:
    """Moment about the kingpin axis of a force at ``contact`` plus a free ``torque`` (N m).

    ``T_K = e_S . [(P - K) x F + M]`` (notes §3). For the tyre loads of one wheel this
    gives the thesis' steering torques (eqs. 7.1-7.4): lateral force times caster plus
    pneumatic trail, drive force times the kingpin offset at wheel-centre height (pass
    the drive torque in ``torque``), friction-brake force times the scrub radius, and
    the vertical-force term from caster and kingpin inclination. Projections use the
    axis direction exactly, so the levers carry the factor e_S,z (about cos nu cos
    sigma) where eq. (7.1) writes cos tau and eq. (7.3) writes 1/cos sigma.
    """
    return ca.dot(axis_dir, ca.cross(contact - axis_point, force) + torque)


def _solved(exprs: list[Any], implicit: list[tuple[Any, Any, Any]], q: Any, q_actual: Any
            ) -> list[Any]:
    """``exprs`` with the linkages' unknowns replaced by their solved values (functions of
    q), then q by the state: each in one substitution, so that the expressions keep their
    shared subgraphs."""
    if implicit:
        exprs = ca.substitute(exprs, [y for y, _, _ in implicit],
                              [v for _, v, _ in implicit])
    return ca.substitute(exprs, [q], [q_actual])


def _vee(m: Any) -> Any:
    return ca.vertcat(m[2, 1], m[0, 2], m[1, 0])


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
        r, o = r.ravel(), o.ravel()
        return dict(zip(self.residual_names, r, strict=True)), dict(
            zip(self.output_names, o, strict=True))

    def design_state(self, speed: float, veh: Vehicle) -> np.ndarray:
        """Design-position straight-running state of ``veh`` at ``speed`` (free rolling
        guess)."""
        x = np.zeros(len(self.state_names))
        for i in WHEELS:
            axle = _CORNERS[i][0]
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


DYN_POSITIONS = ["heave", "roll", "pitch", "z1", "z2", "z3", "z4", "rack"]
"""The position states of the linearised equations of motion (:func:`build_dynamic_residual`),
entries of STATE_NAMES; their rates and accelerations are the first 16 ``dyn`` inputs."""
DYN_VELOCITIES = ["sideslip", "yaw_rate", "omega1", "omega2", "omega3", "omega4"]
"""The velocity states (entries of STATE_NAMES); the rates of side slip, yaw rate and the
wheel spins beyond their QSS values are the last 6 ``dyn`` inputs."""
LAG_NAMES = [f"sx{i}_lag" for i in WHEELS] + [f"sy{i}_lag" for i in WHEELS]
"""The tyres' lagged slips beyond the kinematic ones (s_lagged - s_kinematic, the last 8
``dyn`` inputs): the states of the first-order tyre dynamics (:mod:`sbtv.model.stability`)."""
DYN_NAMES = ([f"{n}_rate" for n in DYN_POSITIONS] + [f"{n}_acc" for n in DYN_POSITIONS]
             + ["sideslip_rate", "yaw_acc"] + [f"omega{i}_acc" for i in WHEELS]
             + LAG_NAMES)
_Q_OF_POSITION = [2, 3, 4, 6, 7, 8, 9, 10]
"""Generalised-coordinate index (q) of each DYN_POSITIONS entry (the rear rack, where the
structure has it, is q[11])."""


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
    """The QSS model, or with ``dynamic`` the residual of :func:`build_dynamic_residual`;
    the QSS graph is the same in both (the dynamic terms are added, never substituted,
    so the QSS Function is unchanged by them)."""
    st = structure or ModelStructure.of(vehicle)
    if st.driven_axle != vehicle.powertrain.driven_axle:
        raise ValueError(f"structure {st} does not match the vehicle's powertrain axle "
                         f"{vehicle.powertrain.driven_axle!r}")
    state_names, input_names = st.state_names(), st.input_names()
    names = vehicle.numeric_paths()
    p = ca.SX.sym("p", len(names))
    veh = vehicle.replace_numeric({n: p[i] for i, n in enumerate(names)})
    x = ca.SX.sym("x", len(state_names))
    u_in = ca.SX.sym("u", len(input_names))
    op = ca.SX.sym("op", len(OPERATING_NAMES))
    sv = {n: x[i] for i, n in enumerate(state_names)}
    iv = {n: u_in[i] for i, n in enumerate(input_names)}
    speed, mu = op[0], op[1]
    g = veh.gravity
    g_vec = ca.vertcat(0, 0, -g)
    dyn = ca.SX.sym("dyn", len(dyn_names(st))) if dynamic else None
    q_of_position = _Q_OF_POSITION + ([11] if st.rear_rack else [])
    n_pos = len(q_of_position)

    # generalised coordinates: x, y, z, roll, pitch, yaw, z1..z4, u (and the rear rack)
    nq = 12 if st.rear_rack else 11
    q = ca.SX.sym("q", nq)
    q_actual = ca.vertcat(0, 0, sv["heave"], sv["roll"], sv["pitch"], 0,
                          sv["z1"], sv["z2"], sv["z3"], sv["z4"], sv["rack"],
                          *([sv["rack_rear"]] if st.rear_rack else []))
    origin = q[0:3]
    rot = rot_z(q[5]) @ rot_y(q[4]) @ rot_x(q[3])

    implicit: list[tuple[Any, Any, Any]] = []
    """(unknowns y, their solved value, dy/dq) of the loop-closure linkages: the model is
    written in y and differentiated with dy/dq by the implicit-function theorem; the solved
    values go in last (sbtv.model.linkage.Implicit)."""

    def jac_t(expr: Any) -> Any:
        """Total Jacobian by q: directly and through the linkages' unknowns."""
        out = ca.jacobian(expr, q)
        for y, _, dydq in implicit:
            if ca.depends_on(expr, y):
                out += ca.jacobian(expr, y) @ dydq
        return out

    def at_design(exprs: list[Any]) -> list[Any]:
        """``exprs`` at the design position (q = 0, where every linkage's unknowns are 0)."""
        ys = [y for y, _, _ in implicit]
        return ca.substitute(exprs, [q, *ys], [ca.DM.zeros(nq), *(0 * y for y in ys)])

    def jac_v(pos: Any) -> Any:
        return jac_t(pos)  # 3 x nq partial velocities

    def jac_w(r_mat: Any) -> Any:
        dr_all = jac_t(ca.vec(r_mat))
        cols = []
        for k in range(nq):
            dr = ca.reshape(dr_all[:, k], 3, 3)
            cols.append(_vee(dr @ r_mat.T))
        return ca.horzcat(*cols)  # 3 x nq partial angular velocities

    # ---------------------------------------------------------------- masses
    m_tot = veh.chassis.total_mass
    m_up = {i: getattr(veh, _CORNERS[i][0]).upright_mass for i in WHEELS}
    m_wh = {i: getattr(veh, _CORNERS[i][0]).wheel_mass for i in WHEELS}
    m_c = m_tot - sum(m_up[i] + m_wh[i] for i in WHEELS)
    g_ref = ca.vertcat(-veh.chassis.cog_x, 0, veh.chassis.cog_height)  # total CoG, frame F

    poses, deltas, links = {}, {}, {}
    for i in WHEELS:
        axle, side = _CORNERS[i]
        rack = q[10] if axle == "front" else (q[11] if st.rear_rack else ca.SX(0.0))
        if getattr(veh, axle).kinematics == "hardpoints":
            # the linkage gives the pose of (z, u); the steer angle is the wheel's heading
            poses[i], links[i] = linkage_pose(veh, axle, side, q[5 + i], rack, implicit=True)
            imp = links[i].implicit
            if imp is not None:
                cols = [ca.DM.zeros(imp.dy.shape[0], 1)] * nq
                cols[5 + i] = imp.dy[:, 0]
                if not isinstance(rack, ca.SX) or not rack.is_constant():
                    cols[10 if axle == "front" else 11] = imp.dy[:, 1]
                implicit.append((imp.y, imp.value, ca.horzcat(*cols)))
            heading = contact_geometry(poses[i].wheel_centre, poses[i].orientation[:, 1])
            deltas[i] = ca.atan2(heading["e_x"][1], heading["e_x"][0])
            continue
        if axle == "front":
            deltas[i] = steer_angle(veh, side, q[10])
        elif st.rear_rack:
            deltas[i] = steer_angle(veh, side, q[11], "rear")
        else:
            deltas[i] = ca.SX(0.0)
        poses[i] = corner_pose(veh, axle, side, q[5 + i], deltas[i])
    design_w = dict(zip(WHEELS, at_design([poses[i].wheel_centre for i in WHEELS]),
                        strict=True))
    motor_w = {i: design_points(veh, *_CORNERS[i])["w0"] for i in WHEELS}
    """Wheel centres at design without spacer and wheel offset: where the motors sit."""
    s_c = (m_tot * g_ref - sum((m_up[i] + m_wh[i]) * design_w[i] for i in WHEELS)) / m_c

    # ---------------------------------------------------------------- kinematics (H frame)
    c_pos = origin + rot @ s_c
    gpt = origin + rot @ g_ref
    w_pos = {i: origin + rot @ poses[i].wheel_centre for i in WHEELS}
    r_up = {i: rot @ poses[i].orientation for i in WHEELS}
    J_c, Jw_c = jac_v(c_pos), jac_w(rot)
    J_w = {i: jac_v(w_pos[i]) for i in WHEELS}
    Jw_u = {i: jac_w(r_up[i]) for i in WHEELS}

    beta, r_yaw, v_dot = sv["sideslip"], sv["yaw_rate"], sv["speed_rate"]
    omega = ca.vertcat(0, 0, r_yaw)
    v_g = speed * ca.vertcat(ca.cos(beta), ca.sin(beta), 0)
    a_g = ca.vertcat(v_dot * ca.cos(beta) - r_yaw * speed * ca.sin(beta),
                     v_dot * ca.sin(beta) + r_yaw * speed * ca.cos(beta), 0)

    def acc(pt: Any, jac: Any) -> Any:
        """Acceleration of the body point ``pt`` with partial velocities ``jac``."""
        a = a_g + ca.cross(omega, ca.cross(omega, pt - gpt))
        if dyn is not None:
            jp = jac[:, q_of_position]
            a += (jp @ pdd + 2 * ca.cross(omega, jp @ pd) - ca.cross(omega, j_g @ pd)
                  + ca.cross(ca.vertcat(0, 0, r_dot), pt - gpt)
                  + speed * beta_dot * ca.vertcat(-ca.sin(beta), ca.cos(beta), 0))
        return a

    def vel(pt: Any) -> Any:
        return v_g + ca.cross(omega, pt - gpt)

    def body_rates(jw: Any) -> tuple[Any, Any]:
        """Angular velocity and acceleration of a body with partial angular velocities
        ``jw`` (3 x nq): the yaw frame's, plus the motion away from the QSS state."""
        if dyn is None:
            return omega, ca.SX.zeros(3)
        jp = jw[:, q_of_position]
        return (omega + jp @ pd,
                ca.vertcat(0, 0, r_dot) + jp @ pdd + ca.cross(omega, jp @ pd))

    if dyn is not None:
        pd, pdd = dyn[0:n_pos], dyn[n_pos:2 * n_pos]
        beta_dot, r_dot = dyn[2 * n_pos], dyn[2 * n_pos + 1]
        spin_acc = dyn[2 * n_pos + 2:2 * n_pos + 6]
        lag = dyn[2 * n_pos + 6:2 * n_pos + 14]
        j_g = jac_v(gpt)[:, q_of_position]
    kinematic_slips: list[Any] = [None] * 8

    gen = ca.SX.zeros(nq)
    spin_res = []
    outputs: dict[str, tuple[Any, str]] = {}

    # ---------------------------------------------------------------- chassis body
    ch = veh.chassis
    theta_f = ca.vertcat(ca.horzcat(ch.ixx, 0, -ch.ixz), ca.horzcat(0, ch.iyy, 0),
                         ca.horzcat(-ch.ixz, 0, ch.izz))
    theta_c = rot @ theta_f @ rot.T
    # Any: CasADi 3.8.2's stubs type vertcat(0, 0, -g) as DM, so SX += SX would not check
    f_c: Any = m_c * g_vec
    m_cc = ca.SX.zeros(3)
    aero = veh.aero
    q_dyn = 0.5 * aero.air_density * aero.frontal_area * speed**2
    drag = -aero.drag_coefficient * q_dyn * ca.vertcat(ca.cos(beta), ca.sin(beta), 0)
    cp_pt = origin + rot @ ca.vertcat(-ch.cog_x, 0, aero.centre_of_pressure_height)
    f_c += drag
    m_cc += ca.cross(cp_pt - c_pos, drag)
    for coeff, x_ax in ((aero.lift_coefficient_front, 0.0),
                        (aero.lift_coefficient_rear, -veh.wheelbase)):
        lift = ca.vertcat(0, 0, coeff * q_dyn)
        pt = origin + rot @ ca.vertcat(x_ax, 0, ch.cog_height)
        f_c += lift
        m_cc += ca.cross(pt - c_pos, lift)
    outputs["drag_force"] = (-aero.drag_coefficient * q_dyn, "N")

    # ---------------------------------------------------------------- powertrain, brakes
    pt_ = veh.powertrain
    motor_wheels = st.motor_wheels()
    motor = {i: iv[name] for i, (name, _) in motor_wheels.items()}
    omega_w = {i: sv[f"omega{i}"] for i in WHEELS}
    omega_dot = {i: omega_w[i] * v_dot / speed for i in WHEELS}
    if dyn is not None:
        omega_dot = {i: omega_dot[i] + spin_acc[i - 1] for i in WHEELS}
    t_drive: dict[int, Any] = {}
    for i in WHEELS:
        if i in motor:
            mg = getattr(veh, motor_wheels[i][1])  # this wheel's motor data
            t_drive[i] = (mg.gear_efficiency * mg.gear_ratio * motor[i]
                          - mg.gear_ratio**2 * mg.rotor_inertia * omega_dot[i])
            outputs[f"motor_speed{i}"] = (mg.gear_ratio * omega_w[i], "rad/s")
            outputs[f"motor_power{i}"] = (mg.gear_ratio * omega_w[i] * motor[i], "W")
        else:
            t_drive[i] = 0.0
    bshare = veh.brakes.front_share
    t_brake = {i: iv["brake_torque"] * (bshare if i <= 2 else 1 - bshare) / 2 for i in WHEELS}
    if st.brake_by_wire:  # one torque per wheel (the balanced one is then held at zero)
        t_brake = {i: t_brake[i] + iv[f"brake_torque{i}"] for i in WHEELS}

    # ---------------------------------------------------------------- corners
    for i in WHEELS:
        axle_name, side = _CORNERS[i]
        ax = getattr(veh, axle_name)
        tp = ax.tyre
        w_i = w_pos[i]
        e_yw = r_up[i][:, 1]
        geo = contact_geometry(w_i, e_yw)
        p_i = geo["p"]
        dz = tp.unloaded_radius - geo["r_s"]
        fz = tp.vertical_stiffness * smooth_pos(dz, FZ_SMOOTH)
        r_dyn = (2 * tp.unloaded_radius + geo["r_s"]) / 3
        v_p = vel(p_i)
        if dyn is not None:  # the upright point at the contact
            v_p += (J_w[i][:, q_of_position] @ pd
                    + ca.cross(Jw_u[i][:, q_of_position] @ pd, p_i - w_i))
        vx, vy = ca.dot(geo["e_x"], v_p), ca.dot(geo["e_y"], v_p)
        om = omega_w[i]
        v_t = r_dyn * ca.sqrt(om**2 + SPIN_SIGN_EPS**2) + NUMERICAL_SLIP_SPEED
        sx = (r_dyn * om - vx) / v_t
        sy = -vy / v_t
        if dyn is not None:  # the tyre sees its lagged slip (first-order tyre dynamics)
            kinematic_slips[i - 1], kinematic_slips[i + 3] = sx, sy
            sx, sy = sx + lag[i - 1], sy + lag[i + 3]
        # the wheel's angular velocity about the road normal: the yaw frame's (plus the
        # upright's motion in the dynamic residual) and the spin's share through camber
        w_up, alpha_up = body_rates(Jw_u[i])
        # the upright's turn rate plus the camber spin, this discounted by the camber
        # reduction factor (Pacejka, Tire and Vehicle Dynamics, 2012, sec. 4.3.3)
        omega_n = w_up[2] + (1 - tp.camber_spin_reduction) * om * e_yw[2]
        tyre = tmeasy(tp, fz, sx, sy, om, mu, omega_n=omega_n, axis_z=e_yw[2], v_t=v_t)
        f_tyre = tyre["fx"] * geo["e_x"] + tyre["fy"] * geo["e_y"] + fz * ca.DM([0, 0, 1])
        m_tyre = tyre["mz"] * ca.DM([0, 0, 1]) + tyre["ty"] * e_yw

        # upright: gravity and brake reaction; isotropic inertia -> no Euler term
        a_w = acc(w_i, J_w[i])
        f_up = m_up[i] * (g_vec - a_w)
        m_upr = t_brake[i] * e_yw
        if dyn is not None:
            m_upr -= ax.upright_inertia * alpha_up  # isotropic: no gyroscopic term
        gen += J_w[i].T @ f_up + Jw_u[i].T @ m_upr
        # wheel
        it, isp = ax.wheel_tilt_inertia, ax.wheel_spin_inertia
        theta_w = it * ca.DM.eye(3) + (isp - it) * (e_yw @ e_yw.T)
        if dyn is None:
            w_abs = omega + om * e_yw
            alpha_w = omega_dot[i] * e_yw + ca.cross(omega, om * e_yw)
        else:
            w_abs = w_up + om * e_yw
            alpha_w = omega_dot[i] * e_yw + alpha_up + ca.cross(w_up, om * e_yw)
        m_whl = (ca.cross(p_i - w_i, f_tyre) + m_tyre + (t_drive[i] - t_brake[i]) * e_yw
                 - theta_w @ alpha_w - ca.cross(w_abs, theta_w @ w_abs))
        f_whl = f_tyre + m_wh[i] * (g_vec - a_w)
        gen += J_w[i].T @ f_whl + Jw_u[i].T @ m_whl
        spin_res.append(ca.dot(e_yw, m_whl))
        # motor reaction on the chassis
        if i in motor:
            # the half shaft runs from the inboard joint at the motor (chassis-fixed,
            # half_shaft_length inboard of the wheel centre before spacer and wheel
            # offset: those move the wheel, not the motor) to the outboard joint at the
            # wheel centre. An ideal constant-velocity joint articulates freely about every
            # axis in its bisector plane, so the moment it passes lies along the bisector
            # e_b of shaft e_d and spin axis e_y; its spin component is T, so it is
            # T e_b / cos(beta/2) = T (e_d + e_y) / (1 + e_d . e_y) (Seherr-Thoss,
            # Schmelz & Aucktor, Universal Joints and Driveshafts, 2006, ch. 1). The wheel
            # bearing passes T e_y to the wheel; the upright takes the secondary couple,
            # T tan(beta/2) normal to e_y, which a steered or travelled wheel turns into a
            # moment about the kingpin axis (torque steer); the chassis takes the reaction.
            # (The massless shaft carries this moment end to end: the joints' forces that
            # an inboard couple of another angle would add are left out, of order
            # T |beta_in - beta_out| / (2 L) at the wheel centre.)
            j_in = origin + rot @ (motor_w[i] - side * ax.half_shaft_length
                                   * ca.DM([0, 1, 0]))
            d_shaft = w_i - j_in
            e_d = side * d_shaft / ca.norm_2(d_shaft)
            e_shaft = e_yw + pt_.half_shaft_couple * ((e_d + e_yw) / (1 + ca.dot(e_d, e_yw))
                                                      - e_yw)
            m_cc += -t_drive[i] * e_shaft
            m_upr_shaft = t_drive[i] * (e_shaft - e_yw)
            gen += Jw_u[i].T @ m_upr_shaft
        else:
            e_shaft = e_yw
            m_upr_shaft = ca.SX.zeros(3)

        # kingpin torque (diagnostic, thesis eqs. 7.1-7.5): moment about the axis of the
        # external loads on upright+wheel: tyre force/torques and drive torque
        k_pt = origin + rot @ poses[i].axis_point
        e_s = rot @ poses[i].axis_direction
        t_k = kingpin_moment(k_pt, e_s, p_i, f_tyre, m_tyre + t_drive[i] * e_shaft)
        # ... and of every load on upright+wheel that the rack row of the Jourdain
        # equations sees (adds gravity and inertia; the brake torque is internal)
        t_k_total = ca.dot(e_s, ca.cross(w_i - k_pt, f_whl + f_up) + m_whl + m_upr
                           + m_upr_shaft)

        sin_cam = geo["sin_camber"]
        # the steering axis against the road and the wheel, as a K&C rig reads it
        # (sbtv.model.kc): caster and KPI in the wheel's planes, kingpin offset at
        # wheel-centre height, scrub radius and mechanical trail at the ground
        ex_r, ey_r = geo["e_x"], geo["e_y"]
        k_ground = k_pt - k_pt[2] / e_s[2] * e_s
        k_wc = k_pt + (w_i[2] - k_pt[2]) / e_s[2] * e_s
        outputs.update({
            f"caster{i}": (ca.atan2(-ca.dot(e_s, ex_r), e_s[2]), "rad"),
            f"kpi{i}": (ca.atan2(-side * ca.dot(e_s, ey_r), e_s[2]), "rad"),
            f"kingpin_offset{i}": (side * ca.dot(w_i - k_wc, ey_r), "m"),
            f"scrub_radius{i}": (side * ca.dot(p_i - k_ground, ey_r), "m"),
            f"mech_trail{i}": (ca.dot(k_ground - p_i, ex_r), "m"),
            f"wheel_travel{i}": (poses[i].wheel_centre[2] - design_w[i][2], "m"),
        })
        outputs.update({
            f"fz{i}": (fz, "N"), f"fx{i}": (tyre["fx"], "N"), f"fy{i}": (tyre["fy"], "N"),
            f"mz{i}": (tyre["mz"], "N m"), f"sx{i}": (sx, "-"), f"sy{i}": (sy, "-"),
            f"slip_angle{i}": (ca.atan2(-vy, vx), "rad"),
            f"steer{i}": (ca.atan2(geo["e_x"][1], geo["e_x"][0]), "rad"),
            f"camber{i}": (-side * ca.asin(sin_cam), "rad"),  # ISO: > 0 top outward
            f"wheel_torque{i}": (t_drive[i], "N m"), f"brake_torque{i}": (t_brake[i], "N m"),
            f"kingpin_torque{i}": (t_k, "N m"), f"kingpin_torque_total{i}": (t_k_total, "N m"),
            f"steer_rate{i}": (jac_t(deltas[i])[:, 10 if i <= 2 else nq - 1], "rad/m"),
            f"tyre_peak_force{i}": (tyre["f_peak"], "N"),
            f"contact_x{i}": (p_i[0], "m"), f"contact_y{i}": (p_i[1], "m"),
            f"loaded_radius{i}": (geo["r_s"], "m"),
        })

    # chassis contributions
    a_c = acc(c_pos, J_c)
    gen += J_c.T @ (f_c - m_c * a_c)
    w_c, alpha_c = body_rates(Jw_c)
    if dyn is None:
        gen += Jw_c.T @ (m_cc - ca.cross(omega, theta_c @ omega))
    else:
        gen += Jw_c.T @ (m_cc - theta_c @ alpha_c - ca.cross(w_c, theta_c @ w_c))

    # ---------------------------------------------------------------- force elements
    zz = {i: q[5 + i] for i in WHEELS}
    for i in WHEELS:
        axle_name, side = _CORNERS[i]
        ax = getattr(veh, axle_name)
        mate = i + 1 if side == 1 else i - 1
        share = (1 - veh.chassis.cog_x / veh.wheelbase) if axle_name == "front" else (
            veh.chassis.cog_x / veh.wheelbase)
        # preload that makes the design position the static equilibrium: the tyre load
        # and the unsprung weight act on z_i through the vertical velocity of the
        # upright point at the contact and of the wheel centre (camber gain turns the
        # upright about the axis ground point, so neither ratio is exactly 1)
        pose0 = poses[i]
        w_f = pose0.wheel_centre
        rw = jac_t(w_f)[:, 5 + i]
        rot_rate = _vee(ca.reshape(jac_t(ca.vec(pose0.orientation))[:, 5 + i], 3, 3)
                        @ pose0.orientation.T)
        p_f = contact_geometry(w_f, pose0.orientation[:, 1])["p"]
        ratio_p, ratio_w = at_design([(rw + ca.cross(rot_rate, p_f - w_f))[2], rw[2]])
        preload = m_tot * g * share / 2 * ratio_p - (m_up[i] + m_wh[i]) * g * ratio_w
        if i in links:  # force elements on the linkage's mounts
            el = linkage_elements(veh, axle_name, side, links[i], links[mate], q, 5 + i,
                                  preload, jac=jac_t, at_design=at_design)
            gen -= el["spring"] + el["bump_stop"] + el["arb"]
            outputs[f"suspension_force{i}"] = (
                (el["spring"] + el["bump_stop"] + el["arb"])[5 + i], "N")
            if dyn is not None:
                jd = el["damper_jacobian"][:, q_of_position]
                gen -= el["damper_rate"] * (jd @ pd) * el["damper_jacobian"].T
            continue
        f_el = (preload + ax.spring_rate * zz[i]
                + ax.bump_stop_rate * smooth_pos(zz[i] - ax.bump_stop_gap, BUMP_STOP_SMOOTH)
                + ax.anti_roll_bar_rate * (zz[i] - zz[mate]))
        gen[5 + i] -= f_el
        outputs[f"suspension_force{i}"] = (f_el, "N")
        if dyn is not None:
            gen[5 + i] -= ax.damper_rate * pd[2 + i]
    gen[10] += iv["rack_force"]
    if dyn is not None:
        gen[10] -= veh.steering.rack_mass * pdd[7]
    if st.rear_rack:
        gen[11] += iv["rack_force_rear"]
        if dyn is not None:
            gen[11] -= veh.rear_steering.rack_mass * pdd[8]

    # rows in residual_names() order: the 11 of the thesis' modes, the spins, the rear rack
    residual = ca.vertcat(gen[0:11], *spin_res, gen[11:])
    # q -> the state in one substitution per Function, so that the outputs share the
    # residual's subexpressions (two calls duplicate the graph they have in common)
    if dyn is not None:
        residual, slips = _solved([residual, ca.vertcat(*kinematic_slips)], implicit, q,
                                  q_actual)
        return ca.Function("qss_dynamic", [x, u_in, op, p, dyn], [residual, slips],
                           ["x", "u", "op", "p", "dyn"], ["residual", "slips"], _CSE)

    outputs["ax"] = (a_g[0], "m/s^2")
    outputs["ay"] = (a_g[1], "m/s^2")
    # the same acceleration in the velocity (path) frame: with the side slip held, the
    # velocity turns at the yaw rate, so a_t = v' along the path and a_n = r v across it
    outputs["a_tangential"] = (v_dot, "m/s^2")
    outputs["a_normal"] = (r_yaw * speed, "m/s^2")
    outputs["lateral_velocity"] = (speed * ca.sin(beta), "m/s")
    out_names = list(outputs)
    residual, out_expr = _solved(
        [residual, ca.vertcat(*[outputs[n][0] for n in out_names])], implicit, q, q_actual)
    fn = ca.Function("qss", [x, u_in, op, p], [residual, out_expr],
                     ["x", "u", "op", "p"], ["residual", "out"], _CSE)
    return QSSModel(template=vehicle, function=fn, param_names=names, output_names=out_names,
                    output_units=[outputs[n][1] for n in out_names], structure=st,
                    state_names=state_names, input_names=input_names,
                    residual_names=st.residual_names(), state_units=st.state_units(),
                    input_units=st.input_units())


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
