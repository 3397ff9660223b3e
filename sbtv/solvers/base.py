"""Generic NLP data model and solve results (no vehicle knowledge here).

An :class:`NLP` is ``min_x f(x, p)  s.t.  lbg <= g(x, p) <= ubg,  lbx <= x <= ubx``
with CasADi SX expressions. Multiplier sign convention (CasADi's, used everywhere in
sbtv): the Lagrangian is ``L = f + lam_g^T g + lam_x^T x``; a multiplier is positive
at an active upper bound and negative at an active lower bound.
"""

from __future__ import annotations

import contextlib
import enum
import functools
import signal
import threading
import time
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

INF = 1e20
"""What CasADi solvers read as an infinite bound."""
KKT_TOL = 1e-6
"""The one tolerance of a verified solution: a result is OPTIMAL only when its back-end
converged *and* each scaled KKT residual of :class:`KKTResiduals`, recomputed by sbtv
from the returned primal and dual values, is at most this (the envelope, the solver
comparison and the report all use it). 1e-6 is IPOPT's default ``dual_inf_tol``-level
accuracy on these scaled NLPs; every back-end's own stopping test is tighter."""


class TerminationCondition(enum.Enum):
    """Why a solver stopped (after Pyomo's ``TerminationCondition``)."""

    CONVERGED = "converged"
    ITERATION_LIMIT = "iteration_limit"
    TIME_LIMIT = "time_limit"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    STALLED = "stalled"
    NUMERICAL_ERROR = "numerical_error"
    ERROR = "error"


class SolutionStatus(enum.Enum):
    """What the returned point is (after Pyomo's ``SolutionStatus``)."""

    NO_SOLUTION = "no_solution"
    INFEASIBLE = "infeasible"
    FEASIBLE = "feasible"
    OPTIMAL = "optimal"


@dataclass(frozen=True)
class KKTResiduals:
    """Scaled first-order optimality residuals at a point.

    ``primal``: largest bound violation of x and g; ``stationarity``:
    ``|grad f + J^T lam_g + lam_x|_inf / max(1, |grad f|_inf)``; ``complementarity``:
    largest ``|lam_i| * distance to the bound it belongs to``.
    """

    primal: float
    stationarity: float
    complementarity: float

    def max(self) -> float:
        """Largest of the three residuals."""
        return max(self.primal, self.stationarity, self.complementarity)


@dataclass
class SolveResult:
    """Outcome of one NLP solve."""

    solver: str
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray
    f: float
    termination: TerminationCondition
    status: SolutionStatus
    iterations: int
    build_time: float
    solve_time: float
    kkt: KKTResiduals
    message: str = ""
    log: list[dict[str, float]] = field(default_factory=list)
    evaluation: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = field(
        default=None, repr=False)
    """(g, grad f, dense jac g, Hessian of the Lagrangian at ``lam_g``) at ``x``, where the
    solver's own last evaluation is exactly that (the SQP's compiled lean path):
    :func:`sbtv.solvers.verify` recomputes the KKT residuals and the second-order check from
    it instead of evaluating the same point again."""
    g: np.ndarray | None = field(default=None, repr=False)
    """The scaled constraint values g(x, p) :func:`sbtv.solvers.verify` computed the
    residuals from (None where ``x`` is not finite): the problem layer reads the point's
    rows from them instead of evaluating g again."""

    @property
    def success(self) -> bool:
        """True when the point is optimal (converged to tolerance)."""
        return self.status is SolutionStatus.OPTIMAL


@dataclass(eq=False)
class NLP:
    """A parametric NLP in CasADi SX form with default bounds.

    Compared (and hashed) by identity: solver modules key their per-NLP caches on it
    (weakly, so a cache entry goes with its NLP).

    Parameters
    ----------
    x, p : casadi.SX
        Decision variables and parameters (column vectors).
    f : casadi.SX
        Scalar objective (minimised).
    g : casadi.SX
        Constraint expressions.
    lbx, ubx, lbg, ubg : numpy.ndarray
        Default bounds (``±INF`` for none); a solve may override them.
    name : str
        Used in logs and caches.
    """

    x: ca.SX
    p: ca.SX
    f: ca.SX
    g: ca.SX
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    name: str = "nlp"
    rarely_used: bool = False
    """Evaluated a few times per envelope (the straight-line problem): its Functions compile
    at the cheaper :data:`sbtv.solvers.jit.COLD_CFLAGS`."""
    base_name: str = ""
    """The name of the NLP this one is with its :attr:`apart` rows left out, if it exists
    in its own right (the self-centring structure's ``qss_full`` for ``qss_full_sc``): the
    other rows' derivative Functions then carry that NLP's name and parameters, and so share
    its compiled libraries (its graph is the same, built by the same code)."""
    apart: tuple[np.ndarray, ...] = ()
    """Row groups (indices into g) whose derivative Functions are built and compiled apart
    from the other rows' (:meth:`oracle`; declared with
    ``Model.block(..., compile_apart=True)``)."""
    _derivatives: ca.Function | None = field(default=None, repr=False)
    """Built by :meth:`derivatives` on first use."""
    _oracles: dict[str, dict[str, ca.Function]] = field(default_factory=dict, repr=False)
    """Compiled nlpsol oracles by plugin name, built by :meth:`oracle`."""
    _jacobian_pattern: np.ndarray | None = field(default=None, repr=False)

    @functools.cached_property
    def nx(self) -> int:
        """Number of variables (counted once: CasADi's numel costs ~2 us a call, and a
        solve asks a dozen times)."""
        return int(self.x.numel())

    @functools.cached_property
    def ng(self) -> int:
        """Number of constraints."""
        return int(self.g.numel())

    @functools.cached_property
    def n_p(self) -> int:
        """Number of parameters."""
        return int(self.p.numel())

    def derivatives(self) -> ca.Function:
        """``(x, p) -> (f, g, grad_f, jac_g)``, built once."""
        if self._derivatives is None:
            self._derivatives = ca.Function(
                f"{self.name}_deriv", [self.x, self.p],
                [self.f, self.g, ca.gradient(self.f, self.x), ca.jacobian(self.g, self.x)])
        return self._derivatives

    def jacobian_pattern(self) -> np.ndarray:
        """Structural nonzeros of jac g (ng x nx booleans), computed once."""
        if self._jacobian_pattern is None:
            sp = ca.jacobian(self.g, self.x).sparsity()
            self._jacobian_pattern = np.array(ca.DM(sp, 1)).astype(bool)
        return self._jacobian_pattern

    def oracle(self, jit: bool, plugin: str = "ipopt") -> dict[str, ca.Function]:
        """The derivative Functions CasADi's ``nlpsol`` would generate for ``plugin``
        (IPOPT: options ``grad_f``, ``jac_g`` and ``hess_lag`` as the upper triangle;
        sqpmethod: ``jac_fg`` and the full ``hess_lag``), compiled when ``jit`` (see
        :mod:`sbtv.solvers.jit`), so IPOPT and sqpmethod evaluate as fast as our SQP
        does; ``{}`` lets nlpsol build interpreted ones."""
        if not jit:
            return {}
        key = plugin
        if key not in self._oracles:
            self._oracles[key] = self._composed_oracle(self.compiled_parts(), plugin)
        return self._oracles[key]

    def evaluation_cache(self, jit: bool) -> dict[str, Any]:
        """nlpsol's ``cache`` option with ``nlp_f``, ``nlp_g`` (IPOPT) and ``nlp_fg``
        (sqpmethod) calling the compiled ``fg`` part (when ``jit``; ``{}`` otherwise), so the
        objective and constraint callbacks at the trial points are compiled too: nlpsol
        built them from the SX expressions and ran them interpreted, 9.6 calls a point at
        181 us (issue #28). The values are the same expressions', the iterates identical
        (tests/test_solvers_qss.py)."""
        if not jit:
            return {}
        fg = self.compiled_parts()["fg"]
        x, p = ca.MX.sym("x", self.nx), ca.MX.sym("p", self.p.numel())
        f, g = fg(x, p)
        return {"cache": {
            "nlp_f": ca.Function("nlp_f", [x, p], [f], ["x", "p"], ["f"]),
            "nlp_g": ca.Function("nlp_g", [x, p], [g], ["x", "p"], ["g"]),
            "nlp_fg": ca.Function("nlp_fg", [x, p], [f, g], ["x", "p"], ["f", "g"])}}

    def compiled_parts(self) -> dict[str, ca.Function]:
        """:meth:`_oracle_parts`, compiled (:func:`compile_parts`), built once and shared
        by every plugin's oracle and the SQP."""
        if "_parts" not in self._oracles:
            compile_parts([self])
        return self._oracles["_parts"]

    def _row_groups(self) -> list[np.ndarray]:
        """Rows of g by derivative group: the rows outside :attr:`apart` first (possibly
        none), then each apart group."""
        inside = np.zeros(self.ng, dtype=bool)
        for rows in self.apart:
            inside[rows] = True
        return [np.flatnonzero(~inside), *self.apart]

    def _oracle_parts(self) -> dict[str, ca.Function]:
        """The SX Functions compiled for :meth:`oracle`: ``grad_f`` ``(x, p) -> (f, grad
        f)``, ``fg`` ``(x, p) -> (f, g)`` dense (the SQP's line-search trial points), and per
        row group k (:meth:`_row_groups`) ``jac_g{k}`` ``(x, p) -> (g_k, jac
        g_k)`` and the upper triangle ``hess_l{k}`` ``(x, p, lam_f, lam_k) -> triu hess
        (lam_f f [k = 0 only] + lam_k . g_k)``. Without apart groups the names and the
        Functions are the monolithic ones (``_jac_g``, ``_hess_l``), which keeps their
        cache keys."""
        x, p, f, g = self.x, self.p, self.f, self.g
        lam_f = ca.SX.sym("lam_f")
        parts = {"grad_f": ca.Function(f"{self.name}_grad_f", [x, p], [f, ca.gradient(f, x)]),
                 "fg": ca.Function(f"{self.name}_sqp_fg", [x, p],
                                   [ca.densify(f), ca.densify(g)])}
        groups = self._row_groups()
        for k, rows in enumerate(groups):
            tag = "" if len(groups) == 1 else str(k)
            gk = g[[int(r) for r in rows]] if len(groups) > 1 else g
            name, pk = f"{self.name}_jac_g{tag}", p
            if k == 0 and len(groups) > 1 and self.base_name:
                # the base NLP's own Functions (same name, parameters, graph): its cached
                # libraries serve this NLP too
                name, pk = f"{self.base_name}_jac_g", p[:self._main_parameters(gk)]
            lam = ca.SX.sym("lam_g", gk.numel())
            lag = lam_f * f + ca.dot(lam, gk) if k == 0 else ca.dot(lam, gk)
            hess = ca.hessian(lag, x)[0]
            parts[f"jac_g{tag}"] = ca.Function(name, [x, pk], [gk, ca.jacobian(gk, x)])
            parts[f"hess_l{tag}"] = ca.Function(name.replace("_jac_g", "_hess_l"),
                                                [x, pk, lam_f, lam], [ca.triu(hess)])
        return parts

    def _main_parameters(self, g_main: ca.SX) -> int:
        """How many leading parameters the objective and the rows outside the apart groups
        use (the trailing ones belong to the apart rows alone, e.g. a margin)."""
        both = ca.vertcat(self.f, g_main)
        n = int(self.p.numel())
        while n > 0 and not ca.depends_on(both, self.p[n - 1]):
            n -= 1
        return n

    def _composed_oracle(self, parts: dict[str, ca.Function], plugin: str
                         ) -> dict[str, ca.Function]:
        """The nlpsol oracle of ``plugin`` from :meth:`_oracle_parts`' (compiled) Functions:
        the parts themselves without apart groups, else MX Functions that call them, put
        the rows back in g's order and sum the Hessians."""
        groups = self._row_groups()
        if len(groups) == 1:
            grad_f, jac_g, hess_l = parts["grad_f"], parts["jac_g"], parts["hess_l"]
        else:
            x, p = ca.MX.sym("x", self.nx), ca.MX.sym("p", self.p.numel())
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
            order = np.concatenate(groups)
            back = [int(i) for i in np.argsort(order)]  # row r of g is row back[r] of the stack
            gs, js, hs = [], [], []
            for k, rows in enumerate(groups):
                n_p = parts[f"jac_g{k}"].size1_in(1)  # the base's parameters (a prefix)
                gk, jk = parts[f"jac_g{k}"](x, p[:n_p])
                gs.append(gk)
                js.append(jk)
                hs.append(parts[f"hess_l{k}"](x, p[:n_p], lam_f,
                                              lam_g[[int(r) for r in rows]]))
            grad_f = parts["grad_f"]
            jac_g = ca.Function(f"{self.name}_jac_g", [x, p],
                                [ca.vertcat(*gs)[back], ca.vertcat(*js)[back, :]])
            hess_l = ca.Function(f"{self.name}_hess_l", [x, p, lam_f, lam_g],
                                 [sum(hs[1:], hs[0])])
        if plugin == "ipopt":
            return {"grad_f": grad_f, "jac_g": jac_g, "hess_lag": hess_l}
        x, p = ca.MX.sym("x", self.nx), ca.MX.sym("p", self.p.numel())
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.ng)
        f, gf = grad_f(x, p)
        g, jg = jac_g(x, p)
        hu = hess_l(x, p, lam_f, lam_g)
        return {"jac_fg": ca.Function(f"{self.name}_jac_fg", [x, p], [f, gf, g, jg]),
                "hess_lag": ca.Function(f"{self.name}_hess_full", [x, p, lam_f, lam_g],
                                        [hu + hu.T - ca.diag(ca.diag(hu))])}

    def _kkt_evaluation(self) -> Any:
        """(x, p) -> dense (f, g, grad f, jac g) through the compiled IPOPT oracle, evaluated
        in place (:class:`sbtv.buffered.Buffered`), per thread; None without
        compiled Functions (``SBTV_JIT=0``)."""
        if not jit_enabled():
            return None
        from sbtv.buffered import in_place

        def build() -> ca.Function:
            oracle = self.oracle(True, "ipopt")
            xm, pm = ca.MX.sym("x", self.nx), ca.MX.sym("p", self.p.numel())
            f, gf = oracle["grad_f"](xm, pm)
            g, jg = oracle["jac_g"](xm, pm)
            return ca.Function(f"{self.name}_kkt_eval", [xm, pm],
                               [ca.densify(f), ca.densify(g), ca.densify(gf), ca.densify(jg)])

        buffered = in_place(self, "kkt", build)

        def evaluate(x: np.ndarray, p: np.ndarray) -> list[np.ndarray]:
            f, g, gf, jg = buffered(x, p)
            return [f, g.ravel(), gf.ravel(), jg]

        return evaluate

    def values(self, x: np.ndarray, p: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(g, grad f, dense jac g) at ``x``: from the compiled IPOPT oracle when compiling
        is on, else from :meth:`derivatives` interpreted."""
        evaluate = self._kkt_evaluation()
        if evaluate is not None:
            _, g, gf, jg = evaluate(np.asarray(x, float), np.asarray(p, float))
        else:
            _, g, gf, jg = (np.asarray(v, dtype=float) for v in self.derivatives()(x, p))
        return g.ravel(), gf.ravel(), np.asarray(jg, float)

    def hessian(self, x: np.ndarray, p: np.ndarray, lam_g: np.ndarray) -> np.ndarray:
        """The dense symmetric Hessian of the Lagrangian ``f + lam_g . g`` at ``x`` (nx, nx),
        evaluated in place: the compiled IPOPT oracle's upper triangle, mirrored, when
        compiling is on, else an interpreted Function built once."""
        from sbtv.buffered import in_place

        jit = jit_enabled()

        def build() -> ca.Function:
            if jit:
                xm, pm = ca.MX.sym("x", self.nx), ca.MX.sym("p", self.p.numel())
                lm = ca.MX.sym("lam_g", self.ng)
                hu = self.oracle(True, "ipopt")["hess_lag"](xm, pm, 1.0, lm)
                return ca.Function(f"{self.name}_hess_check", [xm, pm, lm], [ca.densify(hu)])
            lam = ca.SX.sym("lam_g", self.ng)
            hs = ca.triu(ca.hessian(self.f + ca.dot(lam, self.g), self.x)[0])
            return ca.Function(f"{self.name}_hess_check", [self.x, self.p, lam],
                               [ca.densify(hs)])

        (hu,) = in_place(self, f"hessian:jit={jit}", build)(
            np.asarray(x, float), np.asarray(p, float), np.asarray(lam_g, float))
        return hu + hu.T - np.diag(np.diag(hu))

    def kkt(self, x: np.ndarray, p: np.ndarray, lam_g: np.ndarray, lam_x: np.ndarray,
            lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray, ubg: np.ndarray
            ) -> KKTResiduals:
        """Scaled KKT residuals of a primal-dual point (CasADi sign convention), from the
        compiled IPOPT oracle's f, grad f, g and jac g when compiling is on (0.45 ms per
        call interpreted, which every verified solve paid)."""
        return kkt_residuals(self.values(x, p), x, lam_g, lam_x, lbx, ubx, lbg, ubg)


def kkt_residuals(values: tuple[np.ndarray, np.ndarray, np.ndarray], x: np.ndarray,
                  lam_g: np.ndarray, lam_x: np.ndarray, lbx: np.ndarray, ubx: np.ndarray,
                  lbg: np.ndarray, ubg: np.ndarray) -> KKTResiduals:
    """:meth:`NLP.kkt` from its :meth:`NLP.values` (g, grad f, jac g) at ``x``, for a caller
    that needs those values too (the verification's second-order check)."""
    g, gf, jg = values
    return KKTEvaluator(lbx, ubx, lbg, ubg)(np.asarray(x, float), g, gf, jg,
                                            np.asarray(lam_g, float), np.asarray(lam_x, float))


@contextlib.contextmanager
def interrupts_pass_through() -> Iterator[None]:
    """Run a CasADi solver call so that Ctrl-C (or the CLI's SIGTERM, which raises the
    same KeyboardInterrupt) stops the program instead of failing one point.

    CasADi's IPOPT interface runs Python's signal handler from inside the solve, catches
    the KeyboardInterrupt it raises, logs a warning and returns the status
    ``NonIpopt_Exception_Thrown``: the interrupt became a failed point, the run went on and
    ended with rc 0 (a study interrupted while IPOPT ran, about half the time). Here the
    handlers note that a signal came, and the interrupt is raised again once the solver has
    returned. Only in the main thread (where Python runs signal handlers) and only for
    signals whose handler is a Python callable."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    previous: dict[signal.Signals, Any] = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(sig)
        if not callable(handler):
            continue

        def noting(signum: int, frame: Any, handler: Any = handler) -> None:
            came.append(signum)
            handler(signum, frame)

        previous[sig] = handler
        signal.signal(sig, noting)
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if came:
        raise KeyboardInterrupt(f"signal {came[0]} during a solve")


def oracle_functions(nlps: Sequence[NLP]) -> tuple[list[ca.Function], list[bool]]:
    """Every Function :func:`compile_parts` compiles for ``nlps``, and whether each is cold
    (:attr:`NLP.rarely_used`)."""
    return _flatten(nlps, [n._oracle_parts() for n in nlps])


def _flatten(nlps: Sequence[NLP], parts: Sequence[dict[str, ca.Function]]
             ) -> tuple[list[ca.Function], list[bool]]:
    """The Functions of each NLP's ``parts`` in one list, and whether each is cold."""
    fns: list[ca.Function] = []
    cold: list[bool] = []
    for n, ps in zip(nlps, parts, strict=True):
        fns += ps.values()
        cold += [n.rarely_used] * len(ps)
    return fns, cold


def compile_parts(nlps: Sequence[NLP]) -> None:
    """Compile the derivative Functions of several NLPs in one batch (one announcement,
    every core busy: a structure's full and straight-line problems compiled one after the
    other left a core idle for most of the straight one's), and keep them on each NLP
    (:meth:`NLP.compiled_parts`). Interpreted Functions where ``SBTV_JIT=0``."""
    from sbtv.solvers.jit import compiled_many

    todo = [n for n in nlps if "_parts" not in n._oracles]
    parts = [n._oracle_parts() for n in todo]
    flat = compiled_many(*_flatten(todo, parts))
    k = 0
    for n, ps in zip(todo, parts, strict=True):
        n._oracles["_parts"] = dict(zip(ps, flat[k:k + len(ps)], strict=True))
        n._oracles["_sx_parts"] = dict(ps)  # what was compiled (the lean SQP finds the libraries)
        k += len(ps)


def jit_enabled() -> bool:
    """Whether compiled Functions are allowed (``SBTV_JIT=0`` switches them off:
    :func:`sbtv.solvers.jit.enabled`)."""
    from sbtv.solvers.jit import enabled

    return enabled()


class KKTEvaluator:
    """The scaled residuals of :class:`KKTResiduals` for fixed bounds, with the bound
    bookkeeping done once (the SQP builds one per solve; :meth:`NLP.kkt` one per call).
    A multiplier on a missing bound (or at a non-finite distance) counts as
    ``1e3 * |lam|``."""

    def __init__(self, lbx: np.ndarray, ubx: np.ndarray, lbg: np.ndarray, ubg: np.ndarray
                 ) -> None:
        self.lb = np.concatenate([lbx, lbg])
        self.ub = np.concatenate([ubx, ubg])
        self.no_lb = self.lb <= -INF
        self.no_ub = self.ub >= INF

    def _primal(self, v: np.ndarray) -> float:
        return max(float(np.maximum(self.lb - v, v - self.ub).max(initial=0.0)), 0.0)

    def primal(self, x: np.ndarray, g: np.ndarray) -> float:
        """The primal residual alone: largest bound violation of x and g = g(x)."""
        return self._primal(np.concatenate([x, g]))

    def __call__(self, x: np.ndarray, g: np.ndarray, gf: np.ndarray, J: np.ndarray,
                 lam_g: np.ndarray, lam_x: np.ndarray) -> KKTResiduals:
        """Residuals at x with g = g(x), gf = grad f(x), J = jac g(x) (CasADi signs)."""
        # few, whole-vector numpy calls: this runs once per SQP iteration
        v = np.concatenate([x, g])
        lam = np.concatenate([lam_x, lam_g])
        primal = self._primal(v)
        stat = gf + J.T @ lam_g + lam_x
        pos = lam > 0
        alam = np.abs(lam)
        # the bounds are +-INF = 1e20 (finite), so no 0 * inf arises from finite values; a
        # non-finite product (non-finite input) is replaced below like a missing bound
        val = alam * np.abs(np.where(pos, self.ub - v, v - self.lb))
        # lam = 0 gives 1e3 * 0 = 0 here, whatever the bound
        val = np.where(np.where(pos, self.no_ub, self.no_lb) | ~np.isfinite(val),
                       alam * 1e3, val)
        return KKTResiduals(
            primal=primal,
            stationarity=float(np.abs(stat).max(initial=0.0))
            / max(1.0, float(np.abs(gf).max(initial=0.0))),
            complementarity=float(val.max(initial=0.0)))


_NLPSOL_SOLVERS: weakref.WeakKeyDictionary[NLP, dict[str, Any]] = weakref.WeakKeyDictionary()
"""The nlpsol solver objects of :func:`solve_with_nlpsol`, per NLP (weakly), keyed by
``"<plugin>:jit=<bool>:<sorted options>"``: built once per NLP and option set."""
_NLPSOL_LOCK = threading.Lock()


def solve_with_nlpsol(nlp: NLP, plugin: str, opts: dict[str, Any], x0: np.ndarray,
                      p: np.ndarray, bounds: dict[str, np.ndarray],
                      lam_g0: np.ndarray | None, lam_x0: np.ndarray | None, name: str,
                      status_map: dict[str, tuple[TerminationCondition, SolutionStatus]],
                      feasible_tol: float,
                      promote: tuple[SolutionStatus, ...] = (SolutionStatus.INFEASIBLE,),
                      jit: bool = True) -> SolveResult:
    """Solve with a CasADi ``nlpsol`` plugin, built once per NLP and option set.

    With ``jit`` the plugin evaluates the compiled derivatives of :meth:`NLP.oracle`.
    The native return status maps through ``status_map``; a point whose status is in
    ``promote`` and whose primal violation is below ``feasible_tol`` counts as feasible.
    Only the primal residual is computed here (from the returned g): the result's
    stationarity and complementarity are NaN until :func:`sbtv.solvers.verify`, which
    :func:`sbtv.solvers.solve` runs on every result, recomputes all three (computing them
    here as well cost a second derivative evaluation, ~0.4 ms, per solve). A plugin that
    raises gives a NO_SOLUTION result with its message.
    """
    import casadi as ca

    key = f"{plugin}:jit={jit}:" + repr(sorted((k, repr(v)) for k, v in opts.items()))
    build = 0.0
    with _NLPSOL_LOCK:
        cache = _NLPSOL_SOLVERS.setdefault(nlp, {})
        if key not in cache:
            with Timer() as t:
                cache[key] = ca.nlpsol(f"{nlp.name}_{plugin}", plugin,
                                       {"x": nlp.x, "p": nlp.p, "f": nlp.f, "g": nlp.g},
                                       {**opts, **nlp.oracle(jit, plugin),
                                        **nlp.evaluation_cache(jit)})
            build = t.elapsed
        solver = cache[key]
    args: dict[str, Any] = {"x0": x0, "p": p, **bounds}
    if lam_g0 is not None:
        args["lam_g0"] = lam_g0
    if lam_x0 is not None:
        args["lam_x0"] = lam_x0
    with Timer() as t:
        try:
            with interrupts_pass_through():
                sol = solver(**args)
        except RuntimeError as exc:
            nan = float("nan")
            return SolveResult(solver=name, x=np.asarray(x0, float), lam_g=np.zeros(nlp.ng),
                               lam_x=np.zeros(nlp.nx), f=nan,
                               termination=TerminationCondition.ERROR,
                               status=SolutionStatus.NO_SOLUTION, iterations=0,
                               build_time=build, solve_time=0.0,
                               kkt=KKTResiduals(nan, nan, nan), message=str(exc))
    stats = solver.stats()
    x = np.asarray(sol["x"]).ravel()
    lam_g = np.asarray(sol["lam_g"]).ravel()
    lam_x = np.asarray(sol["lam_x"]).ravel()
    g = np.asarray(sol["g"]).ravel()
    primal = KKTEvaluator(bounds["lbx"], bounds["ubx"], bounds["lbg"], bounds["ubg"]).primal(x, g)
    kkt = KKTResiduals(primal, float("nan"), float("nan"))
    ret = stats.get("return_status", "unknown")
    term, status = status_map.get(ret, (TerminationCondition.ERROR, SolutionStatus.NO_SOLUTION))
    if status in promote and kkt.primal < feasible_tol:
        status = SolutionStatus.FEASIBLE
    if not np.all(np.isfinite(x)):
        status = SolutionStatus.NO_SOLUTION
    return SolveResult(solver=name, x=x, lam_g=lam_g, lam_x=lam_x, f=float(sol["f"]),
                       termination=term, status=status,
                       iterations=int(stats.get("iter_count", 0)), build_time=build,
                       solve_time=t.elapsed, kkt=kkt, message=ret)


class Timer:
    """Wall-clock stopwatch (``with Timer() as t: ...; t.elapsed``)."""

    def __enter__(self) -> Timer:
        self.start = time.perf_counter()
        self.elapsed = 0.0
        return self

    def __exit__(self, *exc: object) -> None:
        self.elapsed = time.perf_counter() - self.start
