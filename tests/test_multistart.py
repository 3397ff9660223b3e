"""A cheap multi-start where an envelope has several local optima (issue #25, 8).

Brake-by-wire SbTV's braking flank alternates between branches (racks of opposite sign,
brakes on different wheels): a grid point at 100 km/h sat 0.12 m/s^2 below the chord of its
neighbours. Where a point's neighbours disagree with it, it is solved again from each of
them and from its own solution with the rack mirrored, and the best verified optimum kept.
"""

import pytest

import sbtv
from sbtv.model.architecture import Architecture
from sbtv.problem.envelope import EnvelopeSettings

BBW = Architecture("bbw_sbtv", front_steering="sbtv", front_drive="individual",
                   brakes="by_wire")


def _env(vehicle, mode, speed, multistart):
    return sbtv.envelope(vehicle, mode=mode, speed_kph=speed,
                         settings=EnvelopeSettings(multistart=multistart, stability=False))


@pytest.mark.slow  # two brake-by-wire envelopes at 100 km/h, interpreted: 3 s
@pytest.mark.usefixtures("interpreted")
def test_multistart_lifts_a_point_off_a_worse_branch(vehicle):
    """At 100 km/h the brake-by-wire envelope has a point on a worse branch: the
    multi-start finds a higher verified optimum at the same imposed a_x (counted), and
    no point of the envelope is lower than without it."""
    off, on = _env(vehicle, BBW, 100, False), _env(vehicle, BBW, 100, True)
    assert on.multistart["checked"] >= 1 and on.multistart["improved"] >= 1
    assert on.multistart["largest_gain"] > 0.05
    assert off.multistart == {"checked": 0, "improved": 0, "largest_gain": 0.0}
    by_target = {p.ax_target: p for p in off.points if p.success and p.ax_target is not None
                 and p.ay_target is None}
    lifted = 0
    for p in on.points:
        q = by_target.get(p.ax_target) if p.ay_target is None else None
        if q is None or not p.success:
            continue
        assert p.ay >= q.ay - 1e-4
        lifted += p.ay > q.ay + 0.05
    assert lifted >= 1
    assert on.pi > off.pi


def test_multistart_costs_nothing_on_a_smooth_envelope(vehicle):
    """The default vehicle's SbTV envelope bends below its chords by at most 0.013 m/s^2
    between neighbours and its rack crosses zero once: nothing is solved again, and the
    envelope is the same."""
    off, on = _env(vehicle, "sbtv", 50, False), _env(vehicle, "sbtv", 50, True)
    assert on.multistart["checked"] == 0
    assert on.pi == off.pi


def test_an_imposed_ay_point_is_judged_again_by_its_nearer_final_neighbours(vehicle):
    """The first random configuration of seed 9301 (combined, 52 km/h, mu 0.78, no slip
    limits): the SQP's point at a_y = 6.49 on the a_x,max end lay 0.18 m/s^2 inside the
    chord of its final neighbours, refined around it later, but outside its parents' chord,
    so the multi-start never saw it (PI 1.3e-3 below IPOPT's). Judged again by the nearer
    neighbours, it is lifted; no imposed-a_y point is left more than DENT_TOL inside them."""
    from sbtv.problem.envelope import EnvelopeComputer
    from sbtv.study.compare import stress_configurations

    c = next(stress_configurations(9301, vehicle))
    assert c["mode"] == "combined" and c["slip_limits"] == "off"
    car = vehicle.with_overrides(c["overrides"])
    env = sbtv.envelope(car, mode=c["mode"], speed_kph=c["speed_kph"], mu=c["mu"],
                        slip_limits=c["slip_limits"],
                        settings=EnvelopeSettings(solver="sqp-daqp", fallback_solver="none",
                                                  stability=False))
    assert env.multistart["improved"] >= 1 and env.multistart["largest_gain"] > 0.1
    for side in (1.0, -1.0):
        steep = sorted((p for p in env.points if p.success and p.ay_target is not None
                        and p.spec.weights[1] == side), key=lambda p: p.ay)
        for lo, pt, hi in zip(steep, steep[1:], steep[2:], strict=False):  # triples
            chord = lo.ax + (pt.ay - lo.ay) / (hi.ay - lo.ay) * (hi.ax - lo.ax)
            near = hi.ay - lo.ay < 0.5  # the refined end: close neighbours
            assert not near or side * (chord - pt.ax) <= EnvelopeComputer.DENT_TOL, (
                pt.ay, pt.ax, chord)
    ipopt = sbtv.envelope(car, mode=c["mode"], speed_kph=c["speed_kph"], mu=c["mu"],
                          slip_limits=c["slip_limits"],
                          settings=EnvelopeSettings(solver="ipopt", fallback_solver="none",
                                                    stability=False))
    assert abs(env.pi - ipopt.pi) / ipopt.pi < 5e-4
