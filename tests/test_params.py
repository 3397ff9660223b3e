"""Vehicle parameter set: loading, sources, validation messages, overrides."""

import math
import tomllib
from importlib import resources

import pytest

from sbtv.errors import ConfigError
from sbtv.model.params import all_leaf_paths, bundled_vehicles, from_dict, load_vehicle, to_dict


def _raw_default():
    text = resources.files("sbtv.model").joinpath("data/x5_e70_sbtv.toml").read_text()
    return tomllib.loads(text)


def test_default_vehicle_thesis_values(vehicle):
    assert vehicle.wheelbase == 2.933
    assert vehicle.front.track == 1.644 and vehicle.rear.track == 1.650
    assert vehicle.chassis.total_mass == 2843.0
    assert vehicle.powertrain.motor_power_max == 84e3
    assert vehicle.powertrain.motor_torque_max == 305.0
    assert vehicle.powertrain.gear_ratio == 5.5
    assert vehicle.front.anti_roll_bar_rate == 28500.0
    assert vehicle.rear.anti_roll_bar_rate == 22700.0
    assert math.isclose(vehicle.front.kingpin.caster_angle, math.radians(7.0))


def test_every_default_value_has_a_source(vehicle):
    missing = [p for p in all_leaf_paths() if p != "name" and not vehicle.sources.get(p)]
    assert missing == []
    assert "x5_e70_sbtv" in bundled_vehicles()


def test_plain_values_file_roundtrip(tmp_path, vehicle):
    import tomli_w

    path = tmp_path / "veh.toml"
    path.write_text(tomli_w.dumps(to_dict(vehicle)))
    again = load_vehicle(path)
    assert again == vehicle
    assert again.sources == {}


def _expect(data, key, fragment, source="test.toml"):
    with pytest.raises(ConfigError) as exc:
        from_dict(data, source)
    msg = str(exc.value)
    assert source in msg and key in msg and fragment in msg, msg


def test_unknown_key_is_named_with_suggestion():
    data = _raw_default()
    data["front"]["kingpin"]["castor_trail"] = 0.02
    _expect(data, "front.kingpin.castor_trail", "did you mean front.kingpin.caster_trail")


def test_missing_key():
    data = _raw_default()
    del data["rear"]["spring_rate"]
    _expect(data, "rear.spring_rate", "missing")


def test_wrong_type():
    data = _raw_default()
    data["chassis"]["total_mass"] = "heavy"
    _expect(data, "chassis.total_mass", "a number in kg")


def test_negative_mass_out_of_range():
    data = _raw_default()
    data["chassis"]["total_mass"] = -5.0
    _expect(data, "chassis.total_mass", "(0, 10000] kg")


def test_track_must_be_positive():
    data = _raw_default()
    data["front"]["track"] = 0.0
    _expect(data, "front.track", "(0, 3] m")


def test_sliding_slip_above_peak_slip():
    data = _raw_default()
    data["front"]["tyre"]["sxs_n"] = 0.1
    _expect(data, "front.tyre.sxs_n", "s_M < s_S")


def test_sliding_force_not_above_peak():
    data = _raw_default()
    data["rear"]["tyre"]["fys_2n"] = 1e5
    _expect(data, "rear.tyre.fys_2n", "F_S <= F_M")


def test_cog_behind_rear_axle_rejected():
    data = _raw_default()
    data["chassis"]["cog_x"] = 3.5
    _expect(data, "chassis.cog_x", "below the wheelbase")


def test_unknown_angle_unit():
    data = _raw_default()
    data["front"]["kingpin"]["caster_angle"] = {"value": 7, "unit": "grad"}
    _expect(data, "front.kingpin.caster_angle.unit", "one of ['deg', 'rad']")


def test_override_validated_and_sourced(vehicle):
    v2 = vehicle.with_overrides({"front.spacer_width": 0.035})
    assert v2.front.spacer_width == 0.035
    assert "override" in v2.sources["front.spacer_width"]
    with pytest.raises(ConfigError, match=r"<override>: key 'front.spacer_width'.*\[0, 0.2\]"):
        vehicle.with_overrides({"front.spacer_width": 0.5})
    with pytest.raises(ConfigError, match="did you mean front.spacer_width"):
        vehicle.with_overrides({"front.spacer_wdth": 0.01})


def test_missing_file_message():
    with pytest.raises(ConfigError, match="bundled vehicle .*x5_e70_sbtv.* or an existing TOML"):
        load_vehicle("no_such_vehicle")


def test_bad_toml_names_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("wheelbase = = 3")
    with pytest.raises(ConfigError, match="broken.toml.*valid TOML"):
        load_vehicle(path)


def test_a_350_digit_integer_is_a_clear_error(tmp_path):
    """float(10**350) overflows: the error names the file and the key, with or without a
    unit, in a file and in overrides (it was an OverflowError traceback)."""
    import pytest as _pytest

    from sbtv.cli import main
    from sbtv.errors import ConfigError
    from sbtv.model.params import load_vehicle

    assert main(["vehicle", "init", "big", "--out", str(tmp_path / "v.toml")]) == 0
    f = tmp_path / "v.toml"
    huge = "9" * 350
    text = f.read_text()
    for old, new in (("total_mass = { value = 2843.0", f"total_mass = {{ value = {huge}"),):
        f.write_text(text.replace(old, new))
        with _pytest.raises(ConfigError, match="chassis.total_mass.*too large"):
            load_vehicle(str(f))
    f.write_text(text)
    with _pytest.raises(ConfigError, match="chassis.total_mass.*too large"):
        load_vehicle(str(f), {"chassis.total_mass": int(huge)})


def test_numeric_overrides_fast_path_equals_the_file_round_trip(vehicle):
    """``with_overrides`` of numeric leaves (the study expansion's per-grid-point check)
    takes a fast path; it gives the same vehicle as the file round trip, values in units
    included, and the same errors: a value out of range, an inconsistent combination (the
    CoG behind the rear axle), an unknown key."""
    import dataclasses

    from sbtv.errors import ConfigError
    from sbtv.model.params import from_dict, to_dict

    def slow(overrides):
        data = to_dict(vehicle)
        for k, v in overrides.items():
            node = data
            *head, last = k.split(".")
            for part in head:
                node = node[part]
            node[last] = v
        return from_dict(data, "<override>")

    cases = [{"front.spacer_width": 0.03, "front.wheel_x_offset": -0.01},
             {"front.kingpin.caster_angle": {"value": 6.5, "unit": "deg"},
              "chassis.total_mass": 2500.0},
             {"rear.tyre.dfy0_n": 70000.0, "powertrain.motor_torque_max": 250.0}]
    for ov in cases:
        fast = vehicle.with_overrides(ov)
        assert to_dict(dataclasses.replace(fast, sources={})) == to_dict(slow(ov))
        assert all(fast.sources[k].startswith("override") for k in ov)
    for ov in cases:  # the expansion's check without the copy: no error either
        vehicle.check_overrides(ov)
    sxm = vehicle.front.tyre.sxm_n
    for bad, key in (({"front.spacer_width": 5.0}, "front.spacer_width"),
                     ({"chassis.cog_x": 3.5}, "chassis.cog_x"),
                     ({"front.tyre.sxs_n": 0.9 * sxm}, "front.tyre.sxs_n"),
                     ({"rear.tyre.fys_2n": 1e5}, "rear.tyre.fys_2n"),
                     ({"front.spacer_widht": 0.01}, "front.spacer_widht")):
        for check in (vehicle.with_overrides, vehicle.check_overrides):
            with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
                check(bad)
        with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
            slow(bad) if "widht" not in key else vehicle.with_overrides(bad)


def test_a_vehicle_file_is_parsed_once_per_content(tmp_path):
    """load_vehicle keeps what it parsed by the file's text: the same file twice is the
    same (frozen) Vehicle without a second parse; an edited file is read anew."""
    first = load_vehicle("x5_e70_sbtv")
    assert load_vehicle("x5_e70_sbtv") is first
    f = tmp_path / "v.toml"
    text = resources.files("sbtv.model").joinpath("data/x5_e70_sbtv.toml").read_text()
    f.write_text(text)
    a = load_vehicle(str(f))
    assert load_vehicle(str(f)) is a and a.chassis.total_mass == first.chassis.total_mass
    assert "total_mass = { value = 2843.0," in text
    f.write_text(text.replace("total_mass = { value = 2843.0,", "total_mass = { value = 2500.0,"))
    b = load_vehicle(str(f))
    assert b is not a and b.chassis.total_mass == 2500.0
    # overrides apply to a copy: the kept vehicle is unchanged
    c = load_vehicle(str(f), {"chassis.total_mass": 2400.0})
    assert c.chassis.total_mass == 2400.0 and load_vehicle(str(f)).chassis.total_mass == 2500.0
