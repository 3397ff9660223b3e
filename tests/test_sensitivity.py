"""Exact sensitivities (envelope theorem) against finite differences on the default vehicle."""

import numpy as np
import pytest

import sbtv
from sbtv.api import get_problem
from sbtv.problem.envelope import EnvelopeSettings
from sbtv.problem.sensitivity import envelope_gradients, frozen_mesh_areas, gradient_check

# every parameter of studies/sensitivity.toml
STUDY_PARAMS = ["front.kingpin.caster_trail", "front.kingpin.kingpin_offset",
                "front.kingpin.caster_angle", "front.kingpin.kingpin_inclination",
                "front.anti_roll_bar_rate", "rear.anti_roll_bar_rate", "front.spring_rate",
                "rear.spring_rate", "chassis.cog_height", "chassis.total_mass", "mu"]
# parameters acting through bounds (rack force band, slip limits via mu_0, torque box)
BOUND_PARAMS = ["steering.rack_friction_max", "steering.actuator_force_max",
                "front.tyre.friction_ref", "powertrain.motor_torque_max"]


@pytest.fixture(scope="module")
def envs(vehicle):
    # a non-zero rack friction band at the optimiser's choice (the upper bracket,
    # rack_friction = "assisting"), so that its derivative acts through two-sided bounds;
    # the nominal rating does not depend on the band (tests/test_rack_friction.py); no
    # stability analysis: the areas and their derivatives do not depend on it (nothing is
    # required of it), and it was a third of every re-solved envelope's time
    veh = vehicle.with_overrides({"steering.rack_friction_max": 150.0})
    st = EnvelopeSettings(rack_friction="assisting", stability=False)
    return {m: sbtv.envelope(veh, mode=m, settings=st) for m in ("sbw", "sbtv")}


def _value(env, name):
    return env.mu if name == "mu" else env.vehicle.get(name)


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
@pytest.mark.slow
def test_exact_equals_frozen_mesh_differences(envs, mode):
    """At a frozen mesh (every point keeps its kind and imposed value and is re-solved),
    the exact derivative equals the central difference of the discrete areas to 1e-4
    relative: the envelope theorem with bound terms plus the corner term of the points
    whose a_x is free. The step (1e-4 relative) keeps every active set unchanged; the
    solves' KKT tolerance then bounds the difference's error far below 1e-4."""
    env = envs[mode]
    prob = get_problem(env.vehicle)
    names = STUDY_PARAMS + BOUND_PARAMS
    ex = envelope_gradients(prob, env, names, frozen=True)
    checked = 0
    for name in names:
        v0 = _value(env, name)
        h = 1e-4 * abs(v0)
        plus = frozen_mesh_areas(prob, env, name, v0 + h)
        minus = frozen_mesh_areas(prob, env, name, v0 - h)
        for j, metric in enumerate(("pi", "pi_acc")):
            fd = (plus[j] - minus[j]) / (2 * h)
            scale = abs(getattr(env, metric)) / abs(v0)   # d metric/d theta at elasticity 1
            assert ex[name][metric] == pytest.approx(fd, rel=1e-4, abs=1e-7 * scale), (
                name, metric, ex[name][metric], fd)
            checked += abs(fd) > 1e-3 * scale
    assert checked >= 20  # most of these derivatives are far from zero


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
@pytest.mark.slow
def test_exact_equals_whole_envelope_differences(envs, mode):
    """Against central differences of whole, re-refined envelopes, within 0.5 % for every
    parameter of studies/sensitivity.toml. The exact value follows the mesh as the
    algorithm builds it (grid points move with a_x,min/a_x,max, refined points with their
    parents); holding it instead was 1-4 % off on the small-elasticity rows. Rows whose
    elasticity is below 1e-3 (PI hardly depends on the parameter) are compared in
    elasticity within 1e-5.

    The discrete PI jumps (by ~1e-4) where a refinement decision flips, and a step of 0.1 %
    can straddle such a flip (chassis.cog_height in SbW and chassis.total_mass in SbTV did
    once the side-view geometry came in: 1.8 % and 1.0 % off at 0.1 %, 1e-5 at 0.01 %).
    So a row passes when the differences at two consecutive steps of
    STEPS agree with the exact value: the limit the exact derivative must be."""
    env = envs[mode]
    prob = get_problem(env.vehicle)
    ex = envelope_gradients(prob, env, STUDY_PARAMS)
    for name in STUDY_PARAMS:
        v0 = _value(env, name)
        agree: list[bool] = []
        for rel in STEPS:
            h = rel * abs(v0)
            kw = [({"mu": v0 + s * h} if name == "mu" else {"overrides": {name: v0 + s * h}})
                  for s in (1, -1)]
            ep, em = (sbtv.envelope(env.vehicle, mode=mode, settings=env.settings, **k)
                      for k in kw)
            ok, why = True, []
            for metric in ("pi", "pi_acc", "ay_max"):
                fd = (getattr(ep, metric) - getattr(em, metric)) / (2 * h)
                e = ex[name][metric]
                el = fd * v0 / getattr(env, metric)
                if abs(el) < 1e-3:
                    good = abs((e - fd) * v0 / getattr(env, metric)) < 1e-5
                else:
                    good = e == pytest.approx(fd, rel=5e-3)
                ok &= good
                why.append((metric, e, fd))
            agree.append(ok)
            if len(agree) >= 2 and agree[-1] and agree[-2]:
                break
            if rel == STEPS[0] and ok:  # the usual case: no flip within the first step
                break
        assert (agree[0] if len(agree) == 1 else agree[-1] and agree[-2]), (name, rel, why)


STEPS = (1e-3, 3e-4, 1e-4, 3e-5)
"""Relative steps of the whole-envelope differences, largest first."""


def test_bound_only_parameters_have_exact_derivatives(envs):
    """The rack friction enters the SbTV problem (its upper bracket) only as the bound of
    the rack force: its derivative comes from that bound's multiplier; the SbW rack
    actuator is not limiting at 50 km/h, so its derivative is zero there."""
    env = envs["sbtv"]
    prob = get_problem(env.vehicle)
    g = envelope_gradients(prob, env, ["steering.rack_friction_max"])
    assert g["steering.rack_friction_max"]["pi"] > 1e-3  # friction helps to hold the rack
    g_sbw = envelope_gradients(prob, envs["sbw"], ["steering.actuator_force_max"])
    assert abs(g_sbw["steering.actuator_force_max"]["pi"]) < 1e-9


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
@pytest.mark.parametrize("name", ["front.kingpin.caster_trail", "mu"])
def test_point_gradients_match_re_solved_points(envs, mode, name):
    """d a_y/dp of every full point at imposed a_x = central difference of the same point
    re-solved."""
    env = envs[mode]
    v0 = _value(env, name)
    chk = gradient_check(get_problem(env.vehicle), env, name, 1e-4 * v0)
    ok = np.isfinite(chk["finite_difference"])
    ok &= np.array([p.ay_target is None for p in env.points])
    assert ok.sum() >= 10
    ex, fd = chk["exact"][ok], chk["finite_difference"][ok]
    scale = np.max(np.abs(ex)) + 1e-12
    np.testing.assert_allclose(ex, fd, rtol=1e-4, atol=1e-6 * scale)


def test_exact_sensitivity_in_a_study(tmp_path):
    from sbtv.store import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    p = tmp_path / "s.toml"
    p.write_text("""
[study]
name = "exact"
[cases]
modes = ["sbtv"]
speeds_kph = [50.0]
steering = false
[[sensitivity]]
name = "geo"
parameters = ["front.kingpin.kingpin_offset"]
method = "exact"
""")
    st = load_study(p)
    assert len(st.cases) == 1                      # no perturbed cases
    run_study(st, tmp_path / "e.h5", executor="serial", quiet=True)
    rows = open_results(tmp_path / "e.h5").sensitivity["geo"]
    assert {r["metric"] for r in rows} == {"pi", "pi_acc", "si", "ay_max"}
    assert all(r["method"] == "exact" for r in rows)
    # no steering characteristic in this study: SI (and its derivative) is not defined
    assert all(np.isfinite(r["derivative"]) == (r["metric"] != "si") for r in rows)
    pi = next(r for r in rows if r["metric"] == "pi")
    assert pi["elasticity"] == pytest.approx(pi["derivative"] * pi["base_value"] / pi["value"])


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_exact_steering_index_gradient(vehicle, mode):
    """dSI/dp through the points' solution sensitivities (implicit-function theorem, the
    imposed a_y moving with a_y,end) against central differences (0.1 %) of whole
    steering characteristics, within 0.5 %."""
    from sbtv.problem.sensitivity import steering_index_gradient

    prob = get_problem(vehicle)
    names = ["front.kingpin.caster_trail", "front.kingpin.kingpin_offset",
             "front.anti_roll_bar_rate", "rear.anti_roll_bar_rate", "chassis.cog_x"]
    env = sbtv.envelope(vehicle, mode=mode)
    sc = sbtv.steering_characteristic(vehicle, mode=mode, envelope_result=env)
    g = steering_index_gradient(prob, env, sc.points, names, 0.5)
    for name in names:
        p0 = vehicle.get(name)
        h = 1e-3 * abs(p0)
        sp = sbtv.steering_characteristic(vehicle, mode=mode, overrides={name: p0 + h})
        sm = sbtv.steering_characteristic(vehicle, mode=mode, overrides={name: p0 - h})
        fd = (sp.steering_index - sm.steering_index) / (2 * h)
        assert g[name] == pytest.approx(fd, rel=5e-3), (name, g[name], fd)


def test_exact_si_in_a_study(tmp_path):
    from sbtv.store import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    p = tmp_path / "s.toml"
    p.write_text('[study]\nname = "x"\n[cases]\nmodes = ["sbtv"]\nsteering_points = 6\n'
                 '[[sensitivity]]\nname = "g"\nparameters = ["front.kingpin.kingpin_offset"]\n'
                 'method = "exact"\nmetrics = ["si"]\n')
    run_study(load_study(p), tmp_path / "x.h5", executor="serial", quiet=True)
    row = open_results(tmp_path / "x.h5").sensitivity["g"][0]
    assert row["metric"] == "si" and row["method"] == "exact" and row["derivative"] > 0
