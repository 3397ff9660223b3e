"""Failures are never numbers: a rating that cannot be computed is NaN with a reason, the
case says failed or partial, a sensitivity over failed cases is NaN with the cases named,
and sbtv run exits non-zero."""

import copy
import subprocess
import sys

import numpy as np
import pytest
from helpers import write_study

import sbtv
from sbtv.store import open_results


@pytest.fixture(scope="module")
def env50(default_envelope):
    return default_envelope("sbtv")


def test_the_area_rule(env50):
    assert env50.pi_reason() == "" and np.isfinite(env50.pi)
    e = copy.copy(env50)
    e.points = [copy.copy(p) for p in env50.points]
    grid = [p for p in e.points if p.kind == "grid"]
    grid[len(grid) // 2].success = False          # a point in between: still an area
    assert np.isfinite(e.pi) and not e.complete
    for p in e.points:
        if p.kind == "ax_max":
            p.success = False                     # an end failed: no area
    assert np.isnan(e.pi) and "ax_max point did not converge" in e.pi_reason()
    assert np.isnan(e.pi_acc) and "ax_max" in e.pi_reason(accelerating=True)
    for p in e.points:
        p.success = p.kind in ("ax_min", "ax_max")  # the two ends alone: one trapezoid
    assert np.isnan(e.pi) and "only 2 converged points" in e.pi_reason()


def test_an_envelope_that_fails_entirely_has_no_ratings():
    env = sbtv.envelope(mode="sbtv", speed_kph=250, mu=1.0)
    assert not env.solved
    assert np.isnan(env.pi) and np.isnan(env.pi_acc) and np.isnan(env.ay_max)
    assert "did not converge" in env.pi_reason()


@pytest.mark.slow
def test_failed_cases_are_failed_nan_and_counted(tmp_path):
    p = write_study(tmp_path, """
    [study]
    name = "fail"
    [cases]
    modes = ["sbtv"]
    speeds_kph = [250.0]
    [[sensitivity]]
    name = "geo"
    parameters = ["front.kingpin.caster_trail"]
    relative_step = 0.1
    """)
    out = tmp_path / "f.h5"
    proc = subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(p), "--out", str(out),
                           "--executor", "serial", "--quiet"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "3 failed" in proc.stdout
    res = open_results(out)
    for c in res.cases.values():
        a = c.attrs
        assert a["status"] == "failed" and "not computed" in a["error"]
        for k in ("performance_index", "performance_index_acc", "ay_max", "steering_index",
                  "critical_speed"):
            assert np.isnan(a[k]), k
    rows = res.sensitivity["geo"]
    assert rows and all(np.isnan(r["derivative"]) for r in rows)
    assert all("failed" in r["reason"] for r in rows)


def test_failed_points_have_no_stability_numbers():
    """A point that did not converge is no QSS state: its stability is `unknown` with the
    reason, NaN in every number (never eigenvalues of a non-equilibrium), in the envelope
    and in the stored columns."""
    from sbtv.study.compute import stability_columns

    env = sbtv.envelope(mode="sbtv", speed_kph=250, mu=1.0)
    assert env.points and not env.solved
    for p in env.points:
        for st in (p.stability, p.stability_closed):
            assert st.status == "unknown" and "did not converge" in st.reason
            assert np.isnan(st.max_real) and np.isnan(st.yaw_margin) and not st.eigenvalues.size
    cols = stability_columns(env.points)
    assert set(cols["stability"]) == {"unknown"} and np.isnan(cols["max_real_eigenvalue"]).all()
    assert np.isnan(cols["eigenvalues_real"]).all()
