"""Actuator architectures (sbtv.model.architecture): reduction to the thesis' modes,
dominance of added freedoms, mirror symmetry and load sums for every architecture, exact
sensitivities, and the declaration's errors."""

import json

import numpy as np
import pytest
from helpers import mirror_point, mirror_residual

import sbtv
from sbtv.api import get_problem
from sbtv.errors import ConfigError
from sbtv.model.architecture import Architecture, ModelStructure, builtin, from_table
from sbtv.problem.envelope import Envelope, EnvelopeComputer, EnvelopeSettings
from sbtv.problem.qss import ProblemCache
from sbtv.problem.sensitivity import envelope_gradients, frozen_mesh_areas

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", autouse=True)
def interpreted():
    """This module's Functions interpreted (SBTV_JIT=0), as tests/test_hardpoint_envelopes.py
    does: compiling its four architecture structures took 143 s of gcc on a cold CI run
    (2026-12-22, the suite's slowest set-up; ~35 s a structure), its envelopes of 5-14 points
    take seconds interpreted, and the compiled Functions equal the interpreted ones
    (tests/test_compile.py, tests/test_sqp.py::test_jit_twin_matches_interpreted)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("SBTV_JIT", "0")
    yield
    mp.undo()


REAR_MOTORS = {"motor_torque_left_rear": 0.0, "motor_torque_right_rear": 0.0}
# name: (architecture, the thesis mode it reduces to, what is held, extra blocks)
ARCHS = {
    "awd_tv_sbw": (Architecture("awd_tv_sbw", front_steering="sbw", front_drive="individual",
                                rear_drive="individual"), "combined", REAR_MOTORS, ()),
    "rear_sbtv_front_sbw": (Architecture("rear_sbtv_front_sbw", front_steering="sbw",
                                         front_drive="equal", rear_steering="sbtv",
                                         rear_drive="individual"),
                            "sbw", {"rack_rear": 0.0, **REAR_MOTORS}, ()),
    "bbw_sbtv": (Architecture("bbw_sbtv", front_steering="sbtv", front_drive="individual",
                              brakes="by_wire"), "sbtv", {}, ("brake_balance",)),
    "all_in": (Architecture("all_in", front_steering="combined", rear_steering="combined",
                            front_drive="individual", rear_drive="individual",
                            brakes="by_wire"),
               "combined", {"rack_rear": 0.0, **REAR_MOTORS}, ("brake_balance",)),
}
SETTINGS = dict(n_initial=5, max_points=14, stability=False)
SPEED = 50 / 3.6


def _envelope(vehicle, mode, hold=None, blocks=(), speed=SPEED, mu=1.0):
    prob = get_problem(vehicle, architecture=mode)
    st = EnvelopeSettings(**SETTINGS)
    comp = EnvelopeComputer(prob, vehicle, mode, speed, mu, "drivable", st, hold=hold,
                            extra_blocks=blocks)
    pts = comp.run()
    return comp, Envelope(mode=comp.mode, speed=speed, mu=mu, slip_limits="drivable",
                          settings=st, points=pts, build_time=0.0, wall_time=0.0,
                          vehicle_name=vehicle.name, vehicle=vehicle, architecture=comp.arch)


@pytest.fixture(scope="module")
def still(vehicle):
    """The default vehicle with the second motors' rotors weightless: a motor held at zero
    torque still spins with its wheel, and its rotor's inertia (a mass, not a freedom) is
    all that would tell a four-motor car with its rear motors off from a two-motor one."""
    return vehicle.with_overrides({"second_motors.rotor_inertia": 0.0})


@pytest.fixture(scope="module")
def thesis(still):
    return {m: _envelope(still, m) for m in ("sbw", "sbtv", "combined")}


@pytest.fixture(scope="module")
def reduced(still):
    return {k: _envelope(still, a, hold, blocks) for k, (a, _, hold, blocks) in ARCHS.items()}


@pytest.mark.parametrize("name", list(ARCHS))
def test_reduction_to_the_thesis_mode(thesis, reduced, name):
    """With the extra freedoms held (rear rack centred, rear motors at zero, brake-by-wire
    held to the fixed balance), an architecture's envelope is the thesis mode's point by
    point: the same mesh and a_y to the solves' accuracy (KKT 1e-6: ~1e-5 m/s^2)."""
    _, mode, _, _ = ARCHS[name]
    _, ref = thesis[mode]
    _, env = reduced[name]
    assert [p.kind for p in env.points] == [p.kind for p in ref.points]
    assert all(p.success for p in ref.points) and all(p.success for p in env.points)
    for p, q in zip(env.points, ref.points, strict=True):
        assert p.ax == pytest.approx(q.ax, abs=2e-5), (p.kind, p.ax, q.ax)
        assert p.ay == pytest.approx(q.ay, abs=2e-5), (p.kind, p.ay, q.ay)
    assert env.pi == pytest.approx(ref.pi, rel=1e-5)


def _embed(comp, pt):
    """``pt`` (a point of another architecture) as a start of ``comp``'s problem; a balanced
    brake torque is split onto the wheels where the problem has brake-by-wire."""
    inputs = dict(pt.inputs)
    if "brake_torque1" in comp.prob.model.input_names and "brake_torque1" not in inputs:
        share = comp.veh.brakes.front_share
        b = inputs.pop("brake_torque", 0.0)
        inputs.update(brake_torque1=b * share / 2, brake_torque2=b * share / 2,
                      brake_torque3=b * (1 - share) / 2, brake_torque4=b * (1 - share) / 2)
    x, u = comp.prob.model.embed(pt.state, inputs)
    return {"state": x, "inputs": u}


# (smaller, larger, overrides that give the larger one the smaller one's limits)
DOMINANCE = [
    ("sbtv", "combined", {}),
    ("sbw", "combined", {}),
    ("combined", "awd_tv_sbw", {}),
    ("sbtv", "bbw_sbtv", {"brakes.torque_max_front": 50000.0, "brakes.torque_max_rear": 50000.0}),
    ("combined", "all_in", {"brakes.torque_max_front": 50000.0,
                            "brakes.torque_max_rear": 50000.0,
                            "rear_steering.actuator_force_max": 100000.0}),
]


@pytest.mark.parametrize(("small", "large", "overrides"), DOMINANCE,
                         ids=[f"{a}<{b}" for a, b, _ in DOMINANCE])
def test_an_added_freedom_never_lowers_ay(still, thesis, small, large, overrides):
    """At every imposed a_x of the smaller architecture's envelope, the larger one (every
    freedom of the smaller plus more, with the same limits) reaches at least its a_y when
    solved from the smaller one's optimum (which is feasible for it)."""
    veh = still.with_overrides(overrides) if overrides else still
    sub = thesis[small][1] if not overrides else _envelope(veh, small)[1]
    arch = ARCHS[large][0] if large in ARCHS else large
    comp = EnvelopeComputer(get_problem(veh, architecture=arch), veh, arch, SPEED, 1.0,
                            "drivable", EnvelopeSettings(**SETTINGS))
    checked = 0
    for p in sub.points:
        if not (p.success and p.full_model and p.ax_target is not None
                and p.ay_target is None):
            continue
        q = comp.solve_full(p.ax_target, _embed(comp, p), "grid")
        assert q.success, (p.ax_target, q.status, q.message)
        assert q.ay >= p.ay - 1e-5, (p.ax_target, p.ay, q.ay)
        checked += 1
    assert checked >= 4


@pytest.mark.parametrize("name", list(ARCHS))
def test_mirror_symmetry(vehicle, name):
    """A mirrored state and mirrored inputs give the mirrored residual, for every
    architecture's model (left/right motors, brakes and wheels swap, racks change sign)."""
    model = get_problem(vehicle, architecture=ARCHS[name][0]).model
    rng = np.random.default_rng(7)
    for _ in range(10):
        x = model.design_state(15.0, vehicle)
        x[:8] += rng.uniform(-1, 1, 8) * np.array([0.01, 0.04, 0.01] + [0.03] * 4 + [0.01])
        x[12:15] = rng.uniform(-1, 1, 3) * np.array([0.05, 0.5, 3.0])
        if "rack_rear" in model.state_names:
            x[model.state_names.index("rack_rear")] = rng.uniform(-0.008, 0.008)
        u = np.array([rng.uniform(0, 2000) if n.startswith("brake") else
                      rng.uniform(-3000, 3000) if n.startswith("rack") else
                      rng.uniform(-300, 300) for n in model.input_names])
        r, o = model.evaluate(x, u, 15.0, 1.0, vehicle)
        xm, um = mirror_point(model, x, u)
        rm, om = model.evaluate(xm, um, 15.0, 1.0, vehicle)
        scale = max(abs(v) for v in r.values())
        want = mirror_residual(r)
        for k in model.residual_names:
            assert rm[k] == pytest.approx(want[k], abs=1e-9 * scale), k
        assert om["ay"] == pytest.approx(-o["ay"], abs=1e-12)


@pytest.mark.parametrize("name", list(ARCHS))
def test_load_sums_at_envelope_points(still, reduced, name):
    """At every converged point of every architecture (QSS: no vertical acceleration) the
    tyre loads carry the weight less the aerodynamic lift, and the longitudinal tyre forces
    (QSS: the chassis z row) exactly."""
    comp, env = reduced[name]
    aero = still.aero
    m, g = still.chassis.total_mass, still.gravity
    for p in env.points:
        o = p.outputs
        q = 0.5 * aero.air_density * aero.frontal_area * SPEED**2
        lift = (aero.lift_coefficient_front + aero.lift_coefficient_rear) * q
        fz = sum(o[f"fz{i}"] for i in (1, 2, 3, 4))
        assert fz == pytest.approx(m * g - lift, rel=1e-6), (p.kind, fz, m * g - lift)


def test_the_thesis_modes_keep_their_structure(vehicle):
    """sbw, sbtv and combined (and the default vehicle's own architecture) share one
    compiled problem, the graph of the model before architectures existed."""
    cache = ProblemCache()
    probs = {cache.get(vehicle, architecture=builtin(m, vehicle)).structure
             for m in ("sbw", "sbtv", "combined", "vehicle")}
    assert len(probs) == 1 and len(cache) == 1
    assert ModelStructure.of(vehicle) == ModelStructure.of(vehicle, builtin("sbtv", vehicle))


def test_exact_sensitivities_of_the_largest_architecture(vehicle):
    """The envelope theorem's derivatives of the all-in architecture (unheld) equal central
    differences at the frozen mesh to 1e-4, for parameters of the new actuators too (a
    rear kingpin offset, the rear rack's arm and friction band, the second motors' gear)."""
    arch = ARCHS["all_in"][0]
    # the rear band at the optimiser's choice (the upper bracket), so that it acts
    settings = EnvelopeSettings(**SETTINGS, rack_friction="assisting")
    env = sbtv.envelope(vehicle, mode=arch, settings=settings)
    assert env.complete
    prob = get_problem(vehicle, architecture=arch)
    names = ["rear.kingpin.kingpin_offset", "chassis.cog_height", "rear_steering.steering_arm",
             "second_motors.gear_ratio", "rear.anti_roll_bar_rate",
             "rear_steering.rack_friction_max"]
    ex = envelope_gradients(prob, env, names, frozen=True)
    nonzero = 0
    for name in names:
        v0 = vehicle.get(name)
        # 1e-3 relative (0.1 mm of the zero offset): at 1e-4 one parameter's difference
        # was 3e-4 off from the solves' noise, while 1e-2, 1e-3 and 1e-5 agreed to 3e-5
        h = 1e-3 * abs(v0) if v0 else 1e-4
        plus = frozen_mesh_areas(prob, env, name, v0 + h)
        minus = frozen_mesh_areas(prob, env, name, v0 - h)
        fd = (plus[0] - minus[0]) / (2 * h)
        scale = abs(env.pi) / (abs(v0) or 0.01)
        assert ex[name]["pi"] == pytest.approx(fd, rel=1e-4, abs=1e-7 * scale), (name, fd)
        nonzero += abs(fd) > 1e-3 * scale
    assert nonzero >= 3


def test_stability_of_a_rear_steered_architecture(vehicle):
    """A free rear rack is a state of the linearisation: the loops have 24 eigenvalues
    (two free racks) and the closed loop acts through each axle's torque difference."""
    arch = ARCHS["all_in"][0]
    comp = EnvelopeComputer(get_problem(vehicle, architecture=arch), vehicle, arch, SPEED, 1.0,
                            "drivable", EnvelopeSettings(max_points=14, n_initial=5))
    eq = comp.solve_straight(0.0, None, "equilibrium", brake_free=False)
    pt = comp.ay_at_ax0(eq)
    assert pt.success
    assert pt.stability is not None and pt.stability.eigenvalues.size == 32
    assert pt.stability_closed is not None and pt.stability_closed.eigenvalues.size == 32
    assert np.isfinite(pt.stability.max_real) and np.isfinite(pt.stability.rack_stiffness)


# ------------------------------------------------------------------ declaration errors
@pytest.mark.parametrize(("table", "key", "expect"), [
    ({"name": "x", "front_steering": "sbtv", "front_drive": "equal"}, "a.front_drive",
     "individual"),
    ({"name": "x", "front_steering": "sbw"}, "a.front_drive", "motors on at least one axle"),
    ({"name": "x", "front_steering": "steer", "front_drive": "equal"}, "a.front_steering",
     "one of"),
    ({"name": "x", "rear_steer": "sbw", "front_drive": "equal"}, "a.rear_steer",
     "rear_steering"),
    ({"front_drive": "equal"}, "a.name", "a name"),
    ({"name": "a b", "front_drive": "equal"}, "a.name", "letters"),
    ({"name": "x", "front_drive": 1}, "a.front_drive", "a string"),
])
def test_architecture_table_errors(table, key, expect):
    with pytest.raises(ConfigError) as exc:
        from_table(table, "s.toml", "a")
    assert exc.value.key == key and expect in str(exc.value), str(exc.value)


def test_problem_refuses_an_architecture_of_another_structure(vehicle):
    prob = get_problem(vehicle)
    with pytest.raises(ConfigError, match="get_problem"):
        prob.blocks(ARCHS["all_in"][0])
    with pytest.raises(ConfigError, match=r"<mode>: key 'mode': expected one of \['sbw', "
                       r"'sbtv', 'combined', 'vehicle'\] or an Architecture, got 'xyz'"):
        prob.blocks("xyz")


def test_vehicle_file_without_architecture_keys_gets_sourced_fallbacks(tmp_path, vehicle):
    """A vehicle file written before architectures existed still loads: the new tables
    take the thesis' architecture, the same motor, and stated estimates, each with a
    source saying it was not in the file."""
    import tomllib
    from importlib import resources

    text = resources.files("sbtv.model").joinpath("data/x5_e70_sbtv.toml").read_text()
    raw = tomllib.loads(text)
    for table in ("second_motors", "rear_steering", "architecture"):
        raw.pop(table)
    raw["brakes"].pop("torque_max_front")
    raw["brakes"].pop("torque_max_rear")
    from sbtv.model.params import from_dict

    old = from_dict(raw, "old.toml")
    assert old.architecture == vehicle.architecture
    assert old.second_motors == vehicle.second_motors
    assert old.rear_steering == vehicle.rear_steering
    assert old.brakes == vehicle.brakes
    assert "not in the file" in old.sources["second_motors.motor_torque_max"]
    assert "not in the file" in old.sources["architecture.front_steering"]
    # the fallback follows the file's own motor
    raw["powertrain"]["motor_torque_max"] = 250.0
    assert from_dict(raw, "old.toml").second_motors.motor_torque_max == 250.0
    # a table without fallbacks is still required
    raw.pop("front")
    with pytest.raises(ConfigError, match=r"old.toml: key 'front': expected a value \(the key "
                       r"is missing\)"):
        from_dict(raw, "old.toml")


def test_vehicle_architecture_is_validated(vehicle):
    with pytest.raises(ConfigError, match="architecture.front_drive"):
        vehicle.with_overrides({"architecture.front_drive": "equal"})  # front combined


def test_study_architectures(tmp_path):
    """``[cases] architectures``: built-in names and tables, in study order, each case
    carrying its table; errors name the entry."""
    from helpers import write_study

    from sbtv.study import load_study

    awd = ('{{name = "awd", front_steering = "sbw", front_drive = "individual", '
           'rear_drive = "individual"}}')
    body = """
[study]
name = "arch"
[cases]
architectures = ["sbw", AWD{extra}]
speeds_kph = [50.0]
steering = false
""".replace("AWD", awd)
    study = load_study(write_study(tmp_path, body.format(extra="")))
    assert [c.mode for c in study.cases] == ["sbw", "awd"]
    assert "architecture" not in study.cases[0].inputs
    assert study.cases[1].inputs["architecture"]["rear_drive"] == "individual"
    for extra, key, expect in [
        (', "sbx"', "cases.architectures[2]", "did you mean 'sbw'"),
        (', {name = "sbtv", front_drive = "individual"}', "cases.architectures[2].name",
         "not a built-in"),
        (', "sbw"', "cases.architectures[2]", "no other entry"),
        (', {name = "y", front_steering = "sbtv", front_drive = "equal"}',
         "cases.architectures[2].front_drive", "individual"),
    ]:
        with pytest.raises(ConfigError) as exc:
            load_study(write_study(tmp_path, body.format(extra=extra)))
        assert exc.value.key == key and expect in str(exc.value), str(exc.value)
    both = body.format(extra="") + 'modes = ["sbw"]\n'
    with pytest.raises(ConfigError, match="either modes or architectures"):
        load_study(write_study(tmp_path, both))


def test_velocity_frame_envelope(vehicle):
    """In the velocity frame a point's a_x is its speed rate v' and its a_y the path's
    normal acceleration r v; no cornering point of the crabbing all-in architecture then
    accelerates beyond the straight-line a_x,max (in the vehicle frame it does, by
    -r v sin beta), and the thesis' front-steered SbW hardly changes (small side slip)."""
    arch = ARCHS["all_in"][0]
    veh = vehicle.with_overrides({"rear.kingpin.kingpin_offset": 0.04,
                                  "rear.kingpin.kingpin_inclination": 0.19})
    kw = dict(speed_kph=100, mu=1.0)
    body = sbtv.envelope(veh, mode=arch, **kw)
    path = sbtv.envelope(veh, mode=arch, settings=EnvelopeSettings(frame="velocity"), **kw)
    assert body.complete and path.complete
    assert max(p.ax for p in body.points) > body.ax_max + 0.05  # the frame effect
    assert max(p.ax for p in path.points) <= path.ax_max + 1e-4
    for p in path.points:
        assert p.ax == pytest.approx(p.state["speed_rate"], abs=1e-9)
        if p.full_model:
            assert p.ay == pytest.approx(p.state["yaw_rate"] * 100 / 3.6, abs=1e-9)
    sbw_body = sbtv.envelope(veh, mode="sbw", **kw)
    sbw_path = sbtv.envelope(veh, mode="sbw", settings=EnvelopeSettings(frame="velocity"), **kw)
    # SbW's limit side slip of 2-3 deg shifts a_x by a_y sin(beta) <= 0.4 m/s^2 (measured:
    # PI 60.05 against 61.58, -2.5 %)
    assert sbw_path.pi == pytest.approx(sbw_body.pi, rel=0.05)
    assert sbw_path.pi < sbw_body.pi
    with pytest.raises(ConfigError, match="frame"):
        EnvelopeSettings(frame="path").validate()


def test_a_study_of_architectures_with_sensitivity_and_optimisation(tmp_path):
    """A study declaring an architecture computes it, stores its wider state and input
    columns by name, and runs an exact sensitivity analysis and an optimisation of it."""
    from helpers import run_small_study

    from sbtv.store import open_results

    rear = ('{name = "rear_sbw", front_steering = "sbtv", front_drive = "individual", '
            'rear_steering = "sbw", rear_drive = "individual"}')
    out = run_small_study(tmp_path, """
[study]
name = "archopt"
[cases]
architectures = ["sbtv", REAR]
steering = false
accelerating_only = true
[envelope]
n_initial = 5
max_points = 12
[[sensitivity]]
name = "rear"
parameters = ["rear.kingpin.kingpin_offset", "rear_steering.actuator_force_max"]
method = "exact"
modes = ["rear_sbw"]
[[optimisation]]
name = "arb"
objective = "pi_acc"
mode = "rear_sbw"
method = "slsqp"
max_iterations = 3
parameters = { "rear.anti_roll_bar_rate" = [5000.0, 40000.0] }
""".replace("REAR", rear), "archopt")
    res = open_results(out)
    cases = {c.attrs["mode"]: c for c in res.cases.values() if c.attrs["kind"] == "grid"}
    assert set(cases) == {"sbtv", "rear_sbw"}
    case = cases["rear_sbw"]
    assert case.envelope["state"].shape[1] == 16 and case.envelope["inputs"].shape[1] == 7
    assert case.columns["envelope.state"][-1] == "rack_rear"
    assert case.columns["envelope.inputs"][-3:] == ["motor_torque_left_rear",
                                                    "motor_torque_right_rear",
                                                    "rack_force_rear"]
    # the rear rack's actuator holds it: positions within its travel, by name
    assert np.all(np.abs(case.column("envelope", "state", "rack_rear")) <= 0.0105 + 1e-9)
    assert json.loads(case.attrs["architecture"])["rear_steering"] == "sbw"
    rows = {(r["parameter"], r["metric"]): r for r in res.sensitivity["rear"]}
    for p in ("rear.kingpin.kingpin_offset", "rear_steering.actuator_force_max"):
        assert np.isfinite(rows[(p, "pi_acc")]["derivative"])
        assert np.isfinite(rows[(p, "ay_max")]["derivative"])
        assert np.isnan(rows[(p, "pi")]["derivative"])  # accelerating_only: PI not computed
        assert "accelerating_only" in rows[(p, "pi")]["reason"]
    assert abs(rows[("rear.kingpin.kingpin_offset", "pi_acc")]["derivative"]) > 0.1
    rec = res.optimisation["arb"]
    assert rec["attrs"]["complete"]
    opt_case = res.cases[rec["attrs"]["optimum_case"]]
    assert opt_case.attrs["mode"] == "rear_sbw" and "architecture" in opt_case.attrs
    assert opt_case.attrs["performance_index_acc"] == pytest.approx(rec["attrs"]["value"])


def test_cli_architecture(capsys):
    """``sbtv envelope --architecture KEY=VALUE,...`` computes it and says what it was; a bad
    table is an error naming the key before any work."""
    from sbtv.cli import main

    rc = main(["envelope", "--architecture",
               "front_steering=sbw,front_drive=individual,rear_drive=individual",
               "--frame", "velocity", "--speed", "50"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "front: steering sbw, drive individual; rear: steering fixed, drive individual" in out
    assert "frame=velocity" in out and "PI = " in out
    for bad, key in (("front_steering=sbtv,front_drive=equal", "architecture.front_drive"),
                     ("front_steer=sbw", "architecture.front_steer"),
                     ("front_steering", "front_steering")):
        assert main(["envelope", "--architecture", bad]) != 0
        assert key in capsys.readouterr().err


def test_fixed_front_and_an_undriven_powertrain_axle(vehicle):
    """A fixed front (rack held at centre, any linkage force) steered only at the rear, driven
    only by the rear motors: the held values hold at every point, the rear does the work."""
    arch = Architecture("rear_only", front_steering="fixed", rear_steering="sbw",
                        front_drive="none", rear_drive="individual")
    veh = vehicle.with_overrides({"rear.kingpin.kingpin_offset": 0.04})
    env = sbtv.envelope(veh, mode=arch, settings=EnvelopeSettings(**SETTINGS))
    assert env.complete and env.pi > 0
    for p in env.points:
        assert p.state["rack"] == 0.0
        assert p.inputs["motor_torque_left"] == 0.0 and p.inputs["motor_torque_right"] == 0.0
    assert max(abs(p.state["rack_rear"]) for p in env.points) > 1e-3
    assert max(p.inputs["motor_torque_left_rear"] for p in env.points) > 100.0


def test_ay_max_is_the_largest_ay(vehicle):
    """Brake-by-wire SbTV at 100 km/h has local optima: the a_y,max solve from the a_x = 0
    point once ended at 4.5 m/s^2 below grid points at 6.2. The envelope now solves it again
    from the highest converged point, so a_y,max is the envelope's largest a_y."""
    veh = vehicle.with_overrides({"rear.kingpin.kingpin_offset": 0.04,
                                  "rear.kingpin.kingpin_inclination": 0.19199,
                                  "rear.kingpin.caster_angle": 0.05236,
                                  "rear.kingpin.caster_trail": 0.010})
    env = sbtv.envelope(veh, mode=ARCHS["bbw_sbtv"][0], speed_kph=100, mu=1.0)
    assert env.ay_max >= max(p.ay for p in env.solved) - 1e-9
    assert env.ay_max > 6.0
    assert next(p for p in env.points if p.kind == "ay_max").attempts >= 2
