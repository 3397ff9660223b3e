"""The SQP's lean path: the common, converging case of ``sqp-daqp`` in C (``lean.c``).

An envelope or diagram point warm-started from its neighbour converges in a few full SQP
steps; most of the Python SQP's time there is per-call overhead (issue #28: ~450 Python
calls an iteration). ``lean.c`` runs those iterations with no Python in the loop: the
compiled CasADi Functions of the NLP called by their C entry points (the libraries
:mod:`sbtv.solvers.jit` keeps for :meth:`sbtv.solvers.base.NLP.compiled_parts`), LAPACK's
``dsyev`` (scipy's, by the pointer :mod:`scipy.linalg.cython_lapack` exports) for the
convexification, DAQP from CasADi's wheel (``casadi/libdaqp.so`` and its headers) for the
QP (its residuals recomputed and held to the SQP's acceptance; the elastic QP when it is
inconsistent), an Armijo line search on the exact l1 merit against the nonmonotone reference
with the least-squares second-order correction (as :mod:`.linesearch`), the Levenberg
damping and its retries (:mod:`.damping`) and the KKT test: the Python SQP's iteration.
Everything unusual returns a code (:data:`REASONS`) and the full Python SQP solves the
point again from the original start, so robustness is unchanged; :data:`STATS` counts
both. The result is verified like any other (:func:`sbtv.solvers.verify`): ``success``
still means recomputed KKT residuals.

The module is compiled by ``pip install`` (``setup.py``: the machine's C compiler, DAQP's
headers from the CasADi of the build environment) and used when its stamp
(:func:`.leankey.lean_key`, a hash of ``lean.c`` and of DAQP's headers) matches the CasADi it
runs with; otherwise (another CasADi, ``lean.c`` edited in an editable install, an install
without a compiler) it is compiled on first use into the compile cache (``$SBTV_CACHE``)
under that key, like the model's Functions. A machine without a compiler (or
``SBTV_JIT=0``, or an NLP with apart row groups, or no compiled Functions) runs the Python
SQP, logging why once (:data:`UNAVAILABLE`). :data:`ORIGIN` says which module is in use.
"""

from __future__ import annotations

import ctypes
import importlib.machinery
import logging
import os
import subprocess
import threading
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from sbtv.solvers.sqp.leankey import KEY_MACRO, SOURCE, lean_key

LOG = logging.getLogger(__name__)

REASONS = {0: "converged", 1: "QP not solved", 2: "line search failed",
           3: "iteration limit", 4: "non-finite value", 5: "out of memory",
           6: "eigen-decomposition failed", 7: "elastic step without progress"}
"""The C path's return codes; every code but 0 hands the point to the Python SQP."""
STATS: dict[str, int] = {"lean": 0, "fallback": 0}
"""Solves the lean path finished (``lean``) and handed to the Python SQP (``fallback``), in
this process (:func:`reset_stats`)."""
HANDED: dict[str, int] = {}
"""The hand-overs by reason (:data:`REASONS`), in this process."""
UNAVAILABLE: dict[str, str] = {}
"""Why the lean path is not used: ``"module"`` (it could not be built or loaded) or an NLP
name -> the reason; logged once each."""
LEAN_MAX_ITER = 30
"""Iterations the lean path takes before handing over (warm-started points converge in
3-8; a point that needs more is an unusual one)."""
ALPHA_MIN = 1e-3
"""Smallest line-search step the lean path accepts; below it the iteration is retried with
more damping (STALL_RETRIES times, as the Python SQP), then handed over (the Python SQP's
elastic mode and penalty raises are needed)."""

ORIGIN: dict[str, str] = {}
"""``"module"`` -> where the loaded module came from: ``"installed"`` (built by ``pip
install``) or ``"cache"`` (built on first use), with its path."""

_LOCK = threading.Lock()
_MODULE: list[Any] = []


def reset_stats() -> None:
    """Zero :data:`STATS` and :data:`HANDED`."""
    for k in STATS:
        STATS[k] = 0
    HANDED.clear()


Evaluation = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
"""(g, grad f, dense jac g, Hessian of the Lagrangian) at a point."""


class _Fun(ctypes.Structure):
    _fields_ = [("fn", ctypes.c_void_p), ("sz_arg", ctypes.c_longlong),
                ("sz_res", ctypes.c_longlong), ("sz_iw", ctypes.c_longlong),
                ("sz_w", ctypes.c_longlong), ("n_out", ctypes.c_int),
                ("sp", ctypes.c_void_p * 2)]


class _Problem(ctypes.Structure):
    _fields_ = [("nx", ctypes.c_int), ("ng", ctypes.c_int), ("np", ctypes.c_int),
                ("grad_f", _Fun), ("jac_g", _Fun), ("hess_l", _Fun), ("fg", _Fun),
                ("dsyev", ctypes.c_void_p)]


class _Settings(ctypes.Structure):
    _fields_ = [("max_iter", ctypes.c_int)] + [(n, ctypes.c_double) for n in (
        "tol_primal", "tol_stationarity", "tol_complementarity", "eig_floor_abs",
        "eig_floor_rel", "armijo", "alpha_min", "penalty_factor", "step_cap",
        "step_cap_growth", "qp_tol")] + [("nonmonotone", ctypes.c_int), ("soc", ctypes.c_int),
                                         ("active_tol", ctypes.c_double),
                                         ("soc_damping", ctypes.c_double),
                                         ("damp_after_backtrack", ctypes.c_int),
                                         ("stall_retries", ctypes.c_int)] + [
        (n, ctypes.c_double) for n in ("tau_min", "tau_up", "tau_down", "tau_stall")] + [
        ("elastic", ctypes.c_int), ("infeasible_streak", ctypes.c_int)] + [
        (n, ctypes.c_double) for n in (
            "elastic_penalty", "elastic_curvature", "infeasible_reduction", "qp_accept",
            "qp_loose", "qp_forcing")]


class _Result(ctypes.Structure):
    _fields_ = [(n, ctypes.c_int) for n in ("status", "iterations", "qp_iterations",
                                            "evaluations", "soc_steps", "elastic_steps")] + [
        (n, ctypes.c_double) for n in ("f", "primal", "stationarity", "complementarity")]


def _casadi_dir() -> Path:
    import casadi

    return Path(casadi.__file__).parent


def _library(key: str) -> Path:
    """Where the module built on first use is cached, by its key."""
    from sbtv.solvers.jit import cache_dir

    return cache_dir() / f"sbtv_lean_sqp_{key}.so"


def _installed() -> Path | None:
    """The module ``pip install`` built (``setup.py``), if there is one."""
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = SOURCE.with_name(f"_lean{suffix}")
        if path.exists():
            return path
    return None


def _load(path: Path, key: str) -> Any | None:
    """The module at ``path`` with ``libdaqp`` resolved from the CasADi in use, or None when
    it was built for another source or DAQP (its stamp is not ``key``)."""
    ctypes.CDLL(str(_casadi_dir() / "libdaqp.so"), mode=ctypes.RTLD_GLOBAL)
    mod = ctypes.CDLL(str(path))
    mod.sbtv_lean_key.restype = ctypes.c_char_p
    stamp = mod.sbtv_lean_key().decode()
    if stamp != key:
        LOG.debug("lean module %s was built for %r, not %r: not used", path, stamp, key)
        return None
    mod.sbtv_lean_sqp.restype = ctypes.c_int
    return mod


def _build(lib: Path, key: str) -> None:
    from sbtv.solvers.jit import c_compiler

    cc = c_compiler()
    if cc is None:
        raise RuntimeError("no C compiler on PATH")
    cas = _casadi_dir()
    lib.parent.mkdir(parents=True, exist_ok=True)
    tmp = lib.parent / f".{lib.name}.{os.getpid()}.tmp"
    cmd = [cc, "-O2", "-fPIC", "-shared", str(SOURCE), "-o", str(tmp),
           f"-I{cas / 'include'}", f'-D{KEY_MACRO}="{key}"', f"-L{cas}", "-ldaqp",
           f"-Wl,-rpath,{cas}", "-lm"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"{cc} failed: {out.stderr[-400:]}")
    os.replace(tmp, lib)


def _dsyev_pointer() -> int:
    from scipy.linalg import cython_lapack

    cap = cython_lapack.__pyx_capi__["dsyev"]
    api = ctypes.pythonapi
    api.PyCapsule_GetName.restype = ctypes.c_char_p
    api.PyCapsule_GetName.argtypes = [ctypes.py_object]
    api.PyCapsule_GetPointer.restype = ctypes.c_void_p
    api.PyCapsule_GetPointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
    return int(api.PyCapsule_GetPointer(cap, api.PyCapsule_GetName(cap)))


def module() -> Any | None:
    """The loaded C module (the installed one when its stamp matches, else built on first
    use), or None when it cannot be (the reason in :data:`UNAVAILABLE`, logged once)."""
    with _LOCK:
        if _MODULE:
            return _MODULE[0]
        if "module" in UNAVAILABLE:
            return None
        try:
            from sbtv.solvers.jit import _compile_lock, enabled

            if not enabled():
                raise RuntimeError("SBTV_JIT=0")
            key = lean_key(_casadi_dir())
            origin, path = "installed", _installed()
            mod = _load(path, key) if path is not None else None
            if mod is None:
                origin, path = "cache", _library(key)
                if not path.exists():
                    with _compile_lock(True):
                        if not path.exists():
                            _build(path, key)
                mod = _load(path, key)
                if mod is None:
                    raise RuntimeError(f"{path} is not the module of key {key}")
            ORIGIN["module"] = f"{origin} {path}"
            _MODULE.append((mod, _dsyev_pointer()))
            return _MODULE[0]
        except (OSError, RuntimeError, KeyError, AttributeError,
                subprocess.SubprocessError) as exc:
            UNAVAILABLE["module"] = f"{type(exc).__name__}: {exc}"
            LOG.warning("the SQP's compiled lean path is not available (%s); the Python SQP "
                        "solves every point", UNAVAILABLE["module"])
            return None


class LeanProblem:
    """One NLP's compiled Functions as the C path calls them (their C entry points and
    output sparsities), kept alive with the libraries they live in."""

    def __init__(self, nlp: Any) -> None:
        from sbtv.solvers.jit import ensure_library, library

        sx = nlp._oracles.get("_sx_parts")
        if sx is None or set(sx) != {"grad_f", "fg", "jac_g", "hess_l"}:
            raise RuntimeError("no compiled Functions of the plain oracle (apart row groups "
                               "or an uncompiled NLP)")
        for key in ("jac_g", "hess_l"):  # the large ones: compiled with the NLP, or no lean
            if not library(sx[key], nlp.rarely_used).exists():
                raise RuntimeError(f"{sx[key].name()} is not compiled (a small NLP: the "
                                   "Python SQP is as fast)")
        self._keep: list[Any] = []
        funs = {}
        for key, fn in sx.items():
            path = ensure_library(fn, nlp.rarely_used)
            if path is None:
                raise RuntimeError(f"{fn.name()} could not be compiled")
            lib = ctypes.CDLL(str(path))
            self._keep.append(lib)
            name = fn.name()
            work = getattr(lib, f"{name}_work")
            work.restype = ctypes.c_int
            sizes = [ctypes.c_longlong() for _ in range(4)]
            work(*[ctypes.byref(s) for s in sizes])
            sps = []
            for k in range(fn.n_out()):
                arr = np.asarray(fn.sparsity_out(k).compress(), dtype=np.int64)
                self._keep.append(arr)
                sps.append(arr.ctypes.data)
            funs[key] = _Fun(ctypes.cast(getattr(lib, name), ctypes.c_void_p).value,
                             *[s.value for s in sizes], fn.n_out(),
                             (ctypes.c_void_p * 2)(*sps))  # a second output's slot: NULL
        mod = module()
        if mod is None:
            raise RuntimeError(UNAVAILABLE.get("module", "no module"))
        self.mod, dsyev = mod
        self.struct = _Problem(nlp.nx, nlp.ng, nlp.n_p, funs["grad_f"],
                               funs["jac_g"], funs["hess_l"], funs["fg"], dsyev)

    def solve(self, x0: np.ndarray, p: np.ndarray, b: dict[str, np.ndarray],
              lam_g: np.ndarray, lam_x: np.ndarray, settings: Any
              ) -> tuple[int, np.ndarray, np.ndarray, np.ndarray, _Result, Evaluation | None]:
        """Run the C loop from ``x0`` (within the bounds: :meth:`SQP.initial_point`) and the
        multipliers (neither changed); returns (code, x, lam_g, lam_x, result, evaluation):
        the evaluation (g, grad f, dense jac g, Hessian of the Lagrangian) is the C loop's
        at the converged point, None after a hand-over. Returned, not kept here: one
        LeanProblem serves its NLP in every thread."""
        from sbtv.solvers.qp.data import QP_ACCEPT, QP_TOL
        from sbtv.solvers.sqp.direction import STEP_CAP_GROWTH
        from sbtv.solvers.sqp.settings import (
            ACTIVE_TOL,
            ARMIJO,
            EIG_FLOOR_ABS,
            ELASTIC_PENALTY,
            ELASTIC_SLACK_CURVATURE,
            INFEASIBLE_REDUCTION,
            INFEASIBLE_STREAK,
            PENALTY_FACTOR,
            QP_LOOSE,
            SOC_DAMPING,
            STALL_RETRIES,
            STEP_CAP,
            TAU_DOWN,
            TAU_MIN,
            TAU_STALL,
            TAU_UP,
        )

        soc = int(settings.soc and settings.soc_method == "least_squares")
        s = _Settings(min(LEAN_MAX_ITER, settings.max_iter), settings.tol_primal,
                      settings.tol_stationarity, settings.tol_complementarity, EIG_FLOOR_ABS,
                      settings.eig_floor_rel, ARMIJO, ALPHA_MIN, PENALTY_FACTOR, STEP_CAP,
                      STEP_CAP_GROWTH, QP_TOL, max(1, int(settings.nonmonotone)), soc,
                      ACTIVE_TOL, SOC_DAMPING, int(settings.damp_after_backtrack),
                      STALL_RETRIES, TAU_MIN, TAU_UP, TAU_DOWN, TAU_STALL, 1,
                      INFEASIBLE_STREAK, ELASTIC_PENALTY, ELASTIC_SLACK_CURVATURE,
                      INFEASIBLE_REDUCTION, QP_ACCEPT, QP_LOOSE, float(settings.qp_forcing))
        x = np.array(x0, dtype=float)  # copies: the C loop writes its iterate into them
        lg = np.ascontiguousarray(lam_g, dtype=float).copy()
        lx = np.ascontiguousarray(lam_x, dtype=float).copy()
        arrs = [np.ascontiguousarray(a, dtype=float) for a in
                (p, b["lbx"], b["ubx"], b["lbg"], b["ubg"])]
        r = _Result()
        nx, ng = self.struct.nx, self.struct.ng
        g, gf = np.empty(ng), np.empty(nx)
        jac, hess = np.empty((nx, ng)), np.empty((nx, nx))  # column-major: C's transposes
        ptr = ctypes.c_void_p
        code = self.mod.sbtv_lean_sqp(ctypes.byref(self.struct), ctypes.byref(s),
                                      *[ptr(a.ctypes.data) for a in arrs],
                                      ptr(x.ctypes.data), ptr(lg.ctypes.data),
                                      ptr(lx.ctypes.data), ctypes.byref(r),
                                      *[ptr(a.ctypes.data) for a in (g, gf, jac, hess)])
        ev = (g, gf, np.ascontiguousarray(jac.T), hess) if code == 0 else None
        return int(code), x, lg, lx, r, ev


_PROBLEMS: weakref.WeakKeyDictionary[Any, LeanProblem | None] = weakref.WeakKeyDictionary()


def lean_problem(nlp: Any) -> LeanProblem | None:
    """The C path's view of ``nlp`` (built once per NLP), or None when it has none (the
    reason in :data:`UNAVAILABLE` under the NLP's name, logged once)."""
    if nlp in _PROBLEMS:
        return _PROBLEMS[nlp]
    try:
        lp: LeanProblem | None = LeanProblem(nlp)
    except (RuntimeError, OSError, AttributeError) as exc:
        lp = None
        if nlp.name not in UNAVAILABLE:
            UNAVAILABLE[nlp.name] = str(exc)
            LOG.debug("no lean SQP path for %s: %s", nlp.name, exc)
    _PROBLEMS[nlp] = lp
    return lp
