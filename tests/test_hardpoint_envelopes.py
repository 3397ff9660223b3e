"""Envelopes on the hardpoint linkages (issue #26): every point of the three modes at 50 and
100 km/h converges, the exact sensitivities to hardpoint coordinates equal frozen-mesh
differences, and the ratings stay near the kingpin model whose geometry the bundled
hardpoints reproduce. Run interpreted (SBTV_JIT=0): the structure's compile (~2 min on a
cold cache) would cost more than these envelopes."""

import pytest

import sbtv
from sbtv.api import get_problem
from sbtv.problem.envelope import EnvelopeSettings
from sbtv.problem.qss import ProblemCache
from sbtv.problem.sensitivity import envelope_gradients, frozen_mesh_areas

pytestmark = pytest.mark.slow

HARDPOINTS = {"front.kinematics": "hardpoints", "rear.kinematics": "hardpoints"}


@pytest.fixture(scope="module")
def hp():
    mp = pytest.MonkeyPatch()
    mp.setenv("SBTV_JIT", "0")
    cache = ProblemCache()
    veh = sbtv.default_vehicle().with_overrides(HARDPOINTS)
    # no stability analysis (interpreted here, a third of each point): these tests check
    # convergence, areas and their derivatives, which do not depend on it
    st = EnvelopeSettings(stability=False)
    envs = {(m, v): sbtv.envelope(veh, mode=m, speed_kph=v, problems=cache, settings=st)
            for m in ("sbw", "sbtv", "combined") for v in (50, 100)}
    yield veh, cache, envs
    mp.undo()


def test_every_point_converges_in_the_three_modes(hp):
    _, _, envs = hp
    for key, env in envs.items():
        assert env.complete, (key, [(p.kind, p.status) for p in env.failed])
        assert len(env.points) >= 30


def test_ratings_stay_near_the_equivalent_kingpin_model(hp, vehicle):
    """The bundled hardpoints reproduce the kingpin model's design geometry to first order;
    what differs is second order (axis migration, camber and roll-centre curves) and the
    split links' Ackermann (-19 % against 50 %). Measured: SbW PI within 1 %, SbTV +5 % /
    +9 % at 50 / 100 km/h (docs/kinematics.md); the bound is twice that."""
    _, _, envs = hp
    for (mode, v), env in envs.items():
        ref = sbtv.envelope(vehicle, mode=mode, speed_kph=v)
        tol = 0.02 if mode != "sbtv" else 0.18
        assert env.pi == pytest.approx(ref.pi, rel=tol), (mode, v, env.pi, ref.pi)


@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_exact_sensitivities_to_hardpoints_equal_frozen_mesh_differences(hp, mode):
    veh, cache, envs = hp
    env = envs[(mode, 50)]
    prob = get_problem(env.vehicle, cache)
    names = ["front.hardpoints.lower_front_outer.y", "front.hardpoints.upper_outer.x",
             "front.hardpoints.tie_outer.x", "front.hardpoints.spring_lower.y",
             "rear.hardpoints.upper_outer.y", "front.wheel_x_offset"]
    ex = envelope_gradients(prob, env, names, frozen=True)
    for name in names:
        v0 = env.vehicle.get(name)
        h = 1e-5
        plus = frozen_mesh_areas(prob, env, name, v0 + h)
        minus = frozen_mesh_areas(prob, env, name, v0 - h)
        for j, metric in enumerate(("pi", "pi_acc")):
            fd = (plus[j] - minus[j]) / (2 * h)
            assert ex[name][metric] == pytest.approx(fd, rel=1e-3, abs=1e-2), (
                name, metric, ex[name][metric], fd)


def test_the_equivalent_kingpin_model_has_the_same_linear_range(hp):
    """A kingpin-model vehicle with the linkage's first-order kinematics and its wheel rates
    per unit of the axis point's travel (kc.equivalent_kingpin) has the same linear steering
    behaviour: SbW's SI (fit over half the range) measured 0.3 % apart and its slope at
    a_y -> 0 1.8 % apart (the rest is second order, as the nonlinear range shows: SbW PI 0.6 %
    apart, SbTV's 5 %, the axis migration the kingpin model cannot have). Bounds: 1 % and
    3 %."""
    from sbtv.model.kc import equivalent_kingpin

    veh, cache, _ = hp
    eq = veh.with_overrides({**equivalent_kingpin(veh, "front"),
                             **equivalent_kingpin(veh, "rear")})
    a = sbtv.steering_characteristic(veh, mode="sbw", speed_kph=50, problems=cache)
    mp = pytest.MonkeyPatch()
    mp.setenv("SBTV_JIT", "1")  # the kingpin structure is the suite's compiled one
    try:
        b = sbtv.steering_characteristic(eq, mode="sbw", speed_kph=50)
    finally:
        mp.undo()
    assert a.steering_index == pytest.approx(b.steering_index, rel=0.01)
    assert a.steering_index_linear == pytest.approx(b.steering_index_linear, rel=0.03)
