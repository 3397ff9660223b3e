"""Architectures ranked at equal installed drive and gated on stability (issue #25, 7).

Four motors of the front pair's size double the installed torque and power: ``awd_sbw``
without any vectoring gained +119-135 % PI_acc over SbW for that reason alone. With
``[cases] installed = "equal"`` every motor is scaled so that the totals match the
powertrain pair's, and the report ranks an architecture with unstable points after every
stable one.
"""

from pathlib import Path

import numpy as np
import pytest

import sbtv
from sbtv.errors import ConfigError
from sbtv.model.architecture import MOTOR_LIMITS, Architecture, builtin, equal_installed
from sbtv.problem.envelope import EnvelopeSettings

AWD = Architecture("awd_sbw", front_steering="sbw", front_drive="equal", rear_drive="equal")


def _total(veh, arch, name, torque):
    out = 0.0
    for group, axle in (("powertrain", veh.powertrain.driven_axle),
                        ("second_motors", "rear" if veh.powertrain.driven_axle == "front"
                         else "front")):
        if arch.drive(axle) != "none":
            m = getattr(veh, group)
            out += 2 * getattr(m, name) * (m.gear_ratio * m.gear_efficiency if torque else 1)
    return out


@pytest.mark.parametrize("arch", [
    AWD,
    Architecture("awd_tv", front_steering="sbw", front_drive="individual",
                 rear_drive="individual"),
    Architecture("rear_only", front_steering="sbw", front_drive="none",
                 rear_drive="individual"),
])
def test_equal_installed_totals_match_the_powertrain_pair(vehicle, arch):
    """Every summed limit (wheel torque through eta i, motor power) of the sized
    architecture equals the powertrain pair's, also with second motors of another gear and
    size; the gear ratios are kept."""
    veh = vehicle.with_overrides({"second_motors.gear_ratio": 7.0,
                                  "second_motors.motor_torque_max": 200.0,
                                  "second_motors.motor_power_max": 60000.0})
    sized = veh.with_overrides(equal_installed(veh, arch))
    pair = builtin("sbw", veh)
    for name, torque in MOTOR_LIMITS.items():
        assert _total(sized, arch, name, torque) == pytest.approx(
            _total(veh, pair, name, torque), rel=1e-12), name
    assert sized.second_motors.gear_ratio == 7.0


def test_a_two_motor_architecture_is_not_resized(vehicle):
    for mode in ("sbw", "sbtv", "combined"):
        assert equal_installed(vehicle, builtin(mode, vehicle)) == {}


@pytest.mark.slow
def test_equal_installed_awd_reaches_the_same_torque_limited_ax_max(vehicle, monkeypatch):
    """At 50 km/h SbW's a_x,max is torque-limited; four motors sharing the same installed
    wheel torque reach the same a_x,max (the same total drive force, to 1 %: a torque makes
    F_x = T / r_D, and the loaded rear wheels' dynamic radius is ~0.25 % smaller, the front's
    ~0.25 % larger, at 3 m/s²: 0.63 % seen), while as built they reach far more. The
    four-motor structure runs interpreted, in a cache of its own, as in
    tests/test_architectures.py: no other test compiles it, and its gcc took 34 s of a
    cold CI run (2026-12-22) for two 14-point envelopes."""
    from sbtv.problem.qss import ProblemCache

    st = EnvelopeSettings(n_initial=5, max_points=14, stability=False)
    sbw = sbtv.envelope(vehicle, mode="sbw", speed_kph=50, settings=st)
    assert "T" in next(p for p in sbw.points if p.kind == "ax_max").border
    monkeypatch.setenv("SBTV_JIT", "0")
    own = ProblemCache()
    eq = sbtv.envelope(vehicle.with_overrides(equal_installed(vehicle, AWD)), mode=AWD,
                       speed_kph=50, settings=st, problems=own)
    built = sbtv.envelope(vehicle, mode=AWD, speed_kph=50, settings=st, problems=own)
    assert eq.ax_max == pytest.approx(sbw.ax_max, rel=1e-2)
    assert built.ax_max > 1.3 * sbw.ax_max


def test_installed_is_a_validated_study_key(tmp_path):
    from helpers import write_study

    from sbtv.study import load_study

    base = ('[study]\nname = "s"\n[cases]\nmodes = ["sbw"]\ninstalled = "{}"\n')
    st = load_study(write_study(tmp_path, base.format("equal")))
    assert all(c.inputs["installed"] == "equal" for c in st.cases)
    with pytest.raises(ConfigError, match="installed"):
        load_study(write_study(tmp_path, base.format("doubled")))
    opt = base.format("equal") + ('[[optimisation]]\nmode = "sbw"\n'
                                  'parameters = { "powertrain.motor_torque_max" = [200.0, '
                                  '400.0] }\n')
    with pytest.raises(ConfigError, match="motor parameters"):
        load_study(write_study(tmp_path, opt))


def test_ranking_puts_unstable_architectures_after_the_stable_ones(tmp_path, monkeypatch):
    """The report's ranking is gated on stability: an architecture unstable at more
    converged points than the reference (SbW) at the same operating point is ranked after
    the others, whatever its PI, and says why."""
    from sbtv.report import architectures as ar
    from sbtv.report.page import Report
    from sbtv.store.hdf5 import CaseRecord

    def case(mode, pi, unstable):
        n = 5
        env = {"success": np.ones(n, bool), "ax": np.zeros(n), "ay": np.zeros(n),
               "stability": np.array(["unstable"] * unstable + ["stable"] * (n - unstable),
                                     dtype=object),
               "stability_closed": np.array(["not computed"] * n, dtype=object)}
        attrs = {"kind": "grid", "mode": mode, "speed_kph": 50.0, "mu": 1.0,
                 "slip_limits": "drivable", "overrides": "{}", "performance_index": pi,
                 "performance_index_acc": pi / 4, "ay_max": 7.0, "n_points": n,
                 "status": "ok"}
        return CaseRecord(mode, attrs, envelope=env)

    rows: list = []
    rep = Report(Path(tmp_path))
    monkeypatch.setattr(rep, "table", lambda r, name, *a, **k: (
        rows.extend(r) if name == "architectures" else None) or "")
    monkeypatch.setattr(rep, "section", lambda *a, **k: None)
    monkeypatch.setattr(ar, "overlay_figure", lambda *a, **k: "")
    ar.architecture_ranking(rep, [case("sbw", 60.0, 0), case("all_in", 90.0, 3),
                                  case("sbtv", 40.0, 0)])
    order = [(r["architecture"], r["rank"]) for r in rows]
    assert order == [("sbw", 1), ("sbtv", 2), ("all_in", 3)]
    assert rows[2]["gate"].startswith("unstable at 3 of 5 points (the reference at 0)")
    assert rows[0]["gate"] == "not gated"
    # where the reference is itself unstable at its limit, only more than that gates
    rows.clear()
    ar.architecture_ranking(rep, [case("sbw", 60.0, 2), case("all_in", 90.0, 2),
                                  case("combined", 80.0, 4)])
    assert [r["architecture"] for r in rows] == ["all_in", "sbw", "combined"]
