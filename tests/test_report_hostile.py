"""No script injection: a results file full of hostile strings (written by another tool or an
older sbtv, bypassing the name validation) renders to a report in which every such string is
text, no file name or id carries it, and headless Chromium runs no script."""

import re
import shutil
import subprocess

import h5py
import pytest
from helpers import run_small_study

from sbtv.report import build_report

PAYLOAD = ('"><img src=x onerror="document.title=\'PWNED\'">'
           "<script>document.title='PWNED'</script>")

STUDY = """
[study]
name = "hostile"
[cases]
modes = ["sbtv"]
speeds_kph = [50.0]
steering = false
[envelope]
n_initial = 3
max_points = 8
[[sensitivity]]
name = "geo"
parameters = ["front.kingpin.kingpin_offset"]
method = "exact"
"""


@pytest.fixture(scope="module")
def hostile_file(tmp_path_factory):
    out = run_small_study(tmp_path_factory.mktemp("hostile"), STUDY, "h")
    with h5py.File(out, "a") as f:
        f.attrs["study_name"] = PAYLOAD
        f.attrs["study_text"] = PAYLOAD
        f.attrs["study_description"] = PAYLOAD
        f.move("sensitivity/geo", "sensitivity/" + PAYLOAD.replace("/", "_"))
        for g in f["cases"].values():
            g.attrs["label"] = PAYLOAD
            g.attrs["mode"] = PAYLOAD
            g.attrs["error"] = PAYLOAD
    return out


@pytest.mark.parametrize("plotly", [False, True], ids=["own-plotter", "plotly"])
@pytest.mark.slow
def test_hostile_strings_are_text_and_never_paths(hostile_file, tmp_path, plotly):
    index = build_report(hostile_file, tmp_path / "rep", plotly=plotly)
    text = index.read_text()
    assert "<script>document.title" not in text and "<img src=x" not in text
    assert "&lt;script&gt;" in text                 # the payload is there, as text
    # the page's own scripts (the error counter, plotly.js, one call per interactive
    # figure) hold JSON, not markup: the attributes of the HTML outside them
    markup = re.sub(r"<script[^>]*>.*?</script>", "", text, flags=re.S)
    for attr in re.findall(r'(?:id|href|src)="([^"]*)"', markup):
        assert re.fullmatch(r"[#A-Za-z0-9_./-]*", attr), attr
    made = [p for p in (tmp_path / "rep").rglob("*")]
    assert all(p.resolve().is_relative_to((tmp_path / "rep").resolve()) for p in made)
    assert all(re.fullmatch(r"[A-Za-z0-9_.-]+", p.name) for p in made)


@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium not installed "
                    "(.ci/run installs Debian's chromium)")
@pytest.mark.parametrize("plotly", [False, True], ids=["own-plotter", "plotly"])
@pytest.mark.slow
def test_no_script_runs_in_a_browser(hostile_file, tmp_path, plotly):
    index = build_report(hostile_file, tmp_path / "rep", plotly=plotly)
    cmd = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=3000",
           "--dump-dom", index.as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    title = re.search(r"<title>(.*?)</title>", dom, re.S)
    assert title is not None                       # the page loaded and was dumped
    assert title.group(1) != "PWNED"               # the payload would set exactly this
    assert title.group(1).startswith("sbtv report")
    assert "<img src=\"x\"" not in dom
    # the only scripts are the page's own: the error counter, the plotter (own or
    # plotly.js) and, with plotly, one call per interactive figure (the own plotter's
    # figures are JSON data blocks, which never run), and none of them raised an error
    page = index.read_text()
    n_plotly = len(re.findall(r'<div class="plot" id="iplot-', page))
    n_own = len(re.findall(r'<div class="hplot" id="iplot-', page))
    assert (n_plotly if plotly else n_own) >= 1 and (n_own if plotly else n_plotly) == 0
    assert len(re.findall(r"<script>", dom)) == 2 + n_plotly
    assert len(re.findall(r'<script type="application/json">', dom)) == n_own
    assert len(re.findall(r"<script", dom)) == 2 + n_plotly + n_own
    assert "data-js-errors" not in dom[:dom.index("<head>")]


@pytest.mark.slow
def test_the_default_report_folder_stays_under_reports(hostile_file, tmp_path, monkeypatch):
    weird = tmp_path / "...h5"
    shutil.copy(hostile_file, weird)
    monkeypatch.chdir(tmp_path)
    index = build_report(weird)
    assert index.resolve().is_relative_to((tmp_path / "reports").resolve())
    assert not (tmp_path / "index.html").exists()
