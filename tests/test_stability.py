"""Point stability (sbtv.model.stability): the linearised equations of motion against the
linear bicycle model (its matrices, eigenvalues and the critical speed of an oversteering
car), the mass matrix, mirror invariance, and a self-steering geometry flagged."""

import casadi as ca
import numpy as np
import pytest
from helpers import mirror_point

from sbtv.api import get_problem
from sbtv.model import default_vehicle
from sbtv.model.kinematics import corner_pose
from sbtv.model.stability import StabilityAnalyser
from sbtv.model.tyre import tmeasy
from sbtv.model.vehicle import (
    DYN_NAMES,
    DYN_POSITIONS,
    DYN_VELOCITIES,
    INPUT_NAMES,
    NUMERICAL_SLIP_SPEED,
    RESIDUAL_NAMES,
    SPIN_SIGN_EPS,
    STATE_NAMES,
    build_dynamic_residual,
    build_qss_model,
)
from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings

BASE = default_vehicle()
CORNERS = ((1, "front", 1), (2, "front", -1), (3, "rear", 1), (4, "rear", -1))


def _straight(veh, kph):
    """The straight-running equilibrium (a_x = 0) of ``veh`` at ``kph``."""
    comp = EnvelopeComputer(get_problem(veh), veh, "sbw", kph / 3.6, 1.0, "off",
                            EnvelopeSettings())
    pt = comp.solve_straight(0.0, None, "equilibrium", brake_free=False)
    assert pt.success
    return pt


def _xu(pt):
    return (np.array([pt.state[n] for n in STATE_NAMES]),
            np.array([pt.inputs[n] for n in INPUT_NAMES]))


def _lever(veh, pt):
    """x-distance (m) from the frame origin (front axle centre) back to the reference point G
    at the point's roll and pitch: G = rot_y(pitch) rot_x(roll) (-cog_x, 0, cog_height)."""
    p, r = pt.state["pitch"], pt.state["roll"]
    return veh.chassis.cog_x * np.cos(p) - veh.chassis.cog_height * np.cos(r) * np.sin(p)


BICYCLE_TYRES = {f"{ax}.tyre.{t}": 0.0 for ax in ("front", "rear")
                 for t in ("bore_torque", "camber_force", "combined_trail")}
"""The bicycle model's tyres: side force and aligning torque from side slip alone (no bore
torque from the yaw rate, no camber thrust, no combined-slip trail)."""


def _limit_vehicle(extra=None):
    """The bicycle model's limit: its tyres, no roll steer, camber gain or lateral wheel
    path, stiff suspension and tyres (roll, heave and pitch barely move), light wheels and
    rotors."""
    o = {"powertrain.rotor_inertia": 0.0, **BICYCLE_TYRES}
    for ax in ("front", "rear"):
        o.update({f"{ax}.bump_steer": 0.0, f"{ax}.camber_gain": 0.0,
                  f"{ax}.roll_centre_height": 0.0, f"{ax}.spring_rate": 9.0e5,
                  f"{ax}.anti_roll_bar_rate": 9.0e5, f"{ax}.damper_rate": 6.0e4,
                  f"{ax}.wheel_spin_inertia": 0.05,
                  f"{ax}.tyre.vertical_stiffness": 3.0e7})
    o.update(extra or {})
    return BASE.with_overrides(o)


def _oversteering(veh):
    """Half the rear tyres' cornering stiffness: an oversteering car (v_crit ~117 km/h)."""
    t = BASE.rear.tyre
    return veh.with_overrides({"rear.tyre.dfy0_n": 0.5 * t.dfy0_n,
                               "rear.tyre.dfy0_2n": 0.5 * t.dfy0_2n})


def _bicycle(veh, pt, v, spins_held=False):
    """The linear bicycle model with aligning moments at the point's tyre loads, built
    from the vehicle's parameters alone: ``E [beta', r'] = A [beta, r]`` with the yaw row
    about the reference point G, and its critical speed (inf if understeering).

    Axle side-force and aligning stiffnesses C, C_M = d(F_y, M_z)/d s_y of TMeasy at each
    wheel's load and longitudinal slip; s_y = -v_y / v_t with v_t = r_dyn |Omega| + v_N, so a
    side slip beta gives s_y = -(v beta + x r) / v_t at a contact x ahead of G. With
    ``spins_held`` (as in a block of the linearisation), a yaw rate also changes the
    contact speeds by -y r, so the longitudinal slips by y r / v_t: the yaw row gains
    -sum C_x y^2 / v_t (C_x = dF_x/ds_x, y the contact's lateral position). Yaw inertia:
    sprung body about its CoG, plus the unsprung masses at their design centres, plus the
    wheels' and uprights' own inertias; drag adds -c_d q beta to the side force."""
    ch, l = veh.chassis, veh.wheelbase
    a, b, m = ch.cog_x, l - ch.cog_x, ch.total_mass
    c = {"front": [0.0, 0.0], "rear": [0.0, 0.0]}
    yaw_damping_x = 0.0
    for i, axle, _ in CORNERS:
        tp = getattr(veh, axle).tyre
        sy = ca.SX.sym("sy")
        t = tmeasy(tp, pt.outputs[f"fz{i}"], pt.outputs[f"sx{i}"], sy, pt.state[f"omega{i}"],
                   1.0)
        d = ca.Function("d", [sy], [ca.jacobian(t["fy"], sy), ca.jacobian(t["mz"], sy)])
        r_dyn = (2 * tp.unloaded_radius + pt.outputs[f"loaded_radius{i}"]) / 3
        om = pt.state[f"omega{i}"]
        v_t = r_dyn * np.sqrt(om**2 + SPIN_SIGN_EPS**2) + NUMERICAL_SLIP_SPEED
        scale = v / v_t
        cf, cm = (float(z) * scale for z in d(0.0))
        sx = ca.SX.sym("sx")
        c_x = float(ca.Function("cx", [sx], [ca.jacobian(tmeasy(
            tp, pt.outputs[f"fz{i}"], sx, 0.0, om, 1.0)["fx"], sx)])(pt.outputs[f"sx{i}"]))
        yaw_damping_x += c_x * pt.outputs[f"contact_y{i}"] ** 2 / v_t
        c[axle][0] += cf
        c[axle][1] += cm
    (cf, mf), (cr, mr) = c["front"], c["rear"]
    g = np.array([-a, 0.0, ch.cog_height])
    mass = {ax: getattr(veh, ax).upright_mass + getattr(veh, ax).wheel_mass
            for ax in ("front", "rear")}
    wheels = {(ax, s): np.array(ca.DM(corner_pose(veh, ax, s, 0.0, 0.0).wheel_centre)).ravel()
              for _, ax, s in CORNERS}
    m_c = m - 2 * mass["front"] - 2 * mass["rear"]
    s_c = (m * g - sum(mass[ax] * w for (ax, _), w in wheels.items())) / m_c
    izz = ch.izz + m_c * np.sum((s_c - g)[:2] ** 2) + sum(
        mass[ax] * np.sum((w - g)[:2] ** 2) + getattr(veh, ax).wheel_tilt_inertia
        + getattr(veh, ax).upright_inertia for (ax, _), w in wheels.items())
    drag = veh.aero.drag_coefficient * 0.5 * veh.aero.air_density * veh.aero.frontal_area * v**2
    A = np.array([[-(cf + cr) - drag, -(a * cf - b * cr) / v - m * v],
                  [-(a * cf - b * cr + mf + mr),
                   -(a * a * cf + b * b * cr + a * mf - b * mr) / v
                   - (yaw_damping_x if spins_held else 0.0)]])
    E = np.diag([m * v, izz])
    k1, k2, k2m = cf + cr, a * cf - b * cr, a * cf - b * cr + mf + mr
    k3m = a * a * cf + b * b * cr + a * mf - b * mr
    v_crit = np.sqrt((k1 * k3m - k2 * k2m) / (m * k2m)) if k2m > 0 else np.inf
    return E, A, v_crit


def test_dynamic_residual_is_the_qss_residual_at_rest():
    qm, fd = build_qss_model(BASE), build_dynamic_residual(BASE)
    pv = qm.param_vector(BASE)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = qm.design_state(25.0, BASE) + rng.normal(scale=0.01, size=len(STATE_NAMES))
        u = rng.normal(scale=50.0, size=4)
        r, _ = qm.function(x, u, [25.0, 0.9], pv)
        np.testing.assert_array_equal(np.array(r), np.array(fd(x, u, [25.0, 0.9], pv,
                                                               np.zeros(len(DYN_NAMES)))[0]))


def test_mass_matrix_is_symmetric_positive_definite():
    """-dR/d(accelerations) over the 14 rows of the position and velocity states is the
    generalised mass matrix: symmetric once the side-slip rate column is divided by v (its
    generalised speed is v beta) and the yaw row is taken about G like the yaw-acceleration
    column (Jourdain's yaw row is about the frame origin: about G it gains a F_y), and
    positive definite. With the motor rotors' inertia off: the model applies it as a
    torque -i^2 I_r Omega' about the wheel's spin axis with the reaction on the chassis (the
    rotor's own rotation with the steered upright is not modelled), which enters the rack
    row but not the spin rows' rack column (1.4 kg m of 2.6 here)."""
    veh = BASE.with_overrides({"powertrain.rotor_inertia": 0.0})
    pt = _straight(veh, 80)
    x, u = _xu(pt)
    _, jd, _ = StabilityAnalyser(veh).linearise(x, u, 80 / 3.6, 1.0, veh)
    rows = [RESIDUAL_NAMES.index(n) for n in ("chassis_z", "chassis_roll", "chassis_pitch",
                                               "susp1", "susp2", "susp3", "susp4", "rack",
                                               "chassis_y", "chassis_yaw", "spin1", "spin2",
                                               "spin3", "spin4")]
    cols = [DYN_NAMES.index(f"{n}_acc") for n in DYN_POSITIONS] + list(range(16, 22))
    m = -jd[np.ix_(rows, cols)]
    m[:, len(DYN_POSITIONS)] /= 80 / 3.6  # sideslip_rate -> lateral acceleration
    m[9] += _lever(veh, pt) * m[8]  # yaw row about G
    np.testing.assert_allclose(m, m.T, atol=1e-9 * np.abs(m).max())
    assert np.linalg.eigvalsh(0.5 * (m + m.T)).min() > 0
    # the total mass on the lateral row, the rack's own mass inside the rack's entry
    iy = rows.index(RESIDUAL_NAMES.index("chassis_y"))
    assert m[iy, len(DYN_POSITIONS)] == pytest.approx(veh.chassis.total_mass, rel=1e-12)
    ir = rows.index(RESIDUAL_NAMES.index("rack"))
    assert m[ir, DYN_POSITIONS.index("rack")] > veh.steering.rack_mass


@pytest.mark.parametrize("kph", [60, 150])
def test_lateral_rows_are_the_bicycle_model(kph):
    """Side-slip and yaw rows (yaw about G), side-slip and yaw-rate columns of the
    linearisation: the bicycle model's matrices (everything else held)."""
    veh = _limit_vehicle()
    pt = _straight(veh, kph)
    x, u = _xu(pt)
    jx, jd, _ = StabilityAnalyser(veh).linearise(x, u, kph / 3.6, 1.0, veh)
    E_b, A_b, _ = _bicycle(veh, pt, kph / 3.6, spins_held=True)
    ry, rw = RESIDUAL_NAMES.index("chassis_y"), RESIDUAL_NAMES.index("chassis_yaw")
    lat = jx[ry], jd[ry]
    # the yaw row is Jourdain's for the yaw coordinate about the frame origin (front axle
    # centre): about G it gains a F_y
    yaw = jx[rw] + _lever(veh, pt) * jx[ry], jd[rw] + _lever(veh, pt) * jd[ry]
    cb, cr = STATE_NAMES.index("sideslip"), STATE_NAMES.index("yaw_rate")
    A = np.array([[lat[0][cb], lat[0][cr]], [yaw[0][cb], yaw[0][cr]]])
    E = -np.array([[lat[1][16], lat[1][17]], [yaw[1][16], yaw[1][17]]])
    np.testing.assert_allclose(A, A_b, rtol=2e-3, atol=1e-3 * np.abs(A_b).max())
    np.testing.assert_allclose(E, E_b, rtol=1e-6, atol=1e-6 * np.abs(E_b).max())


def test_lateral_eigenvalues_approach_the_bicycle_models():
    """The full linearisation's two lateral/yaw eigenvalues near the (free-rolling)
    bicycle model's: within 10 % in the limit vehicle at 150 km/h (light wheels: the spins
    follow the contact speeds, so the longitudinal slips a yaw rate causes relax), and
    closer than on the default vehicle."""
    def errors(veh):
        pt = _straight(veh, 150)
        x, u = _xu(pt)
        st = StabilityAnalyser(veh).analyse(x, u, 150 / 3.6, 1.0, veh, "held")
        E_b, A_b, _ = _bicycle(veh, pt, 150 / 3.6)
        lam_b = np.linalg.eigvals(np.linalg.solve(E_b, A_b))
        near = np.array([st.eigenvalues[np.argmin(np.abs(st.eigenvalues - z))] for z in lam_b])
        return float(np.max(np.abs(near - lam_b) / np.abs(lam_b)))

    limit = errors(_limit_vehicle())
    assert limit < 0.10
    assert limit < errors(BASE.with_overrides({"front.bump_steer": 0.0,
                                               "rear.bump_steer": 0.0, **BICYCLE_TYRES}))


@pytest.mark.parametrize("stiff", [True, False])
def test_critical_speed_of_an_oversteering_car(stiff):
    """With the rack held, the largest real part crosses zero within 3 % of the bicycle
    model's critical speed v^2 = (K1 K3 - K2 K2m) / (m K2m) (aligning moments included;
    ~117 km/h), on the limit vehicle and on the default suspension (both with the bicycle
    model's tyres)."""
    veh = _oversteering(_limit_vehicle() if stiff else BASE.with_overrides(
        {"front.bump_steer": 0.0, "rear.bump_steer": 0.0, **BICYCLE_TYRES}))
    an = StabilityAnalyser(veh)

    def max_real(kph):
        x, u = _xu(_straight(veh, kph))
        return an.analyse(x, u, kph / 3.6, 1.0, veh, "held").max_real

    lo, hi = 60.0, 200.0
    assert max_real(lo) < 0 < max_real(hi)
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if max_real(mid) < 0 else (lo, mid)
    v_mb = 0.5 * (lo + hi)
    pt = _straight(veh, v_mb)
    _, _, v_crit = _bicycle(veh, pt, v_mb / 3.6)
    assert v_mb == pytest.approx(3.6 * v_crit, rel=0.03)
    # above it the unstable mode is the lateral/yaw one
    x, u = _xu(_straight(veh, v_mb + 10))
    st = an.analyse(x, u, (v_mb + 10) / 3.6, 1.0, veh, "held")
    assert st.status == "unstable" and st.yaw_margin < 0


@pytest.mark.parametrize("loop", ["held", "open", "closed"])
def test_eigenvalues_are_mirror_invariant(loop):
    import sbtv

    env = sbtv.envelope(BASE, mode="combined", speed_kph=70,
                        settings=EnvelopeSettings(n_initial=3, max_points=8))
    pt = next(p for p in env.points if p.kind == "ay_max")
    x, u = _xu(pt)
    qm = build_qss_model(BASE)
    xm, um = mirror_point(qm, x, u)
    r, _ = qm.function(xm, um, [70 / 3.6, 1.0], qm.param_vector(BASE))
    assert np.abs(np.array(r)).max() < 1e-6 * max(1.0, np.abs(np.array(
        qm.function(x, u, [70 / 3.6, 1.0], qm.param_vector(BASE))[0])).max()) + 1e-3
    an = StabilityAnalyser(BASE)
    a = an.analyse(x, u, 70 / 3.6, 1.0, BASE, loop)
    b = an.analyse(xm, um, 70 / 3.6, 1.0, BASE, loop)
    assert a.status == b.status != "unknown"
    key = lambda z: (round(z.real, 6), round(abs(z.imag), 6))  # noqa: E731
    np.testing.assert_allclose(sorted(a.eigenvalues, key=key), sorted(b.eigenvalues, key=key),
                               rtol=1e-6, atol=1e-6)
    assert a.rack_stiffness == pytest.approx(b.rack_stiffness, rel=1e-6)
    assert a.yaw_margin == pytest.approx(b.yaw_margin, rel=1e-6)


def test_self_steering_geometry_is_flagged_unstable():
    """A caster trail of -60 mm (the contact patch ahead of the kingpin) makes the free
    rack steer itself in: the frozen stiffness turns positive and the SbTV straight-line
    point is unstable, while the default geometry's is stable and self-centring; the
    closed dT loop adds its stiffness but does not rescue -60 mm. (The lag-free analysis:
    this is the rack's static divergence; with the tyres' lag the free rack also
    shimmies, tests/test_relaxation.py.)"""
    lag_free = {"front.tyre.relaxation": 0.0, "rear.tyre.relaxation": 0.0}
    for trail, stable in ((BASE.front.kingpin.caster_trail, True), (-0.06, False)):
        veh = BASE.with_overrides({"front.kingpin.caster_trail": trail, **lag_free})
        x, u = _xu(_straight(veh, 50))
        an = StabilityAnalyser(veh)
        st = an.analyse(x, u, 50 / 3.6, 1.0, veh, "open")
        assert (st.rack_stiffness < 0) is stable
        assert st.status == ("stable" if stable else "unstable")
        closed = an.analyse(x, u, 50 / 3.6, 1.0, veh, "closed")
        assert closed.status == st.status
        if not stable:
            assert closed.max_real < st.max_real  # the loop's stiffness helps
        held = an.analyse(x, u, 50 / 3.6, 1.0, veh, "held")
        assert held.status == "stable"  # an actuator holding the rack hides the geometry


def test_a_failed_point_is_unknown_with_a_reason():
    an = StabilityAnalyser(BASE)
    x = np.full(len(STATE_NAMES), np.nan)
    st = an.analyse(x, np.zeros(4), 20.0, 1.0, BASE, "open")
    assert st.status == "unknown" and np.isnan(st.max_real) and "not finite" in st.reason
    with pytest.raises(ValueError, match="loop"):
        an.analyse(np.zeros(len(STATE_NAMES)), np.zeros(4), 20.0, 1.0, BASE, "free")
    assert set(DYN_VELOCITIES) <= set(STATE_NAMES)


@pytest.mark.parametrize("loop", ["held", "open", "closed"])
def test_eigenvalues_are_the_descriptor_pencils(loop):
    """The block-built E^-1 A (one solve of the mass rows, the lag rows d' = -d/tau - S_z
    z') has the eigenvalues of the descriptor system as the module docstring writes it,
    [[E, 0], [S_z, I]] [z; d]' = [[A, R_d], [0, -1/tau]] [z; d], solved as a generalised
    eigenproblem (QZ, another algorithm) at a cornering point with the tyres' lag."""
    import scipy.linalg as sl

    import sbtv
    from sbtv.model.stability import RackFeedback

    env = sbtv.envelope(BASE, mode="combined", speed_kph=70,
                        settings=EnvelopeSettings(n_initial=3, max_points=8))
    pt = next(p for p in env.points if p.kind == "ay_max")
    x, u = _xu(pt)
    an = StabilityAnalyser(BASE)
    got = an.analyse(x, u, 70 / 3.6, 1.0, BASE, loop)
    jx, jd, ju, sx, sd = an.linearise_all(x, u, 70 / 3.6, 1.0, BASE)
    taus = an.relaxation_times(x, u, 70 / 3.6, 1.0, BASE)
    assert taus is not None
    ix = an._index(loop, ("front",))
    k, n, rows = ix.k, ix.n, ix.rows
    # the gathered columns by name: positions, their rates, the velocities, the lags
    nx = len(an.model.state_names)
    cols = ix.low_lag[1].ravel()
    assert [an.model.state_names[c] for c in cols[:k]] == ix.positions
    assert [an.dyn_names[c - nx] for c in cols[k:2 * k]] == [f"{q}_rate" for q in ix.positions]
    assert all(c < nx for c in cols[2 * k:n])
    assert [an.dyn_names[c - nx] for c in cols[n:]] == [f"s{a}{i}_lag" for a in "xy"
                                                       for i in range(1, 5)]
    jac, slips = np.concatenate((jx, jd), axis=1), np.concatenate((sx, sd), axis=1)
    E = np.eye(n + 8)
    E[k:n, k:n] = -jac[ix.mass]
    E[n:, :n] = slips[:, ix.slip_columns]
    A = np.zeros((n + 8, n + 8))
    A[:k, k:2 * k] = np.eye(k)
    A[k:n, :] = jac[ix.low_lag]
    A[n:, n:] = -np.diag(1.0 / taus)
    if loop == "closed":  # dT = -(K du + D du') / (dQ_u/d dT)
        left, right = (an.model.input_names.index(f"motor_torque_{s}")
                       for s in ("left", "right"))
        d_dt = 0.5 * (ju[:, left] - ju[:, right])
        authority = d_dt[an.model.residual_names.index("rack")]
        iu = ix.positions.index("rack")
        fb = RackFeedback()
        A[k:n, iu] -= d_dt[rows] * fb.stiffness / authority
        A[k:n, k + iu] -= d_dt[rows] * fb.damping / authority
    want = sl.eig(A, E, right=False)
    want = want[np.argsort(-want.real)]
    assert len(got.eigenvalues) == n + 8 and np.all(np.isfinite(want))
    key = lambda z: (round(z.real, 5), round(z.imag, 5))  # noqa: E731
    np.testing.assert_allclose(sorted(got.eigenvalues, key=key), sorted(want, key=key),
                               rtol=1e-7, atol=1e-7 * np.abs(want).max())
    assert got.max_real == pytest.approx(want.real.max(), rel=1e-8, abs=1e-9)


def test_participation_from_lapacks_left_vectors_is_the_inverse_eigenvectors():
    """The participation factors from LAPACK's left and right eigenvectors (no inverse:
    ``_participation``) equal p_ij = |(R^-1)_ji R_ij| normalised per mode, on a matrix
    with real modes and complex pairs."""
    from scipy.linalg.lapack import dgeev

    from sbtv.model.stability import _participation

    rng = np.random.default_rng(7)
    a = rng.standard_normal((12, 12))
    wr, wi, vl, vr, info = dgeev(a, compute_vl=1, compute_vr=1)
    assert info == 0 and (wi > 0).sum() >= 2 and (wi == 0).sum() >= 2
    lam, right = np.linalg.eig(a)
    part = np.abs(np.linalg.inv(right).T * right)
    part /= part.sum(axis=0, keepdims=True)
    # the same modes in the same order (both LAPACK's dgeev, pairs + imaginary first)
    np.testing.assert_allclose(lam, wr + 1j * wi, rtol=1e-12, atol=1e-12)
    for rows in ((0,), (3, 4), tuple(range(12))):
        np.testing.assert_allclose(_participation(vl, vr, wi, rows), part[list(rows)].sum(0),
                                   rtol=1e-9, atol=1e-12)
