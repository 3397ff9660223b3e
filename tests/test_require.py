"""Envelope requirements (EnvelopeSettings.require): a self-centring rack as a constraint of
the point NLP, stable points only, and the exact sensitivities through the new row."""

import numpy as np
import pytest

import sbtv
from sbtv.api import get_problem
from sbtv.errors import ConfigError
from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings
from sbtv.problem.qss import SELF_CENTRING_MARGIN
from sbtv.problem.sensitivity import envelope_gradients, frozen_mesh_areas

TRAIL = -0.02
"""A front caster trail (m) that loses the self-alignment at most SbTV points (27 of 41 at
50 km/h): what the unconstrained geometry optimisation drifted towards (issue #16)."""


@pytest.fixture(scope="module")
def self_steering(vehicle):
    return vehicle.with_overrides({"front.kingpin.caster_trail": TRAIL})


@pytest.fixture(scope="module")
def envs(self_steering):
    return {req: sbtv.envelope(self_steering, mode="sbtv", speed_kph=50,
                               settings=EnvelopeSettings(require=req))
            for req in ("none", "self_centring", "stable")}


def _converged_full(env):
    return [p for p in env.points if p.success and p.full_model]


@pytest.mark.slow
def test_a_self_steering_geometry_buys_pi_with_unstable_points(envs):
    free = envs["none"]
    k = np.array([p.stability.rack_stiffness for p in _converged_full(free)])
    assert (k > 0).sum() >= 10  # the rack steers itself in at many points
    assert sum(p.stability.status == "unstable" for p in _converged_full(free)) >= 10


@pytest.mark.slow
def test_self_centring_requirement_holds_at_every_point_and_costs_pi(envs):
    req = envs["self_centring"]
    pts = _converged_full(req)
    assert len(pts) >= 10
    k = np.array([p.stability.rack_stiffness for p in pts])
    assert (k <= -SELF_CENTRING_MARGIN * (1 - 1e-6)).all(), k.max()
    assert "self_centring" in {a for p in pts for a in p.active_rows}  # it binds somewhere
    assert req.pi < 0.8 * envs["none"].pi  # 35.2 against 54.8 (m/s^2)^2


@pytest.mark.slow
def test_stable_requirement_rejects_unstable_points_as_recorded_failures(envs):
    env = envs["stable"]
    rejected = [p for p in env.points if p.status == "unstable"]
    assert rejected and all(not p.success and "rejected: unstable" in p.message
                            for p in rejected)
    assert all(p.stability.status == "stable" for p in env.points if p.success
               and p.full_model)
    assert not env.complete
    # a rating from stable points only: below the free envelope's, or NaN with its reason
    # when an end of the envelope has no stable point
    assert (np.isnan(env.pi) and env.pi_reason()) or env.pi < envs["none"].pi


def test_requirements_change_nothing_on_a_self_centring_geometry(vehicle):
    """At 100 km/h the default geometry self-centres at every SbTV point (-180 kN/m at
    worst) and, without tyre lag, every point is stable: each requirement gives the same
    envelope. (With the tyres' lag the free rack shimmies at every point,
    tests/test_relaxation.py, and ``stable`` rejects them all; this checks the
    requirements' mechanics on the lag-free analysis.)"""
    veh = vehicle.with_overrides({"front.tyre.relaxation": 0.0, "rear.tyre.relaxation": 0.0})
    envs = {r: sbtv.envelope(veh, mode="sbtv", speed_kph=100,
                             settings=EnvelopeSettings(require=r))
            for r in ("none", "self_centring", "stable")}
    assert all(p.stability.status == "stable" for p in envs["none"].points if p.success)
    for r in ("self_centring", "stable"):
        assert envs[r].pi == pytest.approx(envs["none"].pi, rel=1e-6)
        assert len(envs[r].points) == len(envs["none"].points)


def test_exact_gradient_through_the_self_centring_row(vehicle):
    """The exact d PI/d theta (envelope theorem, multipliers of the self-centring row
    included) equals the frozen-mesh central difference where the row binds: the default
    geometry with a 350 kN/m margin (the row active, no point infeasible: at 400 kN/m, the
    margin before issue #25's tyre and shaft moments, a grid point is infeasible now that
    the least self-centring point holds -151 kN/m instead of -190)."""
    veh = vehicle
    env = sbtv.envelope(veh, mode="sbtv", speed_kph=50,
                        settings=EnvelopeSettings(require="self_centring", n_initial=5,
                                                  max_points=12, self_centring_margin=3.5e5))
    assert env.complete
    prob = get_problem(veh, settings=env.settings)
    assert prob.structure.self_centring
    assert any("self_centring" in p.active_rows for p in env.points if p.success)
    names = ["front.kingpin.caster_angle", "front.kingpin.kingpin_offset"]
    ex = envelope_gradients(prob, env, names, frozen=True)
    for name in names:
        v0 = veh.get(name)
        h = 1e-4 * abs(v0)
        plus = frozen_mesh_areas(prob, env, name, v0 + h)
        minus = frozen_mesh_areas(prob, env, name, v0 - h)
        fd = (plus[0] - minus[0]) / (2 * h)
        assert ex[name]["pi"] == pytest.approx(fd, rel=1e-3, abs=1e-6 * abs(env.pi / v0)), (
            name, ex[name]["pi"], fd)


def test_requirement_settings_are_validated(vehicle):
    with pytest.raises(ConfigError, match="require"):
        EnvelopeSettings(require="unsinkable").validate()
    with pytest.raises(ConfigError, match="stability"):
        EnvelopeSettings(require="stable", stability=False).validate()
    with pytest.raises(ConfigError, match="self_centring_margin"):
        EnvelopeSettings(self_centring_margin=-1.0).validate()
    # a problem without the row cannot serve a self-centring envelope
    with pytest.raises(ConfigError, match="self-centring row"):
        EnvelopeComputer(get_problem(vehicle), vehicle, "sbtv", 14.0, 1.0, "drivable",
                         EnvelopeSettings(require="self_centring"))


@pytest.mark.slow
def test_the_command_line_says_whether_a_requirement_was_binding(envs, vehicle):
    from sbtv.cli.point import require_text

    text = require_text("self_centring", envs["self_centring"].points)
    n = int(text.split(" at ")[1].split(" of ")[0])
    assert n >= 1 and "not binding" not in text
    plain = sbtv.envelope(vehicle, mode="sbtv", speed_kph=50,
                          settings=EnvelopeSettings(require="self_centring"))
    assert "at 0 of" in require_text("self_centring", plain.points)
    assert "not binding" in require_text("self_centring", plain.points)
    stable = require_text("stable", envs["stable"].points)
    assert "rejected as unstable" in stable and "not binding" not in stable
