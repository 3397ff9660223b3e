"""The rack's static friction band is not an actuator the optimiser may use (issue #25, 1).

A stationary rack's friction takes any value in its band, with the sign of the rack's last
motion; a steering system cannot count on it to hold a corner. Before this, every point
could pick any force in the band and picked the one pushing the rack into the turn, so
SbTV's PI rose with the friction: 39.5 / 42.7 / 49.5 (m/s^2)^2 at 0 / 300 / 1000 N.
"""

import dataclasses

import numpy as np
import pytest

import sbtv
from sbtv.api import get_problem
from sbtv.errors import ConfigError
from sbtv.problem.envelope import EnvelopeSettings
from sbtv.problem.sensitivity import envelope_gradients

BANDS = (0.0, 300.0, 1000.0)


def _envelope(vehicle, mode, band, friction="none", speed=50.0):
    veh = vehicle.with_overrides({"steering.rack_friction_max": band})
    return sbtv.envelope(veh, mode=mode, speed_kph=speed,
                         settings=EnvelopeSettings(rack_friction=friction, stability=False))


@pytest.mark.parametrize("mode", ["sbtv", "combined"])
def test_nominal_rating_does_not_gain_from_the_friction_band(vehicle, mode):
    """The nominal rating (``rack_friction = "none"``, the default) does not increase with
    the band: the band does not enter its NLP at all, so PI is the same at every width."""
    pis = [_envelope(vehicle, mode, band).pi for band in BANDS]
    assert all(np.isfinite(pis))
    assert all(b <= a * (1 + 1e-9) for a, b in zip(pis, pis[1:], strict=False)), pis
    assert EnvelopeSettings().rack_friction == "none"


@pytest.mark.slow
def test_friction_opposing_the_steer_costs_sbtv_and_assisting_is_the_upper_edge(vehicle):
    """The bracket: with the friction opposing the steer into the turn (the torque
    difference must hold it as well) PI falls as the band widens; with it at the
    optimiser's choice PI rises; the nominal lies between, equal to both at a zero band."""
    nominal = _envelope(vehicle, "sbtv", 300.0).pi
    opposing = [_envelope(vehicle, "sbtv", b, "opposing").pi for b in BANDS]
    assisting = [_envelope(vehicle, "sbtv", b, "assisting").pi for b in BANDS]
    assert opposing[0] == pytest.approx(nominal, rel=1e-9)
    assert assisting[0] == pytest.approx(nominal, rel=1e-9)
    assert opposing[0] > opposing[1] > opposing[2]
    assert assisting[0] < assisting[1] < assisting[2]
    assert opposing[1] < nominal < assisting[1]


def test_sbw_actuator_holds_the_rack_whatever_the_friction(vehicle):
    """SbW's actuator is not saturated at 50 km/h: the friction, either way, only changes
    the actuator force, not the envelope."""
    pis = [_envelope(vehicle, "sbw", 300.0, f).pi for f in ("none", "opposing", "assisting")]
    assert pis[1] == pytest.approx(pis[0], rel=1e-7)
    assert pis[2] == pytest.approx(pis[0], rel=1e-7)


def test_opposing_friction_has_the_turns_sign(vehicle):
    """The opposing friction acts against the steer into the turn: -F_fr in a left-hand
    envelope point (a positive rack force steers left), +F_fr at a right-hand steering
    point, none at a straight one (imposed a_y = 0)."""
    env = _envelope(vehicle, "sbtv", 300.0, "opposing")
    full = [p for p in env.points if p.full_model and p.success]
    assert full and all(p.inputs["rack_force"] == pytest.approx(-300.0) for p in full)
    from sbtv.problem.envelope import EnvelopeComputer, FullPoint

    prob = get_problem(vehicle)
    comp = EnvelopeComputer(prob, env.vehicle, "sbtv", env.speed, env.mu,
                            env.slip_limits, env.settings)
    k = prob.model.input_names.index("rack_force")
    for ay, centre in ((2.0, -300.0), (-2.0, 300.0), (0.0, 0.0)):
        b = comp.full_bounds(FullPoint(0.0, ay, left_hand=False))
        lo, hi = (prob.full.unpack_x(v)["inputs"][k] for v in (b.lbx, b.ubx))
        assert lo == pytest.approx(centre) and hi == pytest.approx(centre)


def test_exact_friction_derivative_has_the_brackets_sign(vehicle):
    """The exact sensitivity of PI to the band: zero for the nominal, negative opposing,
    positive assisting, and equal to a central difference of whole envelopes."""
    prob = get_problem(vehicle)
    name = "steering.rack_friction_max"
    g = {f: envelope_gradients(prob, _envelope(vehicle, "sbtv", 300.0, f), [name])[name]["pi"]
         for f in ("none", "opposing", "assisting")}
    assert g["none"] == 0.0
    assert g["opposing"] < -1e-3 < 1e-3 < g["assisting"]
    h = 3.0
    fd = (_envelope(vehicle, "sbtv", 300.0 + h, "assisting").pi
          - _envelope(vehicle, "sbtv", 300.0 - h, "assisting").pi) / (2 * h)
    assert g["assisting"] == pytest.approx(fd, rel=5e-3)


def test_an_unknown_friction_setting_is_refused():
    with pytest.raises(ConfigError, match="rack_friction"):
        dataclasses.replace(EnvelopeSettings(), rack_friction="helping").validate()


@pytest.mark.slow
def test_a_study_reports_the_friction_bracket(tmp_path):
    """``[envelope] friction_bracket = true`` stores each case's ratings with the friction
    opposing and assisting, and the report's cases table shows them as a bracket about the
    nominal."""
    import h5py
    from helpers import run_small_study

    from sbtv.report.build import build_report

    text = ('[study]\nname = "bracket"\n[cases]\nmodes = ["sbtv"]\nspeeds_kph = [50.0]\n'
            "steering = false\n[envelope]\nn_initial = 5\nmax_points = 16\n"
            "friction_bracket = true\n")
    out = run_small_study(tmp_path, text, "bracket")
    with h5py.File(out) as f:
        (a,) = [g.attrs for g in f["cases"].values()]
        lo, nominal, hi = (a[k] for k in ("performance_index_friction_opposing",
                                          "performance_index",
                                          "performance_index_friction_assisting"))
    assert lo < nominal < hi
    html = build_report(out, tmp_path / "rep").read_text()
    assert "friction bracket" in html and f"{lo:.1f}" in html and f"{hi:.1f}" in html
