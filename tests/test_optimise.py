"""Parameter optimisation: optimum vs brute-force scan, bounds, reproducible stochastic runs,
history replay (resume), and a study with an optimisation."""

import numpy as np
import pytest

import sbtv
from sbtv.study.optimise import OptimisationSpec, optimise

SETTINGS = {"n_initial": 5, "max_points": 12}


def _spec(method, **kw):
    base = dict(name="t", objective="pi_acc", method=method, mode="sbtv",
                parameters={"front.kingpin.caster_trail": (0.0, 0.06)}, max_iterations=15,
                envelope=SETTINGS)
    base.update(kw)
    return OptimisationSpec(**base)


def _scan(vehicle, name, lo, hi, n=7):
    st = sbtv.EnvelopeSettings(accelerating_only=True, **SETTINGS)
    grid = np.linspace(lo, hi, n)
    vals = [sbtv.envelope(vehicle, mode="sbtv", overrides={name: float(v)}, settings=st).pi_acc
            for v in grid]
    return grid, np.array(vals)


@pytest.mark.slow
def test_one_parameter_optimum_agrees_with_a_grid_scan(vehicle):
    grid, vals = _scan(vehicle, "front.kingpin.caster_trail", 0.0, 0.06)
    res = optimise(_spec("slsqp"), vehicle)
    p = res.optimum["front.kingpin.caster_trail"]
    assert 0.0 <= p <= 0.06                                   # bounds respected
    assert abs(p - grid[np.argmax(vals)]) <= grid[1] - grid[0]
    assert res.value >= vals.max() - 1e-6
    assert res.value >= res.initial_value
    assert all(np.isfinite(e.gradient["front.kingpin.caster_trail"]) for e in res.evaluations)


@pytest.mark.slow
def test_derivative_free_methods_respect_bounds_and_are_reproducible(vehicle):
    # reproducibility and bounds need no accurate envelope: 8 points each, one generation
    spec = _spec("differential-evolution", max_iterations=1, seed=3,
                 parameters={"front.kingpin.caster_trail": (0.01, 0.05),
                             "front.spacer_width": (0.0, 0.05)},
                 envelope={"n_initial": 3, "max_points": 8})
    a = optimise(spec, vehicle)
    b = optimise(spec, vehicle)
    assert [e.parameters for e in a.evaluations] == [e.parameters for e in b.evaluations]
    assert a.optimum == b.optimum and a.value == b.value
    for e in a.evaluations:
        assert 0.01 <= e.parameters["front.kingpin.caster_trail"] <= 0.05
        assert 0.0 <= e.parameters["front.spacer_width"] <= 0.05
    nm = optimise(_spec("nelder-mead", max_iterations=8), vehicle)
    assert 0.0 <= nm.optimum["front.kingpin.caster_trail"] <= 0.06


def test_recorded_history_replays_without_solving(vehicle):
    spec = _spec("slsqp", max_iterations=5)
    first = optimise(spec, vehicle)
    from sbtv.study.optimise import CACHE_DECIMALS

    cache = {}
    for e in first.evaluations:
        z = (e.parameters["front.kingpin.caster_trail"] - 0.0) / 0.06
        cache[(round(z, CACHE_DECIMALS),)] = e
    again = optimise(spec, vehicle, cache=cache)
    assert all(e.cached for e in again.evaluations)
    assert again.optimum == first.optimum


@pytest.mark.slow
def test_study_with_an_optimisation(tmp_path):
    from sbtv.store import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    p = tmp_path / "o.toml"
    p.write_text("""
[study]
name = "opt"
[cases]
modes = ["sbtv"]
steering = false
accelerating_only = true
[envelope]
n_initial = 5
max_points = 12
[[optimisation]]
name = "trail"
objective = "pi_acc"
method = "slsqp"
max_iterations = 5
parameters = { "front.kingpin.caster_trail" = [0.0, 0.06] }
""")
    st = load_study(p)
    out = tmp_path / "o.h5"
    run_study(st, out, executor="serial", quiet=True)
    res = open_results(out)
    rec = res.optimisation["trail"]
    assert rec["attrs"]["complete"] and len(rec["history"]["value"]) >= 2
    opt_case = res.cases[rec["attrs"]["optimum_case"]]
    assert opt_case.attrs["kind"] == "optimum"
    assert opt_case.attrs["performance_index_acc"] == pytest.approx(rec["attrs"]["value"])
    again = run_study(st, out, executor="serial", quiet=True, resume=True)
    assert again.computed == 0
    # the report's optimisation table: objective before and after, evaluations, time
    import csv

    from sbtv.report import build_report

    build_report(out, tmp_path / "rep")
    table = {r["item"]: r["value"] for r in csv.DictReader(
        open(tmp_path / "rep" / "tables" / "optimisation_trail_result.csv"))}
    assert float(table["objective PI_acc after [(m/s²)²]"]) == pytest.approx(rec["attrs"]["value"])
    assert int(table["evaluations"]) == len(rec["history"]["value"])
    assert float(table["time [s]"]) > 0
    key = next(k for k in table if k.startswith("front.kingpin.caster_trail (bounds [0, "
                                                "0.06] SI)"))
    trail = float(table[key])
    on_bound = min(abs(trail - 0.0), abs(trail - 0.06)) <= 1e-6 * 0.06
    assert ("BOUND: the range, not the physics" in key) == on_bound, (key, trail)


@pytest.mark.slow
def test_constraints_on_track_and_steering_index(vehicle):
    track = OptimisationSpec(name="t", objective="pi_acc", method="slsqp", mode="sbtv",
                             parameters={"front.spacer_width": (0.0, 0.1)}, max_iterations=10,
                             envelope=SETTINGS,
                             constraints=[{"metric": "front_track", "max": 1.644 + 0.06}])
    r = optimise(track, vehicle)
    from sbtv.model.kinematics import geometry_at_design

    v = vehicle.with_overrides(r.optimum)
    assert 2 * geometry_at_design(v, "front")["half_track"] <= 1.704 + 1e-6
    assert r.optimum["front.spacer_width"] == pytest.approx(0.03, abs=1e-3)  # binds
    si = OptimisationSpec(name="s", objective="pi", method="slsqp", mode="sbtv",
                          accelerating_only=False,
                          parameters={"front.kingpin.kingpin_offset": (0.02, 0.08)},
                          max_iterations=15, envelope=SETTINGS,
                          constraints=[{"metric": "si", "equals": -0.004}])   # eq. (6.1)
    r = optimise(si, vehicle)
    best = next(e for e in r.evaluations if e.parameters == r.optimum)
    assert best.si == pytest.approx(-0.004, abs=1e-5)
    from sbtv.errors import ConfigError

    with pytest.raises(ConfigError, match="slsqp or differential-evolution"):
        optimise(OptimisationSpec(name="n", objective="pi_acc", method="nelder-mead",
                                  parameters={"front.spacer_width": (0.0, 0.1)},
                                  constraints=[{"metric": "front_track", "max": 1.7}]), vehicle)
