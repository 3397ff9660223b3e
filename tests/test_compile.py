"""What a structure compiles and how: rows compiled apart compose to exactly the monolithic
derivatives, the SQP's evaluation is composed from the oracle, compilations are announced
with an estimate and their progress, and ``--no-compile`` runs interpreted."""

from __future__ import annotations

import logging

import casadi as ca
import numpy as np
import pytest

from sbtv.problem.declare import Model
from sbtv.solvers import jit
from sbtv.solvers.sqp.solver import _sqp_functions


def _apart_model(apart: bool) -> Model:
    """A small NLP whose second block is a derivative of the first (as the self-centring
    row is of the QSS residual), compiled apart or not."""
    m = Model("apart" if apart else "whole")
    x = m.variable("x", 3, lb=-5, ub=5, scale=[1.0, 2.0, 0.5])
    a = m.parameter("a", 1, 1.5)
    r = ca.vertcat(ca.sin(x[0]) * x[1] + a * x[2] ** 2, ca.exp(0.3 * x[1]) - x[0] * x[2])
    m.equal("residual", r, 0.0, scale=[2.0, 3.0])
    with m.block("stiffness", compile_apart=apart):
        m.at_most("stiffness", ca.sin(x[0]) * ca.cos(x[2]) * x[1] ** 2 + a, 0.0, scale=4.0)
    m.at_least("floor", x[0] + x[1] * x[2], -1.0)
    m.minimize((x[0] - 1) ** 2 + a * x[1] ** 4 + x[0] * x[2])
    return m


def _evaluate(oracle: dict[str, ca.Function], xv, pv, lf, lg) -> list[np.ndarray]:
    f, gf = oracle["grad_f"](xv, pv)
    g, jg = oracle["jac_g"](xv, pv)
    h = oracle["hess_lag"](xv, pv, lf, lg)
    return [np.array(ca.densify(v)) for v in (f, gf, g, jg, h)]


def test_rows_compiled_apart_compose_to_the_monolithic_derivatives(monkeypatch, tmp_path):
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path))
    whole = _apart_model(False).compile().nlp
    apart = _apart_model(True).compile().nlp
    assert whole.apart == () and [list(r) for r in apart.apart] == [[2]]
    # each group is its own Function: the stiffness row's Hessian is not in the main one
    parts = apart._oracle_parts()
    assert {"grad_f", "fg", "jac_g0", "hess_l0", "jac_g1", "hess_l1"} == set(parts)
    assert parts["jac_g0"].size1_out(0) == 3 and parts["jac_g1"].size1_out(0) == 1
    rng = np.random.default_rng(3)
    for _ in range(5):
        xv, pv = rng.uniform(-2, 2, 3), rng.uniform(0.5, 2, 1)
        lf, lg = rng.uniform(0.5, 2), rng.normal(size=4)
        ref = _evaluate(whole.oracle(True), xv, pv, lf, lg)
        got = _evaluate(apart.oracle(True), xv, pv, lf, lg)
        for r, o in zip(ref, got, strict=True):
            np.testing.assert_allclose(o, r, rtol=1e-13, atol=1e-13)
        # sqpmethod's oracle (the full Hessian) from the same parts
        hs = np.array(apart.oracle(True, "sqpmethod")["hess_lag"](xv, pv, lf, lg))
        lam = ca.SX.sym("lam", 4)
        hfun = ca.Function("h", [whole.x, whole.p, lam],
                           [ca.hessian(lf * whole.f + ca.dot(lam, whole.g), whole.x)[0]])
        full = np.array(hfun(xv, pv, lg))
        np.testing.assert_allclose(hs, full, rtol=1e-13, atol=1e-13)


def test_the_sqp_evaluation_composed_from_the_oracle_equals_its_own(monkeypatch, tmp_path):
    """With ``jit`` the SQP's (f, g, grad f, jac g, hess L) calls the compiled oracle
    (mirrored upper triangle, lam_f = 1) instead of compiling a second Hessian."""
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path))
    nlp = _apart_model(True).compile().nlp
    composed, _ = _sqp_functions(nlp, True)
    direct, _ = _sqp_functions(nlp, False)
    assert composed.is_a("MXFunction") and direct.is_a("SXFunction")
    rng = np.random.default_rng(4)
    xv, pv, lg = rng.uniform(-2, 2, 3), rng.uniform(0.5, 2, 1), rng.normal(size=4)
    for a, b in zip(composed(xv, pv, lg), direct(xv, pv, lg), strict=True):
        np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-13, atol=1e-13)
    h = np.array(composed(xv, pv, lg)[4])
    np.testing.assert_array_equal(h, h.T)


def test_the_self_centring_row_is_compiled_apart(monkeypatch):
    monkeypatch.setenv("SBTV_JIT", "0")
    from sbtv.model import default_vehicle
    from sbtv.problem.qss import build_qss_problem

    prob = build_qss_problem(default_vehicle(), self_centring=True)
    (rows,) = prob.full.nlp.apart
    assert [prob.full.g_labels[int(r)] for r in rows] == ["self_centring"]
    assert build_qss_problem(default_vehicle()).full.nlp.apart == ()


def test_the_self_centring_structure_shares_the_base_structures_libraries():
    """Its rows other than the self-centring one are the base structure's Functions, byte
    for byte (name, parameters, graph), so they hit the base's compile cache: only the
    self-centring row's own Functions compile for it."""
    from sbtv.model import default_vehicle
    from sbtv.problem.qss import build_qss_problem

    base = build_qss_problem(default_vehicle(), compile_now=False).full.nlp._oracle_parts()
    sc_nlp = build_qss_problem(default_vehicle(), True, compile_now=False).full.nlp
    sc = sc_nlp._oracle_parts()
    assert sc_nlp.base_name == "qss_full"
    for mine, theirs in (("jac_g0", "jac_g"), ("hess_l0", "hess_l")):
        assert jit.library(sc[mine]) == jit.library(base[theirs]), mine
    own = {jit.library(f) for k, f in sc.items() if k in ("jac_g1", "hess_l1")}
    assert not own & {jit.library(f) for f in base.values()}
    assert sc["jac_g0"].size1_in(1) == sc_nlp.p.numel() - 1  # without the margin


def test_a_library_key_is_hashed_once_per_function(monkeypatch, tmp_path):
    """The cache key hashes the serialised Function (40 ms for a QSS derivative Function,
    which the lean SQP's first solve of an NLP paid again, 0.25 s): it is computed once per
    Function object and flag set, the directory read at each call (SBTV_CACHE may change),
    and a Function of other content still gets another key."""
    import hashlib

    x = ca.SX.sym("x", 2)
    fn = ca.Function("keyed", [x], [ca.sin(x[0]) * x[1]])
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path / "a"))
    first = jit.library(fn)
    expected = hashlib.sha256(fn.serialize().encode() + " ".join(jit.CFLAGS).encode()
                              ).hexdigest()[:20]
    assert first == tmp_path / "a" / f"keyed_{expected}.so"
    assert jit._KEYS[fn] == {False: expected}
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path / "b"))
    assert jit.library(fn) == tmp_path / "b" / first.name
    assert jit.library(fn, cold=True).name != first.name
    other = ca.Function("keyed", [x], [ca.cos(x[0]) * x[1]])
    assert jit.library(other).name != first.name


def test_estimate_is_the_longest_or_the_total_over_the_cores():
    r = jit.COMPILE_RATE
    assert jit.estimate_seconds([]) == 0.0
    assert jit.estimate_seconds([int(10 * r), int(r)], cores=2) == pytest.approx(10.0)
    assert jit.estimate_seconds([int(4 * r)] * 4, cores=2) == pytest.approx(8.0)
    assert jit.estimate_seconds([int(4 * r)] * 4, cores=1) == pytest.approx(16.0)


def test_a_compilation_is_announced_with_its_estimate_and_progress(monkeypatch, tmp_path,
                                                                   caplog):
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path))
    monkeypatch.setattr(jit, "MIN_INSTRUCTIONS", 1)
    x = ca.SX.sym("x", 3)
    fns = [ca.Function(f"announce{k}", [x], [ca.sin(x) * (k + 1)]) for k in range(3)]
    with caplog.at_level(logging.INFO, logger="sbtv.solvers.jit"):
        out = jit.compiled_many(fns)
    msgs = [r.getMessage() for r in caplog.records]
    assert any(m.startswith("compiling 3 function(s)") and "about" in m and "core(s)" in m
               for m in msgs), msgs
    assert sum(" of 3) in " in m for m in msgs) == 3, msgs
    assert any(m.startswith("compiling done: 3 of 3") for m in msgs), msgs
    assert all(f.class_name() == "External" for f in out), jit.LAST_FALLBACK
    for f, g in zip(out, fns, strict=True):
        np.testing.assert_allclose(np.array(f([0.1, 0.2, 0.3])), np.array(g([0.1, 0.2, 0.3])))
    caplog.clear()
    with caplog.at_level(logging.INFO, logger="sbtv.solvers.jit"):
        jit.compiled_many(fns)  # cached: nothing compiled, nothing announced
    assert not caplog.records


def test_a_failing_compiler_falls_back_with_a_warning(monkeypatch, tmp_path, caplog):
    monkeypatch.setenv("SBTV_CACHE", str(tmp_path))
    monkeypatch.setattr(jit, "MIN_INSTRUCTIONS", 1)
    monkeypatch.setattr(jit, "CFLAGS", ["-O1", "-fPIC", "-shared", "-fno-such-flag"])
    x = ca.SX.sym("x", 2)
    fn = ca.Function("failing_fn", [x], [ca.cos(x)])
    with caplog.at_level(logging.INFO, logger="sbtv.solvers.jit"):
        out = jit.compiled(fn)
    assert out is fn and "failed" in jit.LAST_FALLBACK["failing_fn"]
    assert any("runs interpreted" in r.getMessage() for r in caplog.records)


def test_no_compile_flag_runs_interpreted(monkeypatch, capsys):
    from sbtv.cli import main

    monkeypatch.setenv("SBTV_JIT", "1")
    assert main(["vehicle", "show", "--no-compile"]) == 0
    import os

    assert os.environ["SBTV_JIT"] == "0"
