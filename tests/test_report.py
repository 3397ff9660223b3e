"""Reports and exports from small real results files."""

import csv
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
from helpers import run_small_study
from PIL import Image

from sbtv.report import build_report, export
from sbtv.store import open_results

STUDY = """
[study]
name = "rep"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [50.0, 75.0]
steering = true
steering_points = 5
[envelope]
n_initial = 3
max_points = 8
[[sensitivity]]
name = "geo"
modes = ["sbtv"]
parameters = ["front.kingpin.kingpin_offset"]
method = "exact"
"""


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    return run_small_study(tmp_path_factory.mktemp("rep"), STUDY, "rep")


@pytest.fixture(scope="module")
def report(results, tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    return build_report(results, out)


@pytest.mark.slow
def test_report_has_every_section(report, results):
    text = report.read_text()
    for sid in ("comparison", "cases", "envelopes", "steering", "demand", "sens_geo",
                "failures", "provenance"):
        assert f'id="{sid}"' in text, sid
    # the sensitivity as parameter x metric (elasticity and derivative), a tornado per metric
    tables = report.parent / "tables"
    pivot = list(csv.DictReader(open(tables / "sensitivity_geo_pivot.csv")))
    assert pivot and {"e_pi", "d_pi", "e_si", "d_si"} <= set(pivot[0])
    for metric in ("pi", "pi_acc", "ay_max", "si"):
        assert (report.parent / "figures" / f"tornado_geo_{metric}.png").is_file(), metric
    # the comparison: every sbtv point against sbw at the same operating point
    comp = list(csv.DictReader(open(tables / "architectures.csv")))
    assert {r["architecture"] for r in comp} == {"sbw", "sbtv"}
    assert all(float(r["dPI_%"]) == 0.0 for r in comp if r["architecture"] == "sbw")
    # the cases table shows every case's label with its own PI and PI_acc, rounded to what
    # the model can claim (0.1 (m/s²)², sbtv.report.columns), in one row, under headers a
    # person reads, with their units; nothing is shown as "nan"
    for head in ("<th>PI [(m/s²)²]</th>", "<th>PI_acc [(m/s²)²]</th>",
                 "<th>a_y,max [m/s²]</th>", "<th>speed [km/h]</th>", "<th>v_crit [km/h]</th>"):
        assert head in text, head
    assert "<th>speed_kph</th>" not in text and "<td>nan</td>" not in text
    rows = re.findall(r"<tr>(.*?)</tr>", text)
    for c in open_results(results).cases.values():
        cells = [f"<td>{c.label}</td>",
                 f"<td>{c.attrs['performance_index']:.1f}</td>",
                 f"<td>{c.attrs['performance_index_acc']:.1f}</td>"]
        assert any(all(cell in r for cell in cells) for r in rows), c.label
    assert "sbtv_version" in text and "[study]" in text


@pytest.mark.slow
def test_figures_exist_and_are_not_blank(report):
    imgs = re.findall(r'<img src="([^"]+)"', report.read_text())
    assert len(imgs) >= 5
    for src in imgs:
        f = report.parent / src
        assert f.is_file() and f.stat().st_size > 5000
        assert f.with_suffix(".svg").is_file()
        px = np.asarray(Image.open(f).convert("L"), float)
        assert px.std() > 5.0                      # not a blank canvas


@pytest.mark.slow
def test_tables_parse_back_to_stored_numbers(report, results):
    res = open_results(results)
    rows = list(csv.DictReader(open(report.parent / "tables" / "cases.csv")))
    assert len(rows) == len(res.cases)
    for r in rows:
        c = res.by_label(r["case"])
        assert float(r["PI"]) == pytest.approx(c.attrs["performance_index"], rel=1e-12)
        assert float(r["ay_max"]) == pytest.approx(c.attrs["ay_max"], rel=1e-12)
    tex = (report.parent / "tables" / "cases.tex").read_text()
    assert tex.startswith("\\begin{tabular}") and "sbtv\\_50kph\\_mu1" in tex
    sens = list(csv.DictReader(open(report.parent / "tables" / "sensitivity_geo.csv")))
    stored = res.sensitivity["geo"]
    assert [float(r["elasticity"]) for r in sens] == pytest.approx(
        [r["elasticity"] for r in stored], rel=1e-12)


@pytest.mark.slow
def test_failed_points_are_listed(tmp_path, results):
    import h5py

    broken = tmp_path / "broken.h5"
    shutil.copy(results, broken)
    with h5py.File(broken, "a") as f:
        cid = next(iter(f["cases"]))
        f["cases"][cid]["envelope"]["success"][1] = False
    text = build_report(broken, tmp_path / "r").read_text()
    assert "Failed points and cases (1)" in text


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium not installed "
                    "(.ci/run installs Debian's chromium)")
@pytest.mark.slow
def test_report_renders_in_headless_chromium(report, tmp_path):
    shot = tmp_path / "shot.png"
    cmd = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
           "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={tmp_path / 'profile'}",
           "--window-size=1200,1600", f"--screenshot={shot}", report.as_uri()]
    subprocess.run(cmd, capture_output=True, timeout=120, check=False)
    assert shot.is_file()
    px = np.asarray(Image.open(shot).convert("L"), float)
    assert px.std() > 10.0 and (px < 128).mean() > 0.01   # text and plots drawn
    dom = subprocess.run([c for c in cmd if not c.startswith("--screenshot")]
                         + ["--virtual-time-budget=20000", "--dump-dom"],
                         capture_output=True, text=True, timeout=120).stdout
    for src in re.findall(r'<img src="([^"]+)"', dom):      # every image file is there
        assert (report.parent / src).is_file(), src
    # the interactive figures rendered (plotly.js inlined: the page needs no network), and
    # no script raised an error (the page counts them on <html>)
    head = dom[:dom.index("<head>")]
    assert "data-js-errors" not in head, head
    n_divs = len(re.findall(r'<div class="h?plot" id="iplot-', report.read_text()))
    assert n_divs >= 1
    assert re.search(r'data-plots="(\d+)"', head) and int(
        re.search(r'data-plots="(\d+)"', head).group(1)) == n_divs
    assert not re.search(r"<script[^>]*\bsrc=", report.read_text())  # nothing fetched


PLOTLY_PROBE = """<script>
window.addEventListener("load", () => setTimeout(() => {
  const div = document.querySelector("div.plot");
  Plotly.Fx.hover(div, [{curveNumber: 0, pointNumber: 0}]);
  const t = div.querySelector(".hoverlayer .hovertext text");
  const lines = t ? Array.from(t.querySelectorAll("tspan.line")).map(l => l.textContent) : [];
  document.documentElement.setAttribute("data-hover", JSON.stringify(
    {text: t ? t.textContent : null, lines: lines, shown: !!t}));
}, 300));
</script>"""
"""Hovers the first point of the page's first plotly figure (plotly's own hover, as a
pointer would) and writes the tooltip's rendered text and lines onto <html>."""
OWN_PROBE = """<script>
window.addEventListener("load", () => setTimeout(() => {
  const div = document.querySelector("div.hplot");
  const c = div.querySelector("circle");
  const r = c.getBoundingClientRect();
  c.dispatchEvent(new MouseEvent("mouseover", {bubbles: true, clientX: r.x, clientY: r.y}));
  const t = div.querySelector(".tip");
  document.documentElement.setAttribute("data-hover", JSON.stringify(
    {text: t.textContent, lines: Array.from(t.children).map(l => l.textContent),
     shown: getComputedStyle(t).display !== "none"}));
}, 300));
</script>"""
"""Moves the pointer onto the first point of the page's first own hoverable figure and
writes the tooltip's rendered lines onto <html>."""
CHROMIUM = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--window-size=1200,1600"]


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium not installed "
                    "(.ci/run installs Debian's chromium)")
@pytest.mark.parametrize("plotly", [False, True], ids=["own-plotter", "plotly"])
@pytest.mark.slow
def test_tooltip_renders_its_lines_not_markup(results, tmp_path, plotly):
    """The tooltip of a g-g point, as Chromium renders it on hover: one line per field
    (never literal <br> or escaped markup), the case's label first."""
    import html

    index = build_report(results, tmp_path / "rep", plotly=plotly)
    probe = index.parent / "hover_probe.html"
    probe.write_text(index.read_text().replace(
        "</body>", (PLOTLY_PROBE if plotly else OWN_PROBE) + "</body>"))
    dom = subprocess.run([*CHROMIUM, f"--user-data-dir={tmp_path / 'profile'}",
                          "--virtual-time-budget=20000", "--dump-dom", probe.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    m = re.search(r"data-hover=\"([^\"]*)\"", dom[:dom.index("<head>")])
    assert m, "the probe did not run"
    hover = json.loads(html.unescape(m.group(1)))
    assert hover["shown"] and hover["text"], "no tooltip was drawn"
    assert "<br>" not in hover["text"] and "&lt;" not in hover["text"], hover
    lines = hover["lines"]
    labels = {c.label for c in open_results(results).cases.values()}
    assert len(lines) == 6 and lines[0] in labels, lines
    assert lines[2].startswith("a_x ") and lines[3].startswith("criterion "), lines


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium not installed "
                    "(.ci/run installs Debian's chromium)")
@pytest.mark.slow
def test_single_file_report_is_whole_and_small(results, tmp_path):
    """--single-file: one page that references no file (figures and tables embedded as
    data URIs), small (no plotly.js), and every image decodes in a browser."""
    page = build_report(results, tmp_path / "sent" / "report.html", single_file=True)
    assert page == tmp_path / "sent" / "report.html" and page.is_file()
    assert [p.name for p in (tmp_path / "sent").iterdir()] == ["report.html"]
    text = page.read_text()
    refs = re.findall(r'(?:src|href)="([^"]*)"', text)
    assert refs and all(r.startswith(("data:", "#")) for r in refs), \
        [r for r in refs if not r.startswith(("data:", "#"))]
    assert 'src="data:image/png;base64,' in text and 'href="data:text/csv;base64,' in text
    assert page.stat().st_size < 2_000_000, page.stat().st_size
    probe = """<script>window.addEventListener("load", () => {
      const imgs = Array.from(document.images);
      document.documentElement.setAttribute("data-images",
        imgs.length + "/" + imgs.filter(i => i.complete && i.naturalWidth > 0).length);
    });</script>"""
    shown = tmp_path / "probe.html"
    shown.write_text(text.replace("</body>", probe + "</body>"))
    dom = subprocess.run([*CHROMIUM, f"--user-data-dir={tmp_path / 'profile'}",
                          "--virtual-time-budget=10000", "--dump-dom", shown.as_uri()],
                         capture_output=True, text=True, timeout=120).stdout
    head = dom[:dom.index("<head>")]
    n, ok = re.search(r'data-images="(\d+)/(\d+)"', head).groups()
    assert int(n) >= 5 and n == ok, head
    assert "data-js-errors" not in head and 'data-plots="0"' not in head, head


def test_exports_round_trip(results, tmp_path):
    res = open_results(results)
    out = export(results, "csv", tmp_path / "e.csv")
    rows = list(csv.DictReader(open(out)))
    for c in res.cases.values():
        mine = [r for r in rows if r["case_id"] == c.case_id]
        assert [float(r["ay_mps2"]) for r in mine] == list(c.envelope["ay"])
    doc = json.loads(export(results, "json", tmp_path / "e.json").read_text())
    assert {c["case_id"] for c in doc["cases"]} == set(res.cases)
    # the g-g-v as TUM's tool reads it (tests/test_export_ggv.py has its semantics): the
    # tyre limits, braking with drag removed, and the drive limit in its own file
    path = export(results, "ggv-csv", tmp_path / "g.ggv.csv", mode="sbw")
    ggv = np.loadtxt(path, comments="#", delimiter=",")
    machines = np.loadtxt(tmp_path / "g.ax_max_machines.csv", comments="#", delimiter=",")
    assert ggv[:, 0] == pytest.approx([50 / 3.6, 75 / 3.6])
    for (v, ax_tyre, _), (_, ax_drive) in zip(ggv, machines, strict=True):
        c = next(c for c in res.cases.values() if c.attrs["mode"] == "sbw"
                 and abs(c.attrs["speed_kph"] / 3.6 - v) < 1e-9)
        d = c.attrs["drag_deceleration"]
        assert ax_tyre == pytest.approx(-c.attrs["ax_min"] - d, abs=1e-12)
        assert ax_drive == pytest.approx(c.attrs["ax_max"] + d, abs=1e-12)


@pytest.mark.slow
def test_solver_comparison_report(tmp_path):
    from sbtv.study.compare import collect_points, compare, write_comparison

    pts, prob = collect_points({"modes": ["sbtv"], "speeds_kph": [50.0], "mu": [1.0]},
                               quick=True)
    rows = compare(pts[:3], prob, ["ipopt", "sqp-proxqp"], progress=False)
    f = tmp_path / "cmp.h5"
    write_comparison(f, rows, {})
    text = build_report(f, tmp_path / "r").read_text()
    for sid in ("summary", "profiles", "disagreements", "provenance"):
        assert f'id="{sid}"' in text
    assert (tmp_path / "r" / "figures" / "profile_warm.png").is_file()


def test_missing_or_foreign_file_is_a_clear_error(tmp_path):
    from sbtv.errors import ConfigError

    with pytest.raises(ConfigError, match="nothere.h5.*an existing sbtv results file"):
        build_report(tmp_path / "nothere.h5", tmp_path / "r")
    junk = tmp_path / "junk.h5"
    junk.write_text("not hdf5")
    with pytest.raises(ConfigError, match="junk.h5.*this is not HDF5"):
        build_report(junk, tmp_path / "r")
    with pytest.raises(ConfigError, match="junk.h5.*this is not HDF5"):
        export(junk, "csv")


@pytest.mark.slow
def test_stability_is_stored_and_reported(report, results):
    """Every converged point carries its linearised stability (results/SCHEMA.md): the loop
    of its mode, a status, the largest real part equal to the stored eigenvalues' and the
    closed loop for SbTV only; the report's cases table counts the unstable points and the
    stability section plots them."""
    res = open_results(results)
    rows = {r["case"]: r for r in csv.DictReader(open(report.parent / "tables" / "cases.csv"))}
    for c in res.cases.values():
        e = c.envelope
        ok = np.asarray(e["success"], bool)
        mode = c.attrs["mode"]
        assert set(e["stability_loop"][ok]) == {"held" if mode == "sbw" else "open"}
        assert set(e["stability"][ok]) <= {"stable", "unstable"}
        ev = e["eigenvalues_real"][ok]
        np.testing.assert_allclose(np.nanmax(ev, axis=1), e["max_real_eigenvalue"][ok])
        # 20 / 22 mechanical states (rack held / free) and the tyres' 8 lagged slips
        assert (np.sum(np.isfinite(ev), axis=1) == (28 if mode == "sbw" else 30)).all()
        closed = set(e["stability_closed"][ok])
        assert closed == {"not computed"} if mode == "sbw" else closed <= {"stable",
                                                                            "unstable"}
        if mode == "sbtv":  # the default geometry self-centres at every SbTV point
            assert (e["rack_stiffness"][ok] < 0).all()
        unstable = int(np.sum(ok & (e["stability"] == "unstable")))
        assert rows[c.label]["unstable_points"] == str(unstable)
    assert 'id="stability"' in report.read_text()


@pytest.mark.slow
def test_report_reads_like_a_design_review(tmp_path):
    """The comparison against SbW comes first; a 1-D parameter sweep becomes line plots of
    the ratings, a 2-D scan a heat map with its best point; the border-criterion key is
    there; the cases are in study order."""
    from helpers import run_small_study

    sweep = run_small_study(tmp_path, """
[study]
name = "sweep"
[cases]
modes = ["sbtv", "sbw"]
steering = false
[envelope]
n_initial = 3
max_points = 8
stability = false
[grid]
[grid.parameters]
"front.spacer_width" = [0.0, 0.02, 0.04]
""", "sweep")
    text = build_report(sweep, tmp_path / "r1").read_text()
    sections = re.findall(r'<section id="([^"]+)">', text)
    assert sections[0] == "comparison" and "against sbw" in text
    assert "sweeps" in sections and (tmp_path / "r1/figures/sweep_front_spacer_width.png"
                                     ).is_file()
    assert "F_rack the rack force available" in text and "1 front left" in text
    rows = list(csv.DictReader(open(tmp_path / "r1/tables/cases.csv")))
    assert [r["mode"] for r in rows] == ["sbtv", "sbw"] * 3  # study order (grid point outer)
    scan = run_small_study(tmp_path, """
[study]
name = "scan"
[cases]
modes = ["sbtv"]
steering = false
accelerating_only = true
[envelope]
n_initial = 3
max_points = 8
stability = false
[grid]
[grid.parameters]
"front.spacer_width" = [0.0, 0.04]
"front.wheel_x_offset" = [-0.02, 0.02]
""", "scan")
    text = build_report(scan, tmp_path / "r2").read_text()
    assert (tmp_path / "r2/figures/heatmap_0.png").is_file()
    assert "comparison" not in re.findall(r'<section id="([^"]+)">', text)  # one mode


def test_tables_read_like_tables_not_dumps(tmp_path):
    """Headers with units, rounding per column, '-' for what was not computed, long notes
    as numbered footnotes (each text once), and the CSV keeping names and every digit."""
    from sbtv.report.columns import cell, header
    from sbtv.report.page import Report

    assert header("v_crit_kph") == "v_crit [km/h]" and header("dPI_%") == "ΔPI [%]"
    assert header("e_si") == "elasticity of SI [-]"
    assert cell("PI", 66.6666) == "66.7" and cell("SI", -0.0052841) == "-0.0053"
    assert cell("dPI_%", 0.0) == "0.0" and cell("dPI_%", 12.345) == "+12.3"
    assert cell("v_crit_kph", float("nan")) == "-" and cell("points", 41.0) == "41"
    rep = Report(tmp_path)
    note = "rack centred: the yaw comes from torque vectoring (SI = -l/v²)"
    rows = [{"architecture": "a", "PI": 1.23456, "SI_note": note},
            {"architecture": "b", "PI": float("nan"), "SI_note": ""},
            {"architecture": "c", "PI": 2.0, "SI_note": note}]
    html = str(rep.table(rows, "t", ["architecture", "PI", "SI_note"], "caption"))
    assert html.count(note) == 1 and html.count("<td>[1]</td>") == 2
    assert "<td>1.2</td>" in html and "<td>-</td>" in html and "nan" not in html
    saved = list(csv.DictReader(open(tmp_path / "tables" / "t.csv")))
    assert saved[0]["PI"] == "1.23456" and saved[1]["PI"] == "nan" and saved[2]["SI_note"] == note


def test_exports_never_overwrite_their_input_or_a_results_file(results, tmp_path):
    """An export refuses, before any work, its own input, any HDF5 file (--overwrite or
    not) and an existing file without --overwrite; with it, the file is replaced whole
    (written under a temporary name and renamed), and nothing temporary is left."""
    import h5py

    from sbtv.errors import ConfigError

    mine = tmp_path / "r.h5"
    shutil.copy(results, mine)
    with pytest.raises(ConfigError, match="other than the results file"):
        export(mine, "csv", mine)
    other = tmp_path / "other.h5"
    shutil.copy(results, other)
    for fmt in ("csv", "json", "ggv-csv"):
        with pytest.raises(ConfigError, match="HDF5 file"):
            export(mine, fmt, other, mode="sbw", overwrite=True)
    assert h5py.is_hdf5(mine) and h5py.is_hdf5(other) and open_results(other).cases
    # a results file named like an export: its default output would be itself
    odd = tmp_path / "odd.csv"
    shutil.copy(results, odd)
    with pytest.raises(ConfigError, match="other than the results file"):
        export(odd, "csv")
    assert h5py.is_hdf5(odd)
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    with pytest.raises(ConfigError, match="--overwrite replaces it"):
        export(mine, "csv", precious)
    assert precious.read_text() == "keep me"
    export(mine, "csv", precious, overwrite=True)
    assert precious.read_text().startswith("case_id,label")
    # the ggv-csv's second file counts too
    g = export(mine, "ggv-csv", tmp_path / "g.ggv.csv", mode="sbw")
    (tmp_path / "g.ggv.csv").unlink()
    with pytest.raises(ConfigError, match="ax_max_machines.csv.*--overwrite"):
        export(mine, "ggv-csv", g, mode="sbw")
    # a ggv-polar folder that holds files
    folder = tmp_path / "polar"
    folder.mkdir()
    (folder / "x").write_text("")
    with pytest.raises(ConfigError, match="--overwrite replaces the export"):
        export(mine, "ggv-polar", folder, mode="sbw")
    # a ggv-polar --out that names a file (it was NotADirectoryError after the work)
    with pytest.raises(ConfigError) as exc:
        export(mine, "ggv-polar", precious, mode="sbw", overwrite=True)
    assert "precious.txt" in str(exc.value)
    assert precious.read_text().startswith("case_id,label")
    assert not list(tmp_path.rglob("*.tmp"))


def test_exports_write_non_converged_points_as_nan_with_their_status(results, tmp_path):
    """A point that did not converge is no a_x, a_y of the vehicle: NaN (JSON null) with its
    status beside it in every export, never its infeasible iterate as numbers."""
    import h5py

    broken = tmp_path / "broken.h5"
    shutil.copy(results, broken)
    with h5py.File(broken, "a") as f:
        cid = next(iter(f["cases"]))
        f["cases"][cid]["envelope"]["success"][1] = False
        f["cases"][cid]["envelope"]["status"][1] = "infeasible"
    rows = [r for r in csv.DictReader(open(export(broken, "csv", tmp_path / "e.csv")))
            if r["case_id"] == cid]
    assert rows[1]["success"] == "False" and rows[1]["status"] == "infeasible"
    assert rows[1]["ax_mps2"] == "nan" and rows[1]["ay_mps2"] == "nan"
    assert all(float(r["ay_mps2"]) == float(r["ay_mps2"]) for r in rows if r["success"] == "True")
    doc = json.loads(export(broken, "json", tmp_path / "e.json").read_text())
    env = next(c for c in doc["cases"] if c["case_id"] == cid)["envelope"]
    assert env["ax"][1] is None and env["ay"][1] is None and env["status"][1] == "infeasible"
    assert env["ax"][0] is not None


def test_a_case_lost_by_a_worker_carries_nan_ratings():
    import math

    from sbtv.store.case import RATING_KEYS, CaseResult

    rec = CaseResult.failure("c0ffee", "worker died")  # what the runner records for it
    assert rec.status == "failed" and rec.case_id == "c0ffee"
    assert set(rec.scalars) == set(RATING_KEYS)
    assert all(math.isnan(v) for v in rec.scalars.values())


@pytest.mark.slow
def test_a_study_with_a_grid_and_a_sensitivity_reports(tmp_path):
    """The sensitivity's base case (the study's own vehicle) has no grid value: the sweep
    leaves it out instead of failing the report with KeyError: 'front.spacer_width'."""
    from helpers import run_small_study

    out = run_small_study(tmp_path, """
[study]
name = "gs"
[cases]
modes = ["sbw"]
speeds_kph = [50.0]
steering = false
[envelope]
n_initial = 3
max_points = 8
[grid]
parameters = { "front.spacer_width" = [0.0, 0.01, 0.02] }
[[sensitivity]]
name = "geo"
parameters = ["front.kingpin.kingpin_offset"]
method = "exact"
""", "gs")
    text = build_report(out, tmp_path / "r").read_text()
    assert 'id="sweeps"' in text and 'id="sens_geo"' in text


def test_export_reads_an_interrupted_runs_parts_as_the_report_does(tmp_path, monkeypatch):
    """SCHEMA.md: report and export read the parts an interrupted run left; export refused
    a parts-only file ("expected an existing sbtv results file")."""
    from helpers import tiny_study, write_study

    from sbtv.store import hdf5
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    study = load_study(write_study(tmp_path, tiny_study("parts_only", "50.0, 60.0")))

    def killed(path):
        raise KeyboardInterrupt("killed before the merge")

    monkeypatch.setattr(hdf5, "merge_parts", killed)
    out = tmp_path / "p.h5"
    with pytest.raises(KeyboardInterrupt):
        run_study(study, out, executor="serial", quiet=True)
    assert not out.exists() and hdf5.parts_dir(out).exists()
    rows = list(csv.DictReader(open(export(out, "csv", tmp_path / "p.csv"))))
    assert {r["case_id"] for r in rows} == set(open_results(out).cases) and len(
        open_results(out).cases) == 2
