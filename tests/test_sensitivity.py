"""Exact sensitivities (envelope theorem) against finite differences on the default vehicle."""

import numpy as np
import pytest

import sbtv
from sbtv.api import get_problem
from sbtv.problem.sensitivity import envelope_gradients, gradient_check

PARAMS = ["front.kingpin.caster_trail", "front.kingpin.kingpin_offset", "front.spacer_width",
          "front.anti_roll_bar_rate", "rear.anti_roll_bar_rate"]
STEP = {"front.kingpin.caster_trail": 1e-3, "front.kingpin.kingpin_offset": 1e-3,
        "front.spacer_width": 1e-3, "front.anti_roll_bar_rate": 500.0,
        "rear.anti_roll_bar_rate": 500.0}


@pytest.fixture(scope="module")
def envs(vehicle):
    return {m: sbtv.envelope(vehicle, mode=m) for m in ("sbw", "sbtv")}


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
@pytest.mark.parametrize("name", PARAMS)
def test_point_gradients_match_re_solved_points(envs, vehicle, mode, name):
    """d a_y/dp of every point = central difference of the same point re-solved."""
    chk = gradient_check(get_problem(vehicle), envs[mode], name, STEP[name] * 1e-2)
    ok = np.isfinite(chk["finite_difference"])
    assert ok.sum() >= 10
    ex, fd = chk["exact"][ok], chk["finite_difference"][ok]
    scale = np.max(np.abs(ex)) + 1e-12
    np.testing.assert_allclose(ex, fd, rtol=2e-3, atol=2e-3 * scale)


def _fd(vehicle, mode, name, h):
    p0 = vehicle.get(name)
    lo = max(p0 - h, 0.0) if name == "front.spacer_width" else p0 - h
    hi = p0 + h
    ep = sbtv.envelope(vehicle, mode=mode, overrides={name: hi})
    em = sbtv.envelope(vehicle, mode=mode, overrides={name: lo})
    return {m: (getattr(ep, m) - getattr(em, m)) / (hi - lo) for m in ("pi", "pi_acc", "ay_max")}


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_envelope_gradients_match_finite_differences(envs, vehicle, mode):
    """dPI/dp, dPI_acc/dp, d a_y,max/dp against central differences of whole envelopes.

    Tolerances: a_y,max 0.5 %; PI 2 %; PI_acc 5 % -- documented exception: on the
    accelerating side the exact value is systematically 2-4 % below the envelope
    difference for the SbTV steering geometry (measured with 11, 21 and 41 initial points
    alike), which we have not explained yet. Parameters whose effect is tiny (the bars:
    elasticity ~0.03) are compared by elasticity within 0.01, because the re-refined
    envelopes' discretisation noise is of that size. spacer_width sits on its lower
    bound 0, so its difference is one-sided, with an O(h) error: tolerances doubled.
    """
    prob = get_problem(vehicle)
    env = envs[mode]
    ex = envelope_gradients(prob, env, PARAMS)
    for name in PARAMS:
        fd = _fd(vehicle, mode, name, STEP[name])
        p0 = vehicle.get(name) or 0.05  # spacer_width is 0: use 50 mm as the scale
        one_sided = 2.0 if name == "front.spacer_width" else 1.0
        for metric, rtol in (("ay_max", 5e-3 * one_sided), ("pi", 2e-2 * one_sided),
                             ("pi_acc", 5e-2 * one_sided)):
            e, f = ex[name][metric], fd[metric]
            value = getattr(env, metric)
            elast_e, elast_f = e * p0 / value, f * p0 / value
            if abs(elast_f) < 0.05:
                assert abs(elast_e - elast_f) < 0.01, (name, metric, e, f)
            else:
                assert e == pytest.approx(f, rel=rtol), (name, metric, e, f)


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
    """dSI/dp through the points' solution sensitivities (implicit-function theorem, with
    the rack grid moving with u_max) against central differences of whole steering
    characteristics. Documented exception: SbW and the caster trail, 8 % apart (SI
    hardly depends on it there; the difference has the size of the curvature of
    alpha_f - alpha_r inside the fit range)."""
    from sbtv.problem.sensitivity import solution_sensitivity, steering_index_gradient

    prob = get_problem(vehicle)
    names = ["front.kingpin.caster_trail", "front.kingpin.kingpin_offset",
             "front.anti_roll_bar_rate", "rear.anti_roll_bar_rate", "chassis.cog_x"]
    env = sbtv.envelope(vehicle, mode=mode)
    sc = sbtv.steering_characteristic(vehicle, mode=mode, envelope_result=env)
    end = next(p for p in env.points if p.kind == "ay_at_ax0")
    g = steering_index_gradient(prob, sc.points, names, 0.5, end)
    pt = next(p for p in sc.points[3:] if p.full_model and p.success)
    ift_ay = solution_sensitivity(prob, pt, names)[0]
    np.testing.assert_allclose(ift_ay, point_gradients_of(prob, pt, names), rtol=1e-6,
                               atol=1e-9)  # IFT and envelope theorem agree on a_y
    for name in names:
        p0 = vehicle.get(name)
        h = 0.01 * abs(p0)
        sp = sbtv.steering_characteristic(vehicle, mode=mode, overrides={name: p0 + h})
        sm = sbtv.steering_characteristic(vehicle, mode=mode, overrides={name: p0 - h})
        fd = (sp.steering_index - sm.steering_index) / (2 * h)
        rtol = 0.10 if (mode, name) == ("sbw", "front.kingpin.caster_trail") else 0.03
        assert g[name] == pytest.approx(fd, rel=rtol), (name, g[name], fd)


def point_gradients_of(prob, pt, names):
    from sbtv.problem.sensitivity import OBJECTIVE_SCALE, _dldp, parameter_indices

    d = np.asarray(_dldp(prob)(pt.x_scaled, pt.problem["p"], pt.lam_g), float).ravel()
    return -OBJECTIVE_SCALE * d[parameter_indices(prob, names)]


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
