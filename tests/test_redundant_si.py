"""The steering index of a redundant architecture rates the chassis (issue #25, 6).

Where torque vectoring alone can yaw the car, the least-rack steering point centres the
rack and SI = -l/v^2 exactly: it says the car corners on torque vectoring, nothing a driver
feels. With the torque-vectoring yaw moment held at zero (``tv_yaw = "zero"``, the default)
the steering points of a redundant architecture are those of the same car without the
vectoring, and SI rates its chassis balance.
"""

import math

import pytest

import sbtv
from sbtv.errors import ConfigError
from sbtv.model.architecture import Architecture

AWD = Architecture("awd_sbw", front_steering="sbw", front_drive="equal", rear_drive="equal")
AWD_TV = Architecture("awd_tv_sbw", front_steering="sbw", front_drive="individual",
                      rear_drive="individual")


def _si(vehicle, mode, speed, tv_yaw="zero", end=None):
    return sbtv.steering_characteristic(vehicle, mode=mode, speed_kph=speed, tv_yaw=tv_yaw,
                                        envelope_result=end)


def _same_points(a, b):
    """Two characteristics sampled at the same imposed a_y (the end point of one envelope)
    agree point by point and in both SIs."""
    assert a.complete and b.complete
    for p, q in zip(a.points, b.points, strict=True):
        assert a.slip_angle_difference(p) == pytest.approx(b.slip_angle_difference(q),
                                                           rel=1e-6, abs=1e-9)
    assert a.steering_index == pytest.approx(b.steering_index, rel=1e-6)
    assert a.steering_index_linear == pytest.approx(b.steering_index_linear, rel=1e-6)


def test_combined_mode_steers_like_sbw_with_the_yaw_moment_held(vehicle):
    """Combined mode (rack actuator plus torque difference) with its torque-vectoring yaw
    moment at zero is SbW at every steering point (sampled at the same imposed a_y: the
    end point of SbW's envelope): the same slip-angle differences and SI to 1e-6, and an
    SI that is not -l/v^2."""
    end = sbtv.envelope(vehicle, mode="sbw", speed_kph=100)
    sbw, comb = _si(vehicle, "sbw", 100, end=end), _si(vehicle, "combined", 100, end=end)
    _same_points(comb, sbw)
    assert comb.word == sbw.word == "understeer"
    free = _si(vehicle, "combined", 100, "free")
    v = 100 / 3.6
    # the report's mark of a centred rack: |SI + l/v^2| < 2e-5 rad/(m/s^2)
    assert abs(free.steering_index + vehicle.wheelbase / v**2) < 2e-5
    assert abs(comb.steering_index + vehicle.wheelbase / v**2) > 1e-3


def test_sbtv_keeps_its_torque_difference_as_its_steering(vehicle):
    """An SbTV axle's torque difference is its steering: holding the yaw moment changes
    nothing there (no equal-torque block applies)."""
    a, b = _si(vehicle, "sbtv", 50), _si(vehicle, "sbtv", 50, "free")
    assert a.steering_index == b.steering_index
    assert math.isfinite(a.steering_index)


@pytest.mark.slow  # two four-motor structures' characteristics, interpreted: 3 s
@pytest.mark.usefixtures("interpreted")
def test_four_motor_torque_vectoring_steers_like_four_motors_without_it(vehicle):
    """awd_tv_sbw with the yaw moment held is awd_sbw at every steering point (equal
    torques per axle), at both speeds; left free, its SI is -l/v^2 at 100 km/h."""
    for speed in (50, 100):
        end = sbtv.envelope(vehicle, mode=AWD, speed_kph=speed)
        _same_points(_si(vehicle, AWD_TV, speed, end=end), _si(vehicle, AWD, speed, end=end))
    v = 100 / 3.6
    assert abs(_si(vehicle, AWD_TV, 100, "free").steering_index
               + vehicle.wheelbase / v**2) < 2e-5


def test_an_unknown_tv_yaw_is_refused(vehicle):
    with pytest.raises(ConfigError, match="tv_yaw"):
        _si(vehicle, "combined", 50, "sometimes")
