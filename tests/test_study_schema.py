"""The declared study schema: every table's fields documented, the generic validator's
messages (file, dotted key, what was expected), parsing separate from expansion."""

import copy
import dataclasses

import pytest

from sbtv.errors import ConfigError
from sbtv.study import schema
from sbtv.study.fields import describe, flag, integer, names, number, parse_table

BASE = {"study": {"name": "s"}, "cases": {"modes": ["sbtv"]}}
P = {"front.spacer_width": [0.0, 0.1]}


def _with(**tables):
    d = copy.deepcopy(BASE)
    d.update(tables)
    return d


BAD = [
    ({"cases": {}}, "study", "a [study] table"),
    (_with(study={"name": "a b"}), "study.name", "letters, digits, '_' and '-'"),
    (_with(study={"name": ".."}), "study.name", "letters, digits"),
    (_with(optimisation=[{"name": "/cases", "parameters": P}]), "optimisation[0].name",
     "letters, digits"),
    (_with(sensitivity=[{"name": "/grid/x", "parameters": ["chassis.total_mass"],
                         "relative_step": 0.1}]), "sensitivity[0].name", "letters, digits"),
    (_with(sensitivity=[{"name": "a/b", "parameters": ["chassis.total_mass"],
                         "relative_step": 0.1}]), "sensitivity[0].name", "letters, digits"),
    (_with(sensitivity=[{"name": '"><img src=x onerror=alert(1)>',
                         "parameters": ["chassis.total_mass"], "relative_step": 0.1}]),
     "sensitivity[0].name", "letters, digits"),
    (_with(sensitivity=[{"name": "g", "parameters": ["chassis.total_mass"],
                         "relative_step": 0.1},
                        {"name": "g", "parameters": ["chassis.cog_x"], "relative_step": 0.1}]),
     "sensitivity[1].name", "no other [[sensitivity]]"),
    (_with(study={"name": "s", "descr": "x"}), "study.descr", "did you mean 'study.description'"),
    (_with(vehicle={"name": "x5_e70_sbtv", "path": "a.toml"}), "vehicle", "exactly one of"),
    (_with(vehicle={"name": "x5_e70_sbtv", "overrides": 3}), "vehicle.overrides", "a table"),
    ({"study": {"name": "s"}}, "cases", "a [cases] table"),
    (_with(cases={"modes": []}), "cases.modes", "a non-empty list of mode names"),
    (_with(cases={"modes": [1]}), "cases.modes", "a list of mode names"),
    (_with(cases={"modes": ["xx"]}), "cases.modes", "modes from ['sbw', 'sbtv', 'combined']"),
    (_with(cases={"speeds_kph": [1000]}), "cases.speeds_kph", "speeds in [5, 300] km/h"),
    (_with(cases={"mu": [5.0]}), "cases.mu", "friction coefficients in [0.05, 2]"),
    (_with(cases={"slip_limits": ["loose"]}), "cases.slip_limits", "presets from"),
    (_with(cases={"solver": "gurobi"}), "cases.solver", "one of ["),
    (_with(cases={"steering_points": True}), "cases.steering_points", "an integer in [4, 100]"),
    (_with(cases={"accelerating_only": 1}), "cases.accelerating_only", "true or false"),
    (_with(envelope={"n_intial": 3}), "envelope.n_intial", "did you mean 'envelope.n_initial'"),
    (_with(envelope={"max_points": 3}), "envelope.max_points", "at least n_initial + 5"),
    (_with(grid={"parameters": {}}), "grid.parameters", "a non-empty table"),
    (_with(grid={"combine": "cross", "parameters": P}), "grid.combine", "'product', 'zip'"),
    (_with(grid={"parameters": {"front.spacer_width": {"start": 0, "num": 2}}}),
     "grid.parameters.front.spacer_width.stop", "the key is missing"),
    (_with(sensitivity=[{"name": "a"}]), "sensitivity[0].parameters", "parameter paths"),
    (_with(sensitivity=[{"parameters": ["chassis.total_mass"], "relative_step": 0.1,
                         "absolute_step": 0.1}]), "sensitivity[0].relative_step",
     "exactly one of"),
    (_with(sensitivity=[{"parameters": ["chassis.total_mass"], "relative_step": 0.9}]),
     "sensitivity[0].relative_step", "<= 0.5"),
    (_with(sensitivity=[{"parameters": ["mu"], "method": "exact"}]),
     "sensitivity[0].parameters", "vehicle parameters only"),
    (_with(sensitivity={"parameters": ["chassis.total_mass"]}), "sensitivity",
     "an array of tables"),
    (_with(optimisation=[{"name": "o"}]), "optimisation[0].parameters", "[lo, hi]"),
    (_with(optimisation=[{"parameters": {"front.spacer_width": [0.1, 0.0]}}]),
     "optimisation[0].parameters.front.spacer_width", "lo < hi"),
    (_with(optimisation=[{"parameters": {"front.spacer_width": 0.1}}]),
     "optimisation[0].parameters.front.spacer_width", "two numbers"),
    (_with(optimisation=[{"speed_kph": 900, "parameters": P}]), "optimisation[0].speed_kph",
     "a number in [5, 300]"),
    (_with(optimisation=[{"name": "a", "parameters": P}, {"name": "a", "parameters": P}]),
     "optimisation[1].name", "unique"),
    (_with(case={"x": 1}), "case", "did you mean 'cases'"),
    # a huge num made its values before the case count refused them (issue #30 item 13)
    (_with(grid={"parameters": {"front.spacer_width": {"start": 0.0, "stop": 0.01,
                                                      "num": 10**12}}}),
     "grid.parameters.front.spacer_width.num", "at most 100000 values"),
    # a NUL passed --dry-run and then crashed the run in HDF5 (issue #30 item 12)
    (_with(study={"name": "s", "description": "a\x00b"}), "study.description",
     "without NUL characters"),
]


@pytest.mark.parametrize("raw, key, fragment", BAD, ids=[b[1] for b in BAD])
def test_hostile_study_tables_name_the_file_key_and_expectation(raw, key, fragment):
    with pytest.raises(ConfigError) as exc:
        schema.parse_study(raw, "my_study.toml")
    assert exc.value.key == key
    assert str(exc.value).startswith("my_study.toml: ")
    assert fragment in str(exc.value)


@pytest.mark.parametrize("table", [schema.StudyTable, schema.VehicleTable, schema.CasesTable,
                                   schema.EnvelopeTable, schema.GridTable,
                                   schema.SensitivityTable, schema.OptimisationTable])
def test_every_declared_field_is_documented(table):
    rows = describe(table)
    assert rows and all(doc for _, _, _, doc in rows)
    assert {r[0] for r in rows} == {f.name for f in dataclasses.fields(table)}


def test_the_generic_validator_on_a_declared_table():
    @dataclasses.dataclass
    class T:
        on: bool = flag(True, "a switch")
        n: int = integer(3, "a count", 1, 10)
        x: float = number(None, "a number", 0.0, 1.0, unit="m")
        modes: list = names(["a"], "modes", "mode names", ("a", "b"), plural="modes")

    t = parse_table("f.toml", "t.", {"n": 4, "x": 1, "modes": "b"}, T)
    assert (t.on, t.n, t.x, t.modes) == (True, 4, 1.0, ["b"])  # int accepted, scalar listed
    for raw, key, frag in (({"n": 11}, "t.n", "an integer in [1, 10]"),
                           ({"n": 2.0}, "t.n", "an integer"),
                           ({"x": True}, "t.x", "a number in [0, 1]"),
                           ({"x": float("nan")}, "t.x", "a number in [0, 1]"),
                           ({"modes": ["c"]}, "t.modes", "modes from ['a', 'b']"),
                           ({"mode": ["a"]}, "t.mode", "did you mean 't.modes'")):
        with pytest.raises(ConfigError) as exc:
            parse_table("f.toml", "t.", raw, T)
        assert exc.value.key == key and frag in str(exc.value)


def test_parsing_is_separate_from_expansion():
    raw = _with(cases={"modes": ["sbw", "sbtv"], "speeds_kph": [30, 60]},
                grid={"parameters": {"front.spacer_width": {"start": 0, "stop": 0.02,
                                                            "num": 3}}})
    spec = schema.parse_spec(raw, "<t>")
    assert spec.grid_axes["front.spacer_width"] == pytest.approx([0.0, 0.01, 0.02])
    assert len(schema.grid_points(spec)) == 3
    study = schema.expand(spec)
    assert len(study.cases) == 3 * 2 * 2
    assert study.cases == schema.parse_study(raw, "<t>").cases  # deterministic ids


@pytest.mark.slow
def test_a_huge_grid_is_counted_and_refused_before_it_is_expanded(tmp_path):
    import subprocess
    import sys
    import time

    raw = _with(cases={"modes": ["sbw", "sbtv"], "speeds_kph": [30, 50, 70, 90, 110]},
                grid={"parameters": {
                    "front.spacer_width": {"start": 0.0, "stop": 0.05, "num": 100},
                    "front.wheel_x_offset": {"start": -0.02, "stop": 0.02, "num": 1000}}})
    t0 = time.perf_counter()
    spec = schema.parse_spec(raw, "<t>")
    assert schema.count_cases(spec) == 1_000_000
    with pytest.raises(ConfigError, match="at most 100000 cases"):
        schema.expand(spec)
    assert time.perf_counter() - t0 < 1.0
    import tomli_w

    p = tmp_path / "huge.toml"
    p.write_text(tomli_w.dumps(raw))
    for extra in ([], ["--yes"]):
        out = subprocess.run([sys.executable, "-m", "sbtv.cli", "run", str(p), *extra],
                             capture_output=True, text=True, timeout=60)
        assert out.returncode == 2 and not (tmp_path / "results").exists()
        assert "--yes" in out.stdout or "at most 100000" in out.stderr


def test_envelope_requirements_in_a_study_file_are_checked():
    """[envelope] require and self_centring_margin: known values pass into the cases, bad
    ones name the file, the key and what was expected."""
    spec = schema.parse_spec(_with(envelope={"require": "self_centring",
                                             "self_centring_margin": 8e4}), "<t>")
    case = schema.expand(spec).cases[0]
    assert case.inputs["envelope"] == {"require": "self_centring",
                                       "self_centring_margin": 8e4}
    for raw, key, frag in (({"require": "unsinkable"}, "envelope.require", "stable"),
                           ({"self_centring_margin": -1.0}, "envelope.self_centring_margin",
                            ">= 0"),
                           ({"stability": "yes"}, "envelope.stability", "true or false")):
        with pytest.raises(ConfigError) as exc:
            schema.parse_spec(_with(envelope=raw), "<t>")
        assert exc.value.key == key and frag in str(exc.value), str(exc.value)


def test_a_mu_step_that_leaves_the_mu_range_is_refused_before_any_work(tmp_path):
    """mu 1 +- 5 (mu = -4 and 6) passed --dry-run and failed at compute."""
    p = tmp_path / "s.toml"
    p.write_text("""
[study]
name = "m"
[cases]
modes = ["sbw"]
[[sensitivity]]
parameters = ["mu"]
absolute_step = 5.0
""")
    from sbtv.study import load_study

    with pytest.raises(ConfigError, match=r"sensitivity\[0\]\.absolute_step.*keeps mu in"):
        load_study(p)

