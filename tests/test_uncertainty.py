"""The uncertainty methods on functions with known answers (sbtv.study.uncertainty)."""

import math

import numpy as np
import pytest

from sbtv.study import uncertainty as un

ISHIGAMI_S1 = np.array([0.3139, 0.4424, 0.0])
ISHIGAMI_ST = np.array([0.5576, 0.4424, 0.2437])
"""Analytical indices of the Ishigami function, a = 7, b = 0.1 (Saltelli et al., Global
Sensitivity Analysis: The Primer, 2008)."""


def _ishigami(x):
    return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1])**2 + 0.1 * x[:, 2]**4 * np.sin(x[:, 0])


PI3 = [un.Distribution("uniform", -math.pi, math.pi)] * 3


@pytest.mark.slow
def test_sobol_indices_of_the_ishigami_function_and_their_seed():
    u = un.unit_samples("sobol", 1024, 3, seed=3)
    assert u.shape == (1024 * 5, 3)
    y = _ishigami(un.to_values(u, PI3))
    res = un.sobol(u, y, seed=3)
    np.testing.assert_allclose(res["S1"], ISHIGAMI_S1, atol=0.03)
    np.testing.assert_allclose(res["ST"], ISHIGAMI_ST, atol=0.03)
    assert np.all(res["ST_conf"] > 0)
    again = un.sobol(un.unit_samples("sobol", 1024, 3, seed=3), y, seed=3)
    np.testing.assert_array_equal(again["ST"], res["ST"])  # reproducible with the seed


LINEAR = np.array([3.0, -1.0, 0.5, 0.0])
LAWS = [un.Distribution("uniform", 0.0, 2.0), un.Distribution("normal", -1.0, 3.0, mean=1.0,
                                                              sd=0.5),
        un.Distribution("triangular", 0.0, 4.0, mode=1.0), un.Distribution("uniform", 5, 6)]


def test_first_order_is_exact_for_a_linear_model():
    theta0 = np.array([1.0, 1.0, 1.0, 5.5])
    fo = un.first_order(float(LINEAR @ theta0), LINEAR, theta0, LAWS)
    x = un.to_values(un.unit_samples("monte-carlo", 200_000, 4, seed=1), LAWS)
    y = x @ LINEAR
    assert fo["mean"] == pytest.approx(y.mean(), rel=2e-3)
    assert fo["sd"] == pytest.approx(y.std(), rel=5e-3)


def test_dgsm_of_a_linear_model_and_its_bound_of_the_total_index():
    """nu_i = c_i^2; for independent inputs of a linear model S_Ti = c_i^2 Var_i / D, and
    the bound C_i nu_i / D lies above it (12 / pi^2 times it for a uniform law)."""
    u = un.unit_samples("dgsm", 256, 4, seed=2)
    x = un.to_values(u, LAWS)
    grads = np.tile(LINEAR, (len(x), 1))
    res = un.dgsm(grads, x @ LINEAR, LAWS)
    np.testing.assert_allclose(res["nu"], LINEAR**2)
    var = np.array([d.variance() for d in LAWS])
    st = LINEAR**2 * var / np.sum(LINEAR**2 * var)
    assert np.all(res["bound"] >= st * 0.97)  # the sample variance's own error
    assert res["bound"][0] == pytest.approx(12 / math.pi**2 * st[0], rel=0.05)
    assert res["bound"][3] == 0.0


def test_morris_ranks_a_linear_model_by_its_effects():
    u = un.unit_samples("morris", 40, 4, seed=4)
    x = un.to_values(u, [un.Distribution("uniform", 0, 1)] * 4)
    res = un.morris(u, x @ LINEAR, seed=4)
    assert list(np.argsort(-res["mu_star"])) == [0, 1, 2, 3]
    np.testing.assert_allclose(res["mu_star"], np.abs(LINEAR), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("a, b, verdict", [
    (np.ones(20) * 2, np.ones(20), "A above B in pi in 100 % of 20 samples"),
    (np.zeros(20), np.ones(20), "A below B in pi in 100 % of 20 samples"),
    (np.r_[np.ones(12), np.zeros(8)], np.full(20, 0.5), "A ahead in pi in 60 % of 20 "
     "samples: undecided"),
])
def test_a_comparison_says_whether_it_holds(a, b, verdict):
    assert un.comparison(a, b, ("A", "B"), "pi")["verdict"] == verdict


def test_a_comparison_without_common_samples_is_nan_with_a_reason():
    out = un.comparison(np.array([np.nan]), np.array([1.0]), ("A", "B"), "pi")
    assert math.isnan(out["p_greater"]) and "no sample" in out["verdict"]


@pytest.mark.parametrize("table, key", [
    ({"dist": "gauss", "low": 0, "high": 1}, "x.dist"),
    ({"dist": "uniform", "low": 0}, "x"),
    ({"dist": "uniform", "low": 1, "high": 0.5}, "x.high"),
    ({"dist": "uniform", "low": -1, "high": 0.5}, "x"),  # below the physical range
    ({"dist": "uniform", "low": 0.6, "high": 0.9}, "x"),  # the value outside
    ({"dist": "normal", "low": 0, "high": 1}, "x.sd"),
    ({"dist": "normal", "low": 0, "high": 1, "sd": -0.1}, "x.sd"),
    ({"dist": "uniform", "low": 0, "high": 1, "mode": 0.3}, "x.mode"),
    ({"dist": "triangular", "low": 0, "high": 1, "mode": 2}, "x.mode"),
    ({"dist": "uniform", "low": 0, "high": 1, "width": 2}, "x.width"),
    ({"dist": "uniform", "low": 0, "high": float("nan")}, "x.high"),
])
def test_a_bad_law_names_its_key(table, key):
    with pytest.raises(ValueError) as err:
        un.distribution(table, 0.5, 0.0, 1.0, "x")
    assert str(err.value).startswith(key + ":")


def test_a_vehicle_file_declares_laws_next_to_its_values(tmp_path):
    from sbtv.model.params import default_vehicle, load_vehicle

    veh = default_vehicle()
    law = veh.uncertainties["front.kingpin.kingpin_offset"]
    assert (law.dist, law.low, law.high) == ("uniform", 0.026, 0.056)
    caster = veh.uncertainties["front.kingpin.caster_angle"]  # given in deg, stored in rad
    assert caster.low == pytest.approx(math.radians(6.0))
    # an override replaces the estimate: its law is dropped
    assert "front.kingpin.kingpin_offset" not in veh.with_overrides(
        {"front.kingpin.kingpin_offset": 0.05}).uncertainties
    from importlib import resources

    from sbtv.errors import ConfigError

    base = resources.files("sbtv.model").joinpath("data/x5_e70_sbtv.toml").read_text()
    text = tmp_path / "v.toml"
    text.write_text(base.replace('low = 0.026, high = 0.056', 'low = 0.05, high = 0.056'))

    with pytest.raises(ConfigError) as err:
        load_vehicle(text)
    assert err.value.key == "front.kingpin.kingpin_offset.uncertainty"
    assert "low <= the value 0.042 <= high" in err.value.expected


SMALL = """[study]
name = "unc_small"
[cases]
modes = ["sbw", "sbtv"]
speeds_kph = [50.0]
steering = false
[envelope]
n_initial = 3
max_points = 8
"""


def _run(tmp_path, text):
    from sbtv.store.hdf5 import open_results
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    path = tmp_path / "s.toml"
    path.write_text(text)
    study = load_study(path)
    summary = run_study(study, out=tmp_path / "r.h5", executor="serial", quiet=True)
    return study, summary, open_results(tmp_path / "r.h5", tables=False)


@pytest.mark.slow
def test_a_small_study_end_to_end(tmp_path):
    text = SMALL + """
[[uncertainty]]
name = "delta"
method = "first-order"
parameters = ["front.kingpin.kingpin_offset", "chassis.cog_height"]
metrics = ["pi", "ay_max"]

[[uncertainty]]
name = "mc"
method = "monte-carlo"
samples = 4
seed = 7
parameters = ["front.kingpin.kingpin_offset"]
laws = { "chassis.cog_height" = { dist = "normal", sd = 0.03, low = 0.6, high = 0.76 } }
metrics = ["pi"]
"""
    study, summary, res = _run(tmp_path, text)
    # 2 base cases with gradients, 2 modes x 4 samples
    kinds = [c.kind for c in study.cases]
    assert kinds.count("uncertainty") == 8 and summary.failed == 0
    delta, mc = res.uncertainty["delta"], res.uncertainty["mc"]
    assert delta["plan"]["method"] == "first-order"
    rows = {(r["mode"], r["metric"]): r for r in delta["ratings"]}
    base = {c.attrs["mode"]: c.attrs for c in res.cases.values() if c.attrs["kind"] == "grid"}
    # the mean moves by the gradient times the law's offset from the value: the kingpin
    # offset's law [26, 56] mm has its mean at 41 mm, 1 mm below the value; the CoG height's
    # is centred
    grad = {r["parameter"]: r["gradient"] for r in delta["indices"]
            if r["mode"] == "sbw" and r["metric"] == "pi"}
    assert rows[("sbw", "pi")]["mean"] == pytest.approx(
        base["sbw"]["performance_index"] - 0.001 * grad["front.kingpin.kingpin_offset"],
        rel=1e-9)
    assert rows[("sbtv", "pi")]["sd"] > rows[("sbw", "pi")]["sd"] > 0  # SbTV's lever
    shares = [r["value"] for r in delta["indices"] if r["mode"] == "sbtv"
              and r["metric"] == "pi"]
    assert sum(shares) == pytest.approx(1.0)
    comp = delta["comparisons"]
    assert comp and all("sbw" in r["verdict"] or "sbtv" in r["verdict"] for r in comp)
    # Monte Carlo: the same four vehicles for both modes; SbTV below SbW in every one
    mrow = {r["mode"]: r for r in mc["ratings"]}
    assert mrow["sbw"]["n"] == mrow["sbtv"]["n"] == 4
    (c,) = [r for r in mc["comparisons"] if r["metric"] == "pi"]
    assert (c["a"], c["b"], c["p_greater"]) == ("sbw", "sbtv", 1.0)
    assert c["verdict"] == "sbw above sbtv in pi in 100 % of 4 samples"
    laws = mc["plan"]["laws"]
    assert laws[1] == {"dist": "normal", "low": 0.6, "high": 0.76, "mean": 0.68, "sd": 0.03}
    # the report shows each analysis: bands, indices, the verdicts
    from sbtv.report.build import build_report

    page = build_report(tmp_path / "r.h5", out=tmp_path / "rep")
    html = page.read_text()
    assert "Uncertainty: delta" in html and "Uncertainty: mc" in html
    assert "sbw above sbtv in pi in 100 % of 4 samples" in html
    assert (tmp_path / "rep" / "tables" / "uncertainty_mc_ratings.csv").is_file()


@pytest.mark.parametrize("table, key", [
    ('method = "first-order"\nparameters = ["front.track"]', "uncertainty[0].parameters"),
    ('method = "sobol"\nsamples = 6\nparameters = ["chassis.cog_height"]',
     "uncertainty[0].samples"),
    ('method = "first-order"', "uncertainty[0].parameters"),
    ('method = "bayes"\nparameters = ["chassis.cog_height"]', "uncertainty[0].method"),
    ('method = "first-order"\nlaws = { "chassis.cog_height" = { dist = "uniform", low = 0.7, '
     'high = 0.9 } }', "uncertainty[0].laws.chassis.cog_height"),
    ('method = "first-order"\nparameters = ["chassis.cog_height"]\nmetrics = ["v_crit"]',
     "uncertainty[0].metrics"),
])
def test_the_schema_refuses_a_bad_analysis_naming_its_key(tmp_path, table, key):
    from sbtv.errors import ConfigError
    from sbtv.study import load_study

    path = tmp_path / "s.toml"
    path.write_text(SMALL + "[[uncertainty]]\n" + table + "\n")
    with pytest.raises(ConfigError) as err:
        load_study(path)
    assert err.value.key == key


def test_vehicle_show_prints_the_declared_laws(capsys):
    from sbtv.cli import main

    assert main(["vehicle", "show", "--brief"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("kingpin_offset "))
    assert "uncertain: uniform [0.026, 0.056]" in line
