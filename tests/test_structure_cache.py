"""The compiled QSS problem holds only the structure: results never depend on which vehicle
a process built first (issue: order-independent problems)."""

import numpy as np
import pytest
from helpers import write_study

import sbtv
from sbtv.problem.envelope import EnvelopeSettings
from sbtv.problem.qss import ProblemCache, QSSStructure

SMALL = EnvelopeSettings(n_initial=5, max_points=12)
# values far from the default vehicle's, in every group the compiled problem once took
# from its first vehicle: tyre friction and peak slips (slip bounds), motor torque (variable
# box and scale), steering (rack force limit)
OTHER = {"front.tyre.friction_ref": 0.8, "rear.tyre.friction_ref": 0.8,
         "front.tyre.sxm_n": 0.10, "rear.tyre.sym_2n": 0.22,
         "powertrain.motor_torque_max": 200.0, "steering.actuator_force_max": 6000.0}


def _arrays(env):
    return (np.array([p.ax for p in env.points]), np.array([p.ay for p in env.points]),
            np.array([p.x_scaled for p in env.points if p.x_scaled.size == 19]))


def test_structure_is_hashable_and_holds_no_values(vehicle):
    other = vehicle.with_overrides(OTHER)
    assert QSSStructure.of(vehicle) == QSSStructure.of(other)
    assert hash(QSSStructure.of(vehicle)) == hash(QSSStructure.of(other))
    cache = ProblemCache()
    assert cache.get(vehicle) is cache.get(other) and len(cache) == 1


def test_a_fresh_cache_passed_in_is_the_one_used(vehicle):
    """``problems=ProblemCache()`` builds in that cache: an empty cache has len 0, and
    ``problems or PROBLEMS`` used the process's cache instead, so every "fresh build" of a
    caller (the build-order test below, the interpreted structures of the tests) was the
    process's."""
    from sbtv.api import PROBLEMS, get_problem

    fresh = ProblemCache()
    prob = get_problem(vehicle, fresh)
    assert len(fresh) == 1 and fresh.get(vehicle) is prob
    assert get_problem(vehicle) is PROBLEMS.get(vehicle) and prob is not PROBLEMS.get(vehicle)


def test_a_vehicle_of_another_structure_is_refused(vehicle):
    from sbtv.errors import ConfigError
    from sbtv.problem.envelope import EnvelopeComputer

    rear = vehicle.with_overrides({"powertrain.driven_axle": "rear"})
    with pytest.raises(ConfigError, match=r"powertrain\.driven_axle.*driven_axle='front'.*"
                                          r"got .*driven_axle='rear'"):
        EnvelopeComputer(ProblemCache().get(vehicle), rear, "sbtv", 13.9, 1.0, "drivable",
                         SMALL)


@pytest.mark.parametrize("slip", ["drivable", "off"])
def test_slip_bounds_come_from_the_call_vehicle(vehicle, slip):
    other = vehicle.with_overrides(OTHER)
    built_by_default, built_by_other = ProblemCache().get(vehicle), ProblemCache().get(other)
    for v in (vehicle, other):
        a = built_by_default.slip_bounds(v, slip, 1.0)
        b = built_by_other.slip_bounds(v, slip, 1.0)
        for k in a:
            np.testing.assert_array_equal(a[k][0], b[k][0])
            np.testing.assert_array_equal(a[k][1], b[k][1])
    # and they do depend on the vehicle: mu_0 = 0.8 scales the limits by 1 / 0.8
    sx_def = built_by_default.slip_bounds(vehicle, slip, 1.0)["sx"][1]
    sx_oth = built_by_default.slip_bounds(other, slip, 1.0)["sx"][1]
    if slip == "drivable":
        np.testing.assert_allclose(sx_oth, sx_def / 0.8)
    else:
        assert not np.allclose(sx_oth, sx_def)


@pytest.fixture(scope="module")
def built_by(vehicle):
    """Two fresh caches of the one structure: built by the default vehicle (whose envelope
    is then computed first in it) and by the other vehicle alone (a build takes ~2.5 s)."""
    a_first, alone = ProblemCache(), ProblemCache()
    a_first.get(vehicle)
    alone.get(vehicle.with_overrides(OTHER))
    return a_first, alone


@pytest.mark.parametrize("slip", ["drivable", "off"])
@pytest.mark.parametrize("mode", ["sbw", "sbtv"])
def test_envelope_of_b_does_not_depend_on_building_a_first(vehicle, built_by, mode, slip):
    other = vehicle.with_overrides(OTHER)
    a_first, fresh = built_by
    sbtv.envelope(vehicle, mode=mode, settings=SMALL, slip_limits=slip, problems=a_first)
    after_a = sbtv.envelope(other, mode=mode, settings=SMALL, slip_limits=slip,
                            problems=a_first)
    alone = sbtv.envelope(other, mode=mode, settings=SMALL, slip_limits=slip,
                          problems=fresh)
    assert after_a.pi == alone.pi
    for x, y in zip(_arrays(after_a), _arrays(alone), strict=True):
        np.testing.assert_array_equal(x, y)


@pytest.mark.slow
def test_processes_equal_serial_bit_for_bit_on_a_tyre_and_motor_grid(tmp_path):
    from sbtv.store import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    p = write_study(tmp_path, """
        [study]
        name = "order"
        [cases]
        modes = ["sbtv"]
        speeds_kph = [50.0]
        [envelope]
        n_initial = 3
        max_points = 8
        [grid]
        [grid.parameters]
        "front.tyre.friction_ref" = [0.8, 1.0]
        "powertrain.motor_torque_max" = [200.0, 305.0]
        """, "grid.toml")
    st = load_study(p)
    run_study(st, tmp_path / "serial.h5", executor="serial", quiet=True)
    run_study(st, tmp_path / "proc.h5", executor="processes", workers=2, quiet=True)
    a, b = open_results(tmp_path / "serial.h5"), open_results(tmp_path / "proc.h5")
    assert set(a.cases) == set(b.cases) and len(a.cases) == 4
    pis = set()
    for cid, c in a.cases.items():
        d = b.cases[cid]
        assert c.attrs["performance_index"] == d.attrs["performance_index"]
        pis.add(c.attrs["performance_index"])
        for col in ("ax", "ay", "state", "inputs"):
            np.testing.assert_array_equal(np.asarray(c.envelope[col]),
                                          np.asarray(d.envelope[col]))
    assert len(pis) == 4  # the parameters matter, so the comparison means something
