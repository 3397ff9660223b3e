"""`sbtv run --dry-run` says how long a study will take: the compilations its structures
still need on this machine (counted against the cache) plus the cases over the workers."""

import pytest
from helpers import write_study

from sbtv.cli import main
from sbtv.study import load_study
from sbtv.study.estimate import (
    ENVELOPE_SECONDS,
    INTERPRETED_FACTOR,
    SETUP_SECONDS,
    STARTUP_SECONDS,
    STEERING_SECONDS,
    estimate,
)

STUDY = """
[study]
name = "est"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [50.0, 80.0]
steering = true
"""


def test_a_cold_cache_counts_the_structures_to_compile(tmp_path, monkeypatch):
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path / "empty"))
    monkeypatch.setenv("SBTV_JIT", "1")
    study = load_study(write_study(tmp_path, STUDY))
    est = estimate(study, workers=2)
    assert est.cases == 4 and est.workers == 2
    assert est.structures_to_compile == 1     # the thesis modes share one structure
    assert 10 < est.compile < 60               # benchmarks/compile.py: 26 s on 2 cores
    per = 4 * (ENVELOPE_SECONDS + STEERING_SECONDS) + 2 * SETUP_SECONDS
    assert est.solve == pytest.approx(STARTUP_SECONDS + per / 2)
    assert "after ~" in est.text() and "1 model structure new" in est.text()
    assert not (tmp_path / "empty").exists() or not list((tmp_path / "empty").glob("*.so"))


def test_interpreted_runs_compile_nothing_and_take_longer(tmp_path, monkeypatch):
    monkeypatch.setenv("SBTV_JIT", "0")
    study = load_study(write_study(tmp_path, STUDY))
    est = estimate(study, workers=1)
    assert est.structures_to_compile == 0 and est.compile == 0.0
    per = 4 * (ENVELOPE_SECONDS + STEERING_SECONDS) * INTERPRETED_FACTOR + SETUP_SECONDS
    assert est.total == pytest.approx(STARTUP_SECONDS + per)


def test_dry_run_prints_the_estimate(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path / "empty"))
    p = write_study(tmp_path, STUDY)
    assert main(["run", str(p), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "study est: 4 cases" in out and "estimated time: about" in out


def test_a_large_grid_resolves_its_vehicle_once_per_structure_group(tmp_path, monkeypatch):
    """A numeric override never changes the structure: a 2000-case grid resolves its
    vehicle once per mode, not once per case (the dry run of 1e4 cases took 76 s)."""
    import sbtv.api

    monkeypatch.setenv("SBTV_JIT", "0")
    calls = []
    real = sbtv.api.resolve_vehicle
    monkeypatch.setattr(sbtv.api, "resolve_vehicle",
                        lambda *a, **k: calls.append(a) or real(*a, **k))
    study = load_study(write_study(tmp_path, """
[study]
name = "big"
[cases]
modes = ["sbw", "sbtv"]
[grid]
parameters = { "front.spacer_width" = { start = 0.0, stop = 0.04, num = 1000 } }
"""))
    est = estimate(study, workers=2)
    assert est.cases == 2000 and len(calls) == 2
