"""The subsystems of the vehicle equations, each adding its bodies, forces and outputs to a
shared :class:`Context` (the Jourdain sums of :mod:`sbtv.model.vehicle`, whose docstring has
the equations): the corners' kinematics, chassis and aero, powertrain and brakes, a corner's
tyre + upright + wheel, the half shaft, the force elements, the rack.

The steady state and the motion about it are two sets of terms with the same methods
(:class:`SteadyTerms`, :class:`MotionTerms`): the QSS equations use the first, the dynamic
residual of the stability analysis the second, which only *adds* the motion's terms, so the
QSS graph is the same in both and no builder branches on which it is building.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca

from sbtv.model.architecture import ModelStructure
from sbtv.model.kc import axis_geometry, path_geometry
from sbtv.model.kinematics import (
    CornerPose,
    angular_rate,
    contact_geometry,
    corner_pose,
    design_points,
    rot_x,
    rot_y,
    rot_z,
    steer_angle,
)
from sbtv.model.linkage import LinkageState
from sbtv.model.linkage import corner_pose as linkage_pose
from sbtv.model.linkage import force_elements as linkage_elements
from sbtv.model.names import CORNERS, Q_OF_POSITION, WHEELS
from sbtv.model.params import Vehicle
from sbtv.model.tyre import tmeasy

NUMERICAL_SLIP_SPEED = 0.01
"""v_N in the slip denominators r_D|Omega| + v_N (m/s), Rill; range 0.01-0.5 in the notes."""
FZ_SMOOTH = 5e-4
"""Tyre deflection (m) over which F_z = c_z max(dz, 0) is rounded: error c_z*w/2 = 75 N at
lift-off, < 1 N at the static deflection."""
BUMP_STOP_SMOOTH = 2e-3
"""Travel (m) over which the bump-stop contact is rounded."""
SPIN_SIGN_EPS = 1e-2
"""Regularisation of |Omega| in the slip denominator (rad/s)."""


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


@dataclass
class Context:
    """What the builders share: the symbols, the generalised coordinates, the corners' poses
    and partial velocities, and the sums they add to (``gen``: the Jourdain sums per
    generalised coordinate; ``spin``: the wheels' spin rows; ``outputs``: name -> (expression,
    unit)). Made by :meth:`make`; the builders fill the rest in order."""

    veh: Vehicle
    """The vehicle's symbolic twin: every numeric leaf an entry of ``p``."""
    st: ModelStructure
    x: Any
    u_in: Any
    op: Any
    p: Any
    sv: dict[str, Any]
    iv: dict[str, Any]
    q: Any
    q_actual: Any
    nq: int
    origin: Any
    rot: Any
    gen: Any
    spin: list[Any] = field(default_factory=list)
    outputs: dict[str, tuple[Any, str]] = field(default_factory=dict)
    implicit: list[tuple[Any, Any, Any]] = field(default_factory=list)
    """(unknowns y, their solved value, dy/dq) of the loop-closure linkages: the model is
    written in y and differentiated with dy/dq by the implicit-function theorem; the solved
    values go in last (:class:`sbtv.model.linkage.Implicit`)."""
    poses: dict[int, CornerPose] = field(default_factory=dict)
    deltas: dict[int, Any] = field(default_factory=dict)
    links: dict[int, LinkageState] = field(default_factory=dict)
    bodies: dict[str, Any] = field(default_factory=dict)
    """Masses, points, partial velocities, the chassis' applied loads (filled in order)."""

    @classmethod
    def make(cls, vehicle: Vehicle, st: ModelStructure) -> Context:
        """Symbols and generalised coordinates of ``vehicle``'s structure ``st``:
        q = (x, y, z, roll, pitch, yaw, z1..z4, u[, u_rear]), evaluated at the QSS state
        (x = y = yaw = 0 in the yaw frame)."""
        state_names, input_names = st.state_names(), st.input_names()
        names = vehicle.numeric_paths()
        p = ca.SX.sym("p", len(names))
        veh = vehicle.replace_numeric({n: p[i] for i, n in enumerate(names)})
        x = ca.SX.sym("x", len(state_names))
        u_in = ca.SX.sym("u", len(input_names))
        op = ca.SX.sym("op", 2)
        sv = {n: x[i] for i, n in enumerate(state_names)}
        iv = {n: u_in[i] for i, n in enumerate(input_names)}
        nq = 12 if st.rear_rack else 11
        q = ca.SX.sym("q", nq)
        q_actual = ca.vertcat(0, 0, sv["heave"], sv["roll"], sv["pitch"], 0,
                              sv["z1"], sv["z2"], sv["z3"], sv["z4"], sv["rack"],
                              *([sv["rack_rear"]] if st.rear_rack else []))
        return cls(veh=veh, st=st, x=x, u_in=u_in, op=op, p=p, sv=sv,
                   iv=iv, q=q, q_actual=q_actual, nq=nq, origin=q[0:3],
                   rot=rot_z(q[5]) @ rot_y(q[4]) @ rot_x(q[3]), gen=ca.SX.zeros(nq))

    @property
    def speed(self) -> Any:
        return self.op[0]

    @property
    def mu(self) -> Any:
        return self.op[1]

    def jac(self, expr: Any) -> Any:
        """Total Jacobian by q: directly and through the linkages' unknowns."""
        out = ca.jacobian(expr, self.q)
        for y, _, dydq in self.implicit:
            if ca.depends_on(expr, y):
                out += ca.jacobian(expr, y) @ dydq
        return out

    def jac_w(self, r_mat: Any) -> Any:
        """Partial angular velocities (3 x nq) of a body with orientation ``r_mat``."""
        dr_all = self.jac(ca.vec(r_mat))
        return ca.horzcat(*[angular_rate(dr_all[:, k], r_mat) for k in range(self.nq)])

    def at_design(self, exprs: list[Any]) -> list[Any]:
        """``exprs`` at the design position (q = 0, where every linkage's unknowns are 0)."""
        ys = [y for y, _, _ in self.implicit]
        return ca.substitute(exprs, [self.q, *ys], [ca.DM.zeros(self.nq),
                                                    *(0 * y for y in ys)])

    def solved(self, exprs: list[Any]) -> list[Any]:
        """``exprs`` with the linkages' unknowns replaced by their solved values (functions
        of q), then q by the state: each in one substitution, so that the expressions keep
        their shared subgraphs."""
        if self.implicit:
            exprs = ca.substitute(exprs, [y for y, _, _ in self.implicit],
                                  [v for _, v, _ in self.implicit])
        return ca.substitute(exprs, [self.q], [self.q_actual])


# --------------------------------------------------------------------------- motion terms
class SteadyTerms:
    """The QSS state (thesis §5.1): the reference point G moves at speed v and side slip
    beta, the yaw frame turns at r, every body point follows with the frame; no motion away
    from it, so every addition is zero."""

    def __init__(self, ctx: Context) -> None:
        sv, speed = ctx.sv, ctx.speed
        self.beta, self.r_yaw, self.v_dot = sv["sideslip"], sv["yaw_rate"], sv["speed_rate"]
        self.omega = ca.vertcat(0, 0, self.r_yaw)
        self.v_g = speed * ca.vertcat(ca.cos(self.beta), ca.sin(self.beta), 0)
        self.a_g = ca.vertcat(
            self.v_dot * ca.cos(self.beta) - self.r_yaw * speed * ca.sin(self.beta),
            self.v_dot * ca.sin(self.beta) + self.r_yaw * speed * ca.cos(self.beta), 0)
        self.ctx = ctx

    def acc(self, pt: Any, jac: Any) -> Any:
        """Acceleration of the body point ``pt`` with partial velocities ``jac``."""
        gpt = self.ctx.bodies["gpt"]
        return self.a_g + ca.cross(self.omega, ca.cross(self.omega, pt - gpt))

    def vel(self, pt: Any) -> Any:
        """Velocity of the body point ``pt``."""
        return self.v_g + ca.cross(self.omega, pt - self.ctx.bodies["gpt"])

    def body_rates(self, jw: Any) -> tuple[Any, Any]:
        """Angular velocity and acceleration of a body with partial angular velocities
        ``jw`` (3 x nq): the yaw frame's."""
        return self.omega, ca.SX.zeros(3)

    def contact_velocity(self, i: int, p_i: Any, w_i: Any) -> Any:
        """Velocity the motion adds to the upright point at wheel i's contact."""
        return ca.SX.zeros(3)

    def spin_acceleration(self, i: int) -> Any:
        """Spin acceleration of wheel i beyond the QSS one (Omega v'/v)."""
        return 0.0

    def lagged(self, i: int, sx: Any, sy: Any) -> tuple[Any, Any]:
        """The slips wheel i's tyre sees (the kinematic ones)."""
        return sx, sy

    def damping(self, i: int, jac_c: Any = None) -> Any:
        """Generalised force of wheel i's damper (nq-vector); ``jac_c``: the damper's
        compression Jacobian on a linkage (None: the kingpin model's wheel-rate damper)."""
        return ca.SX.zeros(self.ctx.nq)

    def rack_inertia(self, k: int) -> Any:
        """The rack's inertia force on coordinate ``k`` (10: front rack, 11: rear)."""
        return 0.0


class MotionTerms(SteadyTerms):
    """The motion away from the QSS state (the dynamic residual, :func:`sbtv.model.vehicle.
    build_dynamic_residual`): position rates Pdot and accelerations Pddot, side-slip and
    yaw-rate rates, wheel spin accelerations and the tyres' lagged slips, all inputs ``dyn``
    (:func:`sbtv.model.vehicle.dyn_names`)."""

    def __init__(self, ctx: Context, dyn: Any) -> None:
        super().__init__(ctx)
        self.q_of_position = Q_OF_POSITION + ([11] if ctx.st.rear_rack else [])
        n = len(self.q_of_position)
        self.dyn = dyn
        self.pd, self.pdd = dyn[0:n], dyn[n:2 * n]
        self.beta_dot, self.r_dot = dyn[2 * n], dyn[2 * n + 1]
        self.spin_acc = dyn[2 * n + 2:2 * n + 6]
        self.lag = dyn[2 * n + 6:2 * n + 14]
        self.kinematic_slips: list[Any] = [None] * 8
        self._j_g: Any = None

    def acc(self, pt: Any, jac: Any) -> Any:
        """... plus J_X Pddot + 2 w x (J_X Pdot) - w x (J_G Pdot) + rdot e_z x (X - G) +
        v betadot (-sin beta, cos beta, 0)."""
        gpt = self.ctx.bodies["gpt"]
        if self._j_g is None:
            self._j_g = self.ctx.jac(gpt)[:, self.q_of_position]
        jp = jac[:, self.q_of_position]
        om, pd, pdd = self.omega, self.pd, self.pdd
        return super().acc(pt, jac) + (
            jp @ pdd + 2 * ca.cross(om, jp @ pd) - ca.cross(om, self._j_g @ pd)
            + ca.cross(ca.vertcat(0, 0, self.r_dot), pt - gpt)
            + self.ctx.speed * self.beta_dot * ca.vertcat(-ca.sin(self.beta),
                                                          ca.cos(self.beta), 0))

    def body_rates(self, jw: Any) -> tuple[Any, Any]:
        """... plus Jw Pdot, and rdot e_z + Jw Pddot + w x (Jw Pdot)."""
        jp = jw[:, self.q_of_position]
        return (self.omega + jp @ self.pd,
                ca.vertcat(0, 0, self.r_dot) + jp @ self.pdd
                + ca.cross(self.omega, jp @ self.pd))

    def contact_velocity(self, i: int, p_i: Any, w_i: Any) -> Any:
        """The upright point at the contact moves with the upright: J_W Pdot + (Jw Pdot) x
        (P - W)."""
        b, k = self.ctx.bodies, self.q_of_position
        return b["J_w"][i][:, k] @ self.pd + ca.cross(b["Jw_u"][i][:, k] @ self.pd, p_i - w_i)

    def spin_acceleration(self, i: int) -> Any:
        return self.spin_acc[i - 1]

    def lagged(self, i: int, sx: Any, sy: Any) -> tuple[Any, Any]:
        """The tyre sees its lagged slip (first-order tyre dynamics); the kinematic ones are
        the dynamic residual's second output."""
        self.kinematic_slips[i - 1], self.kinematic_slips[i + 3] = sx, sy
        return sx + self.lag[i - 1], sy + self.lag[i + 3]

    def damping(self, i: int, jac_c: Any = None) -> Any:
        ax = getattr(self.ctx.veh, CORNERS[i][0])
        if jac_c is None:  # a wheel-rate damper on z_i
            out = ca.SX.zeros(self.ctx.nq)
            out[5 + i] = ax.damper_rate * self.pd[2 + i]
            return out
        rate, jc = jac_c
        return rate * (jc[:, self.q_of_position] @ self.pd) * jc.T

    def rack_inertia(self, k: int) -> Any:
        steering = self.ctx.veh.steering if k == 10 else self.ctx.veh.rear_steering
        return steering.rack_mass * self.pdd[7 if k == 10 else 8]


# --------------------------------------------------------------------------- subsystems
def corner_kinematics(ctx: Context) -> None:
    """Each corner's upright pose as a function of (z_i, rack): the kingpin model (steer by
    the rack ratio) or the linkage (its steer the wheel's heading; a loop closure's unknowns
    registered for the implicit-function theorem); the mass split and every body's partial
    velocities."""
    veh, st, q, nq = ctx.veh, ctx.st, ctx.q, ctx.nq
    for i in WHEELS:
        axle, side = CORNERS[i]
        rack = q[10] if axle == "front" else (q[11] if st.rear_rack else ca.SX(0.0))
        if getattr(veh, axle).kinematics == "hardpoints":
            ctx.poses[i], ctx.links[i] = linkage_pose(veh, axle, side, q[5 + i], rack,
                                                      implicit=True)
            imp = ctx.links[i].implicit
            if imp is not None:
                cols = [ca.DM.zeros(imp.dy.shape[0], 1)] * nq
                cols[5 + i] = imp.dy[:, 0]
                if axle == "front" or st.rear_rack:
                    cols[10 if axle == "front" else 11] = imp.dy[:, 1]
                ctx.implicit.append((imp.y, imp.value, ca.horzcat(*cols)))
            heading = contact_geometry(ctx.poses[i].wheel_centre,
                                       ctx.poses[i].orientation[:, 1])
            ctx.deltas[i] = ca.atan2(heading["e_x"][1], heading["e_x"][0])
            continue
        if axle == "front":
            ctx.deltas[i] = steer_angle(veh, side, q[10])
        elif st.rear_rack:
            ctx.deltas[i] = steer_angle(veh, side, q[11], "rear")
        else:
            ctx.deltas[i] = ca.SX(0.0)
        ctx.poses[i] = corner_pose(veh, axle, side, q[5 + i], ctx.deltas[i])
    b = ctx.bodies
    m_tot = veh.chassis.total_mass
    b["m_up"] = {i: getattr(veh, CORNERS[i][0]).upright_mass for i in WHEELS}
    b["m_wh"] = {i: getattr(veh, CORNERS[i][0]).wheel_mass for i in WHEELS}
    b["m_c"] = m_tot - sum(b["m_up"][i] + b["m_wh"][i] for i in WHEELS)
    g_ref = ca.vertcat(-veh.chassis.cog_x, 0, veh.chassis.cog_height)  # total CoG, frame F
    b["design_w"] = dict(zip(WHEELS, ctx.at_design([ctx.poses[i].wheel_centre
                                                    for i in WHEELS]), strict=True))
    # wheel centres at design without spacer and wheel offset: where the motors sit
    b["motor_w"] = {i: design_points(veh, *CORNERS[i])["w0"] for i in WHEELS}
    s_c = (m_tot * g_ref - sum((b["m_up"][i] + b["m_wh"][i]) * b["design_w"][i]
                               for i in WHEELS)) / b["m_c"]
    origin, rot = ctx.origin, ctx.rot
    b["c_pos"] = origin + rot @ s_c
    b["gpt"] = origin + rot @ g_ref
    b["w_pos"] = {i: origin + rot @ ctx.poses[i].wheel_centre for i in WHEELS}
    b["r_up"] = {i: rot @ ctx.poses[i].orientation for i in WHEELS}
    b["J_c"], b["Jw_c"] = ctx.jac(b["c_pos"]), ctx.jac_w(rot)
    b["J_w"] = {i: ctx.jac(b["w_pos"][i]) for i in WHEELS}
    b["Jw_u"] = {i: ctx.jac_w(b["r_up"][i]) for i in WHEELS}


def chassis_and_aero(ctx: Context, terms: SteadyTerms) -> None:
    """The sprung body's weight and the aerodynamic drag (at the centre of pressure) and
    lift (at the axles), as the chassis' applied force and moment."""
    veh, b, ch, aero = ctx.veh, ctx.bodies, ctx.veh.chassis, ctx.veh.aero
    # Any: CasADi 3.8.2's stubs type vertcat(0, 0, -g) as DM, so SX += SX would not check
    f_c: Any = b["m_c"] * ca.vertcat(0, 0, -veh.gravity)
    m_cc: Any = ca.SX.zeros(3)
    q_dyn = 0.5 * aero.air_density * aero.frontal_area * ctx.speed**2
    drag = -aero.drag_coefficient * q_dyn * ca.vertcat(ca.cos(terms.beta),
                                                       ca.sin(terms.beta), 0)
    cp_pt = ctx.origin + ctx.rot @ ca.vertcat(-ch.cog_x, 0, aero.centre_of_pressure_height)
    f_c += drag
    m_cc += ca.cross(cp_pt - b["c_pos"], drag)
    for coeff, x_ax in ((aero.lift_coefficient_front, 0.0),
                        (aero.lift_coefficient_rear, -veh.wheelbase)):
        lift = ca.vertcat(0, 0, coeff * q_dyn)
        pt = ctx.origin + ctx.rot @ ca.vertcat(x_ax, 0, ch.cog_height)
        f_c += lift
        m_cc += ca.cross(pt - b["c_pos"], lift)
    b["f_c"], b["m_cc"] = f_c, m_cc
    ctx.outputs["drag_force"] = (-aero.drag_coefficient * q_dyn, "N")


def powertrain_and_brakes(ctx: Context, terms: SteadyTerms) -> None:
    """Drive torques at the wheels (gear, efficiency, the rotor's reflected inertia) of the
    structure's motors and the friction-brake torques (the balance, or by wire)."""
    veh, st, sv, iv, b = ctx.veh, ctx.st, ctx.sv, ctx.iv, ctx.bodies
    motor_wheels = st.motor_wheels()
    motor = {i: iv[name] for i, (name, _) in motor_wheels.items()}
    omega_w = {i: sv[f"omega{i}"] for i in WHEELS}
    omega_dot = {i: omega_w[i] * terms.v_dot / ctx.speed + terms.spin_acceleration(i)
                 for i in WHEELS}
    t_drive: dict[int, Any] = {}
    for i in WHEELS:
        if i in motor:
            mg = getattr(veh, motor_wheels[i][1])  # this wheel's motor data
            t_drive[i] = (mg.gear_efficiency * mg.gear_ratio * motor[i]
                          - mg.gear_ratio**2 * mg.rotor_inertia * omega_dot[i])
            ctx.outputs[f"motor_speed{i}"] = (mg.gear_ratio * omega_w[i], "rad/s")
            ctx.outputs[f"motor_power{i}"] = (mg.gear_ratio * omega_w[i] * motor[i], "W")
        else:
            t_drive[i] = 0.0
    bshare = veh.brakes.front_share
    t_brake = {i: iv["brake_torque"] * (bshare if i <= 2 else 1 - bshare) / 2 for i in WHEELS}
    if st.brake_by_wire:  # one torque per wheel (the balanced one is then held at zero)
        t_brake = {i: t_brake[i] + iv[f"brake_torque{i}"] for i in WHEELS}
    b.update(motor=motor, omega_w=omega_w, omega_dot=omega_dot, t_drive=t_drive,
             t_brake=t_brake)


def corner(ctx: Context, terms: SteadyTerms, i: int) -> None:
    """Wheel i: the tyre (TMeasy at the contact), the upright (gravity, brake reaction,
    inertia) and the wheel (tyre loads, drive and brake torques, inertia and gyroscopic
    terms) in the Jourdain sums, its spin row, the half shaft, and its outputs."""
    veh, b = ctx.veh, ctx.bodies
    axle_name, side = CORNERS[i]
    ax = getattr(veh, axle_name)
    tp = ax.tyre
    g_vec = ca.vertcat(0, 0, -veh.gravity)
    w_i = b["w_pos"][i]
    e_yw = b["r_up"][i][:, 1]
    geo = contact_geometry(w_i, e_yw)
    p_i = geo["p"]
    dz = tp.unloaded_radius - geo["r_s"]
    fz = tp.vertical_stiffness * smooth_pos(dz, FZ_SMOOTH)
    r_dyn = (2 * tp.unloaded_radius + geo["r_s"]) / 3
    v_p = terms.vel(p_i) + terms.contact_velocity(i, p_i, w_i)
    vx, vy = ca.dot(geo["e_x"], v_p), ca.dot(geo["e_y"], v_p)
    om = b["omega_w"][i]
    v_t = r_dyn * ca.sqrt(om**2 + SPIN_SIGN_EPS**2) + NUMERICAL_SLIP_SPEED
    sx, sy = terms.lagged(i, (r_dyn * om - vx) / v_t, -vy / v_t)
    # the wheel's angular velocity about the road normal: the upright's turn rate plus the
    # camber spin, this discounted by the camber reduction factor (Pacejka, Tire and
    # Vehicle Dynamics, 2012, sec. 4.3.3)
    w_up, alpha_up = terms.body_rates(b["Jw_u"][i])
    omega_n = w_up[2] + (1 - tp.camber_spin_reduction) * om * e_yw[2]
    tyre = tmeasy(tp, fz, sx, sy, om, ctx.mu, omega_n=omega_n, axis_z=e_yw[2], v_t=v_t)
    f_tyre = tyre["fx"] * geo["e_x"] + tyre["fy"] * geo["e_y"] + fz * ca.DM([0, 0, 1])
    m_tyre = tyre["mz"] * ca.DM([0, 0, 1]) + tyre["ty"] * e_yw
    t_drive, t_brake = b["t_drive"][i], b["t_brake"][i]
    J_w, Jw_u = b["J_w"][i], b["Jw_u"][i]

    # upright: gravity, brake reaction, isotropic inertia (no gyroscopic term)
    a_w = terms.acc(w_i, J_w)
    f_up = b["m_up"][i] * (g_vec - a_w)
    m_upr = t_brake * e_yw - ax.upright_inertia * alpha_up
    ctx.gen += J_w.T @ f_up + Jw_u.T @ m_upr
    # wheel: it turns with the upright and spins about e_y
    it, isp = ax.wheel_tilt_inertia, ax.wheel_spin_inertia
    theta_w = it * ca.DM.eye(3) + (isp - it) * (e_yw @ e_yw.T)
    w_abs = w_up + om * e_yw
    alpha_w = b["omega_dot"][i] * e_yw + alpha_up + ca.cross(w_up, om * e_yw)
    m_whl = (ca.cross(p_i - w_i, f_tyre) + m_tyre + (t_drive - t_brake) * e_yw
             - theta_w @ alpha_w - ca.cross(w_abs, theta_w @ w_abs))
    f_whl = f_tyre + b["m_wh"][i] * (g_vec - a_w)
    ctx.gen += J_w.T @ f_whl + Jw_u.T @ m_whl
    ctx.spin.append(ca.dot(e_yw, m_whl))
    e_shaft, m_upr_shaft = half_shaft(ctx, i, w_i, e_yw, t_drive)

    # kingpin torque (diagnostic, thesis eqs. 7.1-7.5): moment about the axis of the
    # external loads on upright+wheel: tyre force/torques and drive torque
    k_pt = ctx.origin + ctx.rot @ ctx.poses[i].axis_point
    e_s = ctx.rot @ ctx.poses[i].axis_direction
    t_k = kingpin_moment(k_pt, e_s, p_i, f_tyre, m_tyre + t_drive * e_shaft)
    # ... and of every load on upright+wheel that the rack row of the Jourdain
    # equations sees (adds gravity and inertia; the brake torque is internal)
    t_k_total = ca.dot(e_s, ca.cross(w_i - k_pt, f_whl + f_up) + m_whl + m_upr
                       + m_upr_shaft)
    # the K&C quantities as sbtv kinematics defines them (sbtv.model.kc): the steering
    # axis against the road and the wheel, the path against the body
    axis = axis_geometry(side, w_i, geo, k_pt, e_s)
    pose = ctx.poses[i]  # the path against the body: the chassis-frame pose
    path = path_geometry(veh, axle_name, pose.wheel_centre,
                         contact_geometry(pose.wheel_centre, pose.orientation[:, 1])["p"],
                         ctx.jac(pose.wheel_centre)[:, 5 + i],
                         angular_rate(ctx.jac(ca.vec(pose.orientation))[:, 5 + i],
                                      pose.orientation))
    rack_k = 10 if i <= 2 else ctx.nq - 1
    ctx.outputs.update({
        f"caster{i}": (axis["caster"], "rad"), f"kpi{i}": (axis["kpi"], "rad"),
        f"kingpin_offset{i}": (axis["kingpin_offset"], "m"),
        f"scrub_radius{i}": (axis["scrub_radius"], "m"),
        f"mech_trail{i}": (axis["trail"], "m"),
        f"wheel_travel{i}": (pose.wheel_centre[2] - b["design_w"][i][2], "m"),
        f"roll_centre{i}": (path["roll_centre"], "m"),
        f"anti_brake{i}": (path["anti_brake"], "-"), f"anti_drive{i}": (path["anti_drive"], "-"),
        f"fz{i}": (fz, "N"), f"fx{i}": (tyre["fx"], "N"), f"fy{i}": (tyre["fy"], "N"),
        f"mz{i}": (tyre["mz"], "N m"), f"sx{i}": (sx, "-"), f"sy{i}": (sy, "-"),
        f"slip_angle{i}": (ca.atan2(-vy, vx), "rad"),
        f"steer{i}": (ca.atan2(geo["e_x"][1], geo["e_x"][0]), "rad"),
        f"camber{i}": (-side * ca.asin(geo["sin_camber"]), "rad"),  # ISO: > 0 top outward
        f"wheel_torque{i}": (t_drive, "N m"), f"brake_torque{i}": (t_brake, "N m"),
        f"kingpin_torque{i}": (t_k, "N m"), f"kingpin_torque_total{i}": (t_k_total, "N m"),
        f"steer_rate{i}": (ctx.jac(ctx.deltas[i])[:, rack_k], "rad/m"),
        f"tyre_peak_force{i}": (tyre["f_peak"], "N"),
        f"contact_x{i}": (p_i[0], "m"), f"contact_y{i}": (p_i[1], "m"),
        f"loaded_radius{i}": (geo["r_s"], "m"),
    })


def half_shaft(ctx: Context, i: int, w_i: Any, e_yw: Any, t_drive: Any) -> tuple[Any, Any]:
    """The drive torque's path from an inboard motor: the direction its reaction takes on
    the chassis and the secondary couple on the upright (added to the sums), or the spin
    axis and nothing for a wheel without a motor.

    The half shaft runs from the inboard joint at the motor (chassis-fixed, half_shaft_length
    inboard of the wheel centre before spacer and wheel offset: those move the wheel, not the
    motor) to the outboard joint at the wheel centre. An ideal constant-velocity joint
    articulates freely about every axis in its bisector plane, so the moment it passes lies
    along the bisector e_b of shaft e_d and spin axis e_y; its spin component is T, so it is
    T e_b / cos(beta/2) = T (e_d + e_y) / (1 + e_d . e_y) (Seherr-Thoss, Schmelz & Aucktor,
    Universal Joints and Driveshafts, 2006, ch. 1). The wheel bearing passes T e_y to the
    wheel; the upright takes the secondary couple, T tan(beta/2) normal to e_y, which a
    steered or travelled wheel turns into a moment about the kingpin axis (torque steer);
    the chassis takes the reaction. (The massless shaft carries this moment end to end: the
    joints' forces that an inboard couple of another angle would add are left out, of order
    T |beta_in - beta_out| / (2 L) at the wheel centre.)"""
    b = ctx.bodies
    if i not in b["motor"]:
        return e_yw, ca.SX.zeros(3)
    axle_name, side = CORNERS[i]
    ax = getattr(ctx.veh, axle_name)
    j_in = ctx.origin + ctx.rot @ (b["motor_w"][i] - side * ax.half_shaft_length
                                   * ca.DM([0, 1, 0]))
    d_shaft = w_i - j_in
    e_d = side * d_shaft / ca.norm_2(d_shaft)
    e_shaft = e_yw + ctx.veh.powertrain.half_shaft_couple * (
        (e_d + e_yw) / (1 + ca.dot(e_d, e_yw)) - e_yw)
    b["m_cc"] += -t_drive * e_shaft
    m_upr_shaft = t_drive * (e_shaft - e_yw)
    ctx.gen += b["Jw_u"][i].T @ m_upr_shaft
    return e_shaft, m_upr_shaft


def chassis_body(ctx: Context, terms: SteadyTerms) -> None:
    """The sprung body in the sums: its applied loads (weight, aero, the motors'
    reactions) against its inertia (Euler's equation with the body's angular velocity)."""
    b, ch = ctx.bodies, ctx.veh.chassis
    theta_f = ca.vertcat(ca.horzcat(ch.ixx, 0, -ch.ixz), ca.horzcat(0, ch.iyy, 0),
                         ca.horzcat(-ch.ixz, 0, ch.izz))
    theta_c = ctx.rot @ theta_f @ ctx.rot.T
    a_c = terms.acc(b["c_pos"], b["J_c"])
    ctx.gen += b["J_c"].T @ (b["f_c"] - b["m_c"] * a_c)
    w_c, alpha_c = terms.body_rates(b["Jw_c"])
    ctx.gen += b["Jw_c"].T @ (b["m_cc"] - theta_c @ alpha_c - ca.cross(w_c, theta_c @ w_c))


def force_elements(ctx: Context, terms: SteadyTerms) -> None:
    """Springs (with the preload that makes the design position the static equilibrium),
    bump stops, anti-roll bars and (in motion) dampers: on the z_i rows as wheel rates
    (kingpin model) or through the linkage's mounts (:func:`sbtv.model.linkage.
    force_elements`)."""
    veh, q, b = ctx.veh, ctx.q, ctx.bodies
    g = veh.gravity
    for i in WHEELS:
        axle_name, side = CORNERS[i]
        ax = getattr(veh, axle_name)
        mate = i + 1 if side == 1 else i - 1
        share = (1 - veh.chassis.cog_x / veh.wheelbase) if axle_name == "front" else (
            veh.chassis.cog_x / veh.wheelbase)
        # preload: the tyre load and the unsprung weight act on z_i through the vertical
        # velocity of the upright point at the contact and of the wheel centre (camber gain
        # turns the upright about the axis ground point, so neither ratio is exactly 1)
        pose0 = ctx.poses[i]
        w_f = pose0.wheel_centre
        rw = ctx.jac(w_f)[:, 5 + i]
        rot_rate = angular_rate(ctx.jac(ca.vec(pose0.orientation))[:, 5 + i],
                                pose0.orientation)
        p_f = contact_geometry(w_f, pose0.orientation[:, 1])["p"]
        ratio_p, ratio_w = ctx.at_design([(rw + ca.cross(rot_rate, p_f - w_f))[2], rw[2]])
        preload = (veh.chassis.total_mass * g * share / 2 * ratio_p
                   - (b["m_up"][i] + b["m_wh"][i]) * g * ratio_w)
        if i in ctx.links:
            el = linkage_elements(veh, axle_name, side, ctx.links[i], ctx.links[mate],
                                  5 + i, preload, BUMP_STOP_SMOOTH, jac=ctx.jac,
                                  at_design=ctx.at_design)
            f_el = el["spring"] + el["bump_stop"] + el["arb"]
            ctx.gen -= f_el + terms.damping(i, (el["damper_rate"], el["damper_jacobian"]))
            ctx.outputs[f"suspension_force{i}"] = (f_el[5 + i], "N")
            ctx.outputs[f"spring_ratio{i}"] = (el["spring_ratio"], "-")
            continue
        zi, zm = q[5 + i], q[5 + mate]
        f_z = (preload + ax.spring_rate * zi
               + ax.bump_stop_rate * smooth_pos(zi - ax.bump_stop_gap, BUMP_STOP_SMOOTH)
               + ax.anti_roll_bar_rate * (zi - zm))
        ctx.gen[5 + i] -= f_z
        ctx.gen -= terms.damping(i)
        ctx.outputs[f"suspension_force{i}"] = (f_z, "N")
        ctx.outputs[f"spring_ratio{i}"] = (ca.SX(1.0), "-")  # wheel rates: 1 by definition


def racks(ctx: Context, terms: SteadyTerms) -> None:
    """The rack forces (actuator and friction, the inputs) and, in motion, the racks'
    inertia on their rows (thesis eqs. 2.22-2.26)."""
    ctx.gen[10] += ctx.iv["rack_force"] - terms.rack_inertia(10)
    if ctx.st.rear_rack:
        ctx.gen[11] += ctx.iv["rack_force_rear"] - terms.rack_inertia(11)
