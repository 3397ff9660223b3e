"""Solver comparison: classification rules, shifted geometric mean, profile, HDF5 round trip."""

import numpy as np
import pytest

from sbtv.solvers import KKT_TOL
from sbtv.store.comparison import (
    performance_profile,
    read_comparison,
    shifted_geometric_mean,
    summary,
)
from sbtv.study.compare import classify, collect_points, compare, write_comparison


def _row(pid, solver, obj, kkt=1e-9, time=0.01, regime="warm"):
    return {"point_id": pid, "solver": solver, "regime": regime, "objective": obj,
            "primal": kkt, "stationarity": kkt, "complementarity": kkt, "time": time,
            "iterations": 5, "termination": "converged", "message": "", "status": "optimal"}


def test_classification_rules():
    rows = [_row("a", "s1", -1.0), _row("a", "s2", -0.9), _row("a", "s3", -1.2, kkt=1e-3),
            _row("b", "s1", np.nan, kkt=np.nan)]
    classify(rows)
    assert rows[0]["success"] and rows[0]["reason"] == ""
    assert not rows[1]["success"] and "another local optimum" in rows[1]["reason"]
    assert not rows[2]["success"] and f"> {KKT_TOL:g}" in rows[2]["reason"]  # not the best
    assert not rows[3]["success"] and "no solution" in rows[3]["reason"]


def test_shifted_geometric_mean_and_profile():
    assert shifted_geometric_mean(np.array([0.01, 0.01])) == pytest.approx(0.01)
    assert shifted_geometric_mean(np.array([np.nan])) != shifted_geometric_mean(np.ones(1))
    rows = [_row("a", "fast", -1.0, time=0.01), _row("a", "slow", -1.0, time=0.04),
            _row("b", "fast", -1.0, time=0.02), _row("b", "slow", -2.0, time=0.02)]
    classify(rows)
    prof = performance_profile(rows, "warm", np.array([1.0, 4.0]))
    assert prof["fast"].tolist() == [0.5, 0.5]    # a: best; b: wrong optimum -> fails
    assert prof["slow"].tolist() == [0.5, 1.0]


def test_real_points_round_trip(tmp_path):
    pts, prob = collect_points({"modes": ["sbtv"], "speeds_kph": [50.0], "mu": [1.0]},
                               quick=True)
    assert len(pts) >= 5 and {p.nlp.name for p in pts} == {"qss_full", "qss_straight"}
    rows = compare(pts[:4], prob, ["ipopt", "sqp-proxqp"], progress=False)
    assert len(rows) == 4 * 2 * 2
    assert all(r["success"] for r in rows if r["solver"] == "ipopt" and r["regime"] == "warm")
    out = tmp_path / "cmp.h5"
    write_comparison(out, rows, {"test": True})
    back, attrs = read_comparison(out)
    assert attrs["kind"] == "solver_comparison" and len(back) == len(rows)
    assert [r["success"] for r in back] == [r["success"] for r in rows]
    s = summary(rows)
    assert {r["solver"] for r in s} == {"ipopt", "sqp-proxqp"}
    ipopt = next(r for r in s if r["solver"] == "ipopt" and r["regime"] == "warm")
    assert ipopt["median_ratio_vs_ipopt"] == pytest.approx(1.0)


def test_stress_configurations_are_the_seeds_and_within_their_ranges():
    """A seed draws the same configurations every time (the stress set and the random
    envelopes of benchmarks/envelope.py are reproducible), another seed others, each
    within the stated ranges."""
    from itertools import islice

    from sbtv.model import default_vehicle
    from sbtv.study.compare import (
        STRESS_MU,
        STRESS_PARAMETERS,
        STRESS_SPEEDS_KPH,
        STRESS_SPREAD,
        stress_configurations,
    )

    base = default_vehicle()
    a = list(islice(stress_configurations(11, base), 20))
    assert a == list(islice(stress_configurations(11, base), 20))
    assert a[0] != next(stress_configurations(12, base))
    for c in a:
        assert STRESS_SPEEDS_KPH[0] <= c["speed_kph"] <= STRESS_SPEEDS_KPH[1]
        assert STRESS_MU[0] <= c["mu"] <= STRESS_MU[1]
        assert set(c["overrides"]) == set(STRESS_PARAMETERS)
        for name, value in c["overrides"].items():
            assert abs(value / base.get(name) - 1) <= STRESS_SPREAD + 1e-12
    assert len({c["mode"] for c in a}) > 1 and len({c["slip_limits"] for c in a}) > 1
