"""A command line that explains itself: did-you-mean, defaults in --help, units in --set,
errors before any work, a vehicle file to start from, and where a missing file comes from."""

import pytest

from sbtv.cli import main


def _run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_misspelt_commands_get_a_suggestion(capsys):
    rc, _, err = _run(capsys, "envelop")
    assert rc == 2 and "did you mean 'envelope'" in err
    rc, _, err = _run(capsys, "vehicle", "shwo")
    assert rc == 2 and "did you mean 'show'" in err
    rc, _, err = _run(capsys, "xyzzy")
    assert rc == 2 and "unknown command 'xyzzy'" in err and "commands:" in err


def test_help_shows_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["envelope", "--help"])
    out = capsys.readouterr().out
    assert "(default: 50.0)" in out and "(default: x5_e70_sbtv)" in out


def test_set_takes_the_display_units(capsys):
    rc, out, _ = _run(capsys, "vehicle", "show", "--set", "front.spacer_width=35mm",
                      "--set", "front.kingpin.caster_angle=7.5deg", "--brief")
    assert rc == 0
    assert "0.035 m  [35 mm]" in out and "[7.5 deg]" in out
    rc, _, err = _run(capsys, "vehicle", "show", "--set", "front.spacer_width=35deg")
    assert rc == 2 and "front.spacer_width" in err and "mm" in err
    rc, _, err = _run(capsys, "vehicle", "show", "--set", "front.spacer_widht=0.01")
    assert rc == 2 and "did you mean front.spacer_width" in err


def test_plot_into_a_missing_folder_fails_before_computing(capsys, tmp_path):
    rc, out, err = _run(capsys, "envelope", "--plot", str(tmp_path / "no" / "gg.png"))
    assert rc == 2 and "existing folder" in err and out == ""


def test_a_plot_path_matplotlib_cannot_write_fails_before_computing(capsys, tmp_path):
    rc, out, err = _run(capsys, "envelope", "--plot", str(tmp_path / "gg.xyz"))
    assert rc == 2 and "a file ending in one of" in err and ".png" in err and out == ""
    rc, out, err = _run(capsys, "steering", "--plot", str(tmp_path))
    assert rc == 2 and "this is a folder" in err and out == ""


def test_report_out_that_is_a_file_is_a_clear_error(tmp_path):
    from sbtv.errors import ConfigError
    from sbtv.report import build_report

    rep = tmp_path / "not_a_folder"
    rep.write_text("x")
    with pytest.raises(ConfigError, match="a folder for the report"):
        build_report(_any_results(tmp_path), rep)


def _any_results(tmp_path):
    from helpers import run_small_study, tiny_study

    return run_small_study(tmp_path, tiny_study("tiny"), "tiny")


def test_vehicle_init_writes_a_file_that_loads(capsys, tmp_path):
    from sbtv.model.params import default_vehicle, load_vehicle, to_dict

    out = tmp_path / "mine.toml"
    rc, text, _ = _run(capsys, "vehicle", "init", "mine", "--out", str(out))
    assert rc == 0 and out.is_file()
    veh = load_vehicle(out)
    assert veh.name == "mine"
    assert {k: v for k, v in to_dict(veh).items() if k != "name"} == {
        k: v for k, v in to_dict(default_vehicle()).items() if k != "name"}
    assert out.read_text().startswith("# mine: a vehicle for sbtv")
    rc, _, err = _run(capsys, "vehicle", "init", "mine", "--out", str(out))
    assert rc == 2 and "--overwrite" in err
    rc, _, err = _run(capsys, "vehicle", "init", "../evil")
    assert rc == 2 and "NAME" in err


def test_a_missing_results_file_names_its_study(capsys, tmp_path, monkeypatch):
    (tmp_path / "studies").mkdir()
    (tmp_path / "studies" / "mine.toml").write_text('[study]\nname = "speeds"\n')
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(capsys, "export", "results/speeds.h5", "--format", "ggv-csv")
    assert rc == 2 and "sbtv run studies/mine.toml" in err
    rc, _, err = _run(capsys, "report", "results/other.h5")
    assert rc == 2 and "sbtv run STUDY.toml" in err


def test_run_summary_in_study_order_with_units(capsys, tmp_path):
    study = tmp_path / "s.toml"
    study.write_text("""
[study]
name = "order"
[cases]
modes = ["sbtv", "sbw"]
speeds_kph = [80.0, 40.0]
steering = false
[envelope]
n_initial = 5
max_points = 12
""")
    rc, out, _ = _run(capsys, "run", str(study), "--out", str(tmp_path / "o.h5"),
                      "--executor", "serial", "--quiet")
    assert rc == 0
    lines = [ln.split()[0] for ln in out.splitlines() if ln.startswith(("sbw_", "sbtv_"))]
    assert lines == ["sbtv_80kph_mu1", "sbtv_40kph_mu1", "sbw_80kph_mu1", "sbw_40kph_mu1"]
    assert "(m/s²)²" in out and "km/h" in out
    # the failed points, counted as the report's failures table counts them
    from sbtv.store import open_results

    head = next(ln for ln in out.splitlines() if ln.startswith("case "))
    assert "failed" in head
    for c in open_results(tmp_path / "o.h5").cases.values():
        row = next(ln for ln in out.splitlines() if ln.startswith(c.label + " "))
        assert row.split()[-2] == str(int((~c.envelope["success"].astype(bool)).sum()))


def test_speed_takes_units_and_the_header_says_both(capsys, monkeypatch):
    from sbtv.units import speed_kph

    monkeypatch.setenv("SBTV_JIT", "1")  # restored after --no-compile sets it to 0

    assert speed_kph("50") == 50.0 and speed_kph("50kph") == pytest.approx(50.0)
    assert speed_kph("50 km/h") == pytest.approx(50.0)
    assert speed_kph("13.9m/s") == pytest.approx(13.9 * 3.6)
    with pytest.raises(ValueError, match="m/s"):
        speed_kph("13.9mph")
    with pytest.raises(SystemExit):
        main(["envelope", "--speed", "13.9mph"])
    err = capsys.readouterr().err
    assert "argument --speed: '13.9mph': a speed in km/h, or with a unit" in err
    rc, out, _ = _run(capsys, "envelope", "--mode", "sbw", "--speed", "13.9m/s", "--points",
                      "8", "--initial-points", "3", "--no-compile")
    assert rc == 0 and "v=50.04 km/h (13.90 m/s)" in out and "mode=sbw" in out


def test_plurals_and_the_rated_si_is_named(capsys, monkeypatch):
    from sbtv.units import plural

    monkeypatch.setenv("SBTV_JIT", "1")

    assert plural(1, "case") == "1 case" and plural(2, "case") == "2 cases"
    assert plural(0, "case") == "0 cases"
    rc, out, _ = _run(capsys, "steering", "--mode", "sbw", "--points", "4", "--no-compile")
    assert rc == 0 and "SI (the rating) = " in out and "not a rating" in out


def test_vehicle_show_prints_each_range_as_the_readme_says(capsys):
    rc, out, _ = _run(capsys, "vehicle", "show")
    assert rc == 0
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("total_mass"))
    assert "range (0, 10000]" in line and "thesis Table 1-2" in line
    share = next(ln for ln in out.splitlines() if ln.strip().startswith("front_share"))
    assert "range [0, 1]" in share


def test_an_optimum_on_its_bound_is_flagged():
    from sbtv.ratings import bound_note

    assert "LOWER BOUND" in bound_note(0.01, 0.01, 0.05)
    assert "UPPER BOUND" in bound_note(0.05 - 1e-10, 0.01, 0.05)
    assert bound_note(0.03, 0.01, 0.05) == ""


def test_run_refuses_contradictory_or_ignored_options(capsys, tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('[study]\nname = "x"\n[cases]\nmodes = ["sbw"]\n')
    rc, _, err = _run(capsys, "run", str(study), "--resume", "--overwrite")
    assert rc == 2 and "--resume/--overwrite" in err
    rc, _, err = _run(capsys, "run", str(study), "--scheduler", "tcp://127.0.0.1:1")
    assert rc == 2 and "--executor dask" in err
    for bad in ("99999999999999999999", "0", "٣"):
        with pytest.raises(SystemExit):
            main(["run", str(study), "--workers", bad])
        assert "expected an integer in [1, 256]" in capsys.readouterr().err


def test_envelope_exits_non_zero_when_no_point_converged(capsys, monkeypatch):
    import sbtv.api

    real = sbtv.api.envelope

    def nothing_converges(*a, **k):
        env = real(*a, **k)
        for p in env.points:
            p.success = False
            p.status = "infeasible"
        return env

    monkeypatch.setattr(sbtv.api, "envelope", nothing_converges)
    rc, _, err = _run(capsys, "envelope", "--mode", "sbw", "--points", "8",
                      "--initial-points", "3")
    assert rc == 1 and "no envelope point converged" in err


def test_vehicle_show_never_prints_raw_control_characters(capsys, tmp_path):
    assert main(["vehicle", "init", "ansi", "--out", str(tmp_path / "a.toml")]) == 0
    f = tmp_path / "a.toml"
    f.write_text(f.read_text().replace('source = "thesis Table 1-2 (vehicle weight',
                                       'source = "\\u001b[31mRED\\u001b[0m (vehicle weight', 1))
    capsys.readouterr()
    rc, out, _ = _run(capsys, "vehicle", "show", str(f))
    assert rc == 0 and "\x1b" not in out and "\\x1b[31mRED" in out


def test_set_refuses_unicode_digits(capsys):
    rc, _, err = _run(capsys, "vehicle", "show", "--set", "front.spacer_width=٣mm")
    assert rc == 2 and "front.spacer_width" in err
