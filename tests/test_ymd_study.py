"""Yaw-moment diagrams in a study: the [ymd] table is checked before any work, its points
reach the results file (failed ones included, as gaps), the report draws them and the
ymd-csv export lists every one."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from helpers import refused_study, run_small_study, tiny_study, write_study

from sbtv.errors import ConfigError
from sbtv.study import load_study

YMD = """[ymd]
beta_deg = [-3.0, 0.0, 3.0, 14.0]
steer_deg = { start = -2.0, stop = 2.0, num = 3 }
slip_limits = "drivable"
"""
"""A tiny diagram whose beta = 14 deg row lies beyond the drivability limits: gaps."""


pytestmark = pytest.mark.usefixtures("interpreted_ymd")


def _refused(tmp_path, ymd, *fragments, arch=None):
    text = tiny_study("y", extra="")
    if arch is not None:
        text = text.replace('modes = ["sbw"]', f"architectures = [{arch}]")
    refused_study(tmp_path, text + ymd, *fragments)


def test_bad_ymd_tables_are_refused_before_any_work(tmp_path):
    _refused(tmp_path, "[ymd]\nbetas = [0.0, 1.0]\n", "ymd.betas")
    _refused(tmp_path, "[ymd]\nbeta_deg = [1.0]\n", "ymd.beta_deg", "at least 2")
    _refused(tmp_path, "[ymd]\nbeta_deg = [0.0, 40.0]\n", "ymd.beta_deg", "25 deg")
    _refused(tmp_path, '[ymd]\nkinds = ["constant_torque"]\n', "ymd.kinds")
    _refused(tmp_path, "[ymd]\nsteer_deg = [1.0, 1.0]\n", "ymd.steer_deg", "distinct")
    _refused(tmp_path, "[ymd]\nradius_m = -5.0\n", "ymd.radius_m")
    _refused(tmp_path, "[ymd]\nradius_m = inf\n", "ymd.radius_m")
    _refused(tmp_path, "[ymd]\nbeta_deg = [0.0, nan]\n", "ymd.beta_deg")
    _refused(tmp_path, "[ymd]\nbeta_deg = { start = -8, stop = 8, num = 1000 }\n"
             "steer_deg = { start = -4, stop = 4, num = 1000 }\n", "ymd.beta_deg", "10000")
    _refused(tmp_path, '[ymd]\nkinds = ["constant_radius"]\nradius_steer_deg = [2.0]\n',
             "ymd.radius_steer_deg")
    # an architecture whose front axle has no steering input of its own
    _refused(tmp_path, "[ymd]\n", "ymd.steer_input", "rear_only",
             arch='{ name = "rear_only", rear_steering = "sbw", front_drive = "equal" }')


def test_a_study_without_ymd_keeps_its_case_ids(tmp_path):
    plain = load_study(write_study(tmp_path, tiny_study("y"), "a.toml"))
    with_ymd = load_study(write_study(tmp_path, tiny_study("y") + YMD, "b.toml"))
    assert "ymd" not in plain.cases[0].inputs
    assert with_ymd.cases[0].inputs["ymd"]["beta_deg"] == [-3.0, 0.0, 3.0, 14.0]
    assert plain.cases[0].case_id != with_ymd.cases[0].case_id


@pytest.fixture(scope="module")
def ymd_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("ymd")
    return d, run_small_study(d, tiny_study("ymd") + YMD, "ymd")


def test_points_reach_the_file_with_their_gaps(ymd_file):
    from sbtv.store import open_results

    _, path = ymd_file
    (case,) = open_results(path).cases.values()
    y = case.ymd
    grid = np.asarray(y["point"]) == "grid"
    assert grid.sum() == 4 * 3
    beyond = grid & (np.asarray(y["beta"]) > math.radians(10))
    assert beyond.sum() == 3 and not np.asarray(y["success"])[beyond].any()
    assert np.isnan(np.asarray(y["yaw_moment"])[beyond]).all()
    assert all(s != "optimal" for s in np.asarray(y["status"])[beyond])
    inside = grid & ~beyond
    assert np.asarray(y["success"])[inside].all()
    assert case.attrs["ymd_constant_speed_n_failed"] == 3
    assert case.attrs["ymd_constant_speed_dN_dbeta_straight"] > 0
    assert np.isfinite(case.attrs["ymd_constant_speed_limit_ay"])
    assert case.columns["ymd.state"] == case.columns["envelope.state"]


@pytest.mark.slow
def test_report_and_export_show_every_point(ymd_file, tmp_path):
    from sbtv.report import build_report, export
    from sbtv.store import open_results

    d, path = ymd_file
    page = build_report(path, tmp_path / "rep").read_text()
    assert 'id="ymd"' in page and "Yaw-moment diagrams" in page
    assert (tmp_path / "rep" / "tables" / "ymd_derivatives.csv").is_file()
    assert any(f.name.startswith("ymd_") for f in (tmp_path / "rep" / "figures").iterdir())
    assert "constant_speed grid" in page  # the failed points in the failures table
    out = export(path, "ymd-csv", tmp_path / "p.ymd.csv")
    rows = list(csv.DictReader(out.open()))
    (case,) = open_results(path).cases.values()
    assert len(rows) == len(case.ymd["point"])
    failed = [r for r in rows if r["success"] == "False"]
    assert len(failed) >= 3 and all(r["yaw_moment_nm"] == "nan" for r in failed)
    ok = [r for r in rows if r["success"] == "True" and r["point"] == "grid"]
    r = ok[0]
    norm = float(r["yaw_moment_nm"]) / float(r["yaw_moment_norm"])
    assert norm == pytest.approx(case.attrs["ymd_constant_speed_normaliser"])
    with pytest.raises(ConfigError, match="yaw-moment diagrams"):
        plain = run_small_study(d, tiny_study("plain"), "plain")
        export(plain, "ymd-csv", tmp_path / "q.csv")


@pytest.mark.skipif(__import__("shutil").which("chromium") is None,
                    reason="chromium not installed (.ci/run installs Debian's chromium)")
@pytest.mark.slow
def test_the_hover_plotter_draws_a_gap_not_a_bridge(tmp_path):
    """A missing point (NaN: a diagram point that did not converge) ends the line in the
    report's own plotter, as Chromium renders it: three points, the middle one missing, are
    two separate segments, never one line through the gap."""
    import re
    import subprocess

    from sbtv.report.page import Report

    rep = Report(tmp_path)
    traces = [{"name": "gap", "colour": "#1f77b4", "dash": "solid", "x": [0.0, 1.0, 2.0, 3.0],
               "y": [0.0, float("nan"), 1.0, 2.0], "tips": [["a"], ["b"], ["c"], ["d"]]},
              {"name": "whole", "colour": "#ff7f0e", "dash": "solid", "x": [0.0, 1.0, 2.0],
               "y": [1.0, 2.0, 3.0], "tips": [["e"], ["f"], ["g"]]}]
    rep.section("s", "s", rep.interactive(traces, {"title": "t", "xlabel": "x",
                                                   "ylabel": "y"}, "g"))
    page = rep.write("gap")
    dom = subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu",
                          f"--user-data-dir={tmp_path / 'profile'}",
                          "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    lines = re.findall(r"<polyline[^>]*points=\"([^\"]*)\"[^>]*stroke=\"([^\"]*)\"", dom)
    by_colour: dict[str, list[int]] = {}
    for points, colour in lines:
        by_colour.setdefault(colour, []).append(len(points.split()))
    assert sorted(by_colour["#1f77b4"]) == [1, 2], lines  # 0 | 2, 3: the gap kept
    assert by_colour["#ff7f0e"] == [3], lines
    assert len(re.findall(r"<circle", dom)) == 6  # a marker for each existing point


def test_the_ymd_command(tmp_path, capsys):
    """``sbtv ymd`` prints the diagram, its trims, limit and derivatives and writes every
    point; an existing --out file and an architecture whose front has no steering input
    are refused before any work."""
    from sbtv.cli import main

    out = tmp_path / "d.csv"
    rc = main(["ymd", "--mode", "sbw", "--beta=-2:2:3", "--steer=-1,0,1", "--no-authority",
               "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "limit a_y = " in text and "N_beta" in text and "9 grid points, 0 not converged" in text
    rows = list(csv.DictReader(out.open()))
    assert sum(r["point"] == "grid" for r in rows) == 9
    before = out.read_bytes()  # an existing file is never replaced, before any work
    rc = main(["ymd", "--mode", "sbw", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "a new file (it exists" in err and out.read_bytes() == before
    rc = main(["ymd", "--architecture", "rear_steering=sbw,front_drive=equal"])
    err = capsys.readouterr().err
    assert rc == 2 and "steer_input" in err and "Traceback" not in err
