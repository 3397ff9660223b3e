"""A small declarative modelling layer over CasADi (rockit/Pyomo-like).

Declare variables, parameters, named constraints and an objective; ``compile()``
gives one parametric, scaled :class:`~sbtv.solvers.NLP` with name <-> index maps
both ways, so a solution is read back by name and every active inequality is
named::

    m = Model("demo")
    x = m.variable("x", lb=0, scale=10, unit="m")
    a = m.parameter("a")
    m.at_least("floor", x - a, 0.0)
    m.minimize((x - 3) ** 2)
    prob = m.compile()

Blocks switch groups of constraints on and off *without recompiling*: a
constraint declared inside ``with m.block("sbw"):`` keeps its row, and
:meth:`CompiledProblem.bounds` relaxes the rows of inactive blocks to ±inf.
Scaling: the NLP variable is x/scale, a constraint row is g/scale, the
objective is sense * f / scale.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sbtv.errors import ProblemError
from sbtv.solvers import INF, NLP, SolveResult, solve


def _scale_bound(b: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """b/scale, keeping +-INF (no bound) infinite."""
    b = np.asarray(b, float)
    out = np.clip(b / scale, -INF, INF)
    out[b >= INF] = INF
    out[b <= -INF] = -INF
    return out


@dataclass
class Variable:
    """A declared decision variable (block of ``size`` scalars)."""

    name: str
    size: int
    lb: np.ndarray
    ub: np.ndarray
    init: np.ndarray
    scale: np.ndarray
    unit: str
    doc: str
    scaled: ca.SX
    phys: ca.SX
    labels: list[str]


@dataclass
class Parameter:
    """A declared parameter (value supplied at solve time)."""

    name: str
    size: int
    default: np.ndarray
    unit: str
    doc: str
    sym: ca.SX
    labels: list[str]


@dataclass
class Constraint:
    """A named block of constraint rows ``lb <= expr <= ub``."""

    name: str
    expr: ca.SX
    lb: np.ndarray
    ub: np.ndarray
    scale: np.ndarray
    block: str | None
    unit: str
    labels: list[str]

    @property
    def size(self) -> int:
        """Number of rows."""
        return int(self.expr.numel())

    @property
    def is_equality(self) -> bool:
        """True when every row has lb == ub."""
        return bool(np.all(self.lb == self.ub))


def _vec(v: Any, n: int, what: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
    if a.size == 1:
        a = np.full(n, a[0])
    if a.size != n:
        raise ProblemError(f"{what}: expected {n} values, got {a.size}")
    return a


class Model:
    """Builder of a parametric NLP."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.variables: dict[str, Variable] = {}
        self.parameters: dict[str, Parameter] = {}
        self.constraints: dict[str, Constraint] = {}
        self._objective: ca.SX | None = None
        self._sense = 1.0
        self._obj_scale = 1.0
        self._block: str | None = None

    # ------------------------------------------------------------------ declarations
    def _check_name(self, name: str) -> None:
        if name in self.variables or name in self.parameters or name in self.constraints:
            raise ProblemError(f"model '{self.name}': name '{name}' declared twice")

    def variable(self, name: str, size: int = 1, lb: Any = -INF, ub: Any = INF,
                 init: Any = 0.0, scale: Any = 1.0, unit: str = "", doc: str = "",
                 labels: Sequence[str] | None = None) -> ca.SX:
        """Declare a variable; returns its *physical* (unscaled) expression."""
        self._check_name(name)
        sc = _vec(scale, size, f"variable {name} scale")
        if np.any(sc <= 0):
            raise ProblemError(f"variable {name}: scale must be positive")
        scaled = ca.SX.sym(name, size)
        phys = scaled * ca.DM(sc)
        labels = list(labels) if labels else (
            [name] if size == 1 else [f"{name}[{i}]" for i in range(size)])
        self.variables[name] = Variable(name, size, _vec(lb, size, name), _vec(ub, size, name),
                                        _vec(init, size, name), sc, unit, doc, scaled, phys,
                                        labels)
        return phys

    def parameter(self, name: str, size: int = 1, default: Any = 0.0, unit: str = "",
                  doc: str = "", labels: Sequence[str] | None = None) -> ca.SX:
        """Declare a parameter; returns its symbol."""
        self._check_name(name)
        sym = ca.SX.sym(name, size)
        labels = list(labels) if labels else (
            [name] if size == 1 else [f"{name}[{i}]" for i in range(size)])
        self.parameters[name] = Parameter(name, size, _vec(default, size, name), unit, doc, sym,
                                          labels)
        return sym

    def subject_to(self, name: str, expr: Any, lb: Any = -INF, ub: Any = INF,
                   scale: Any = 1.0, unit: str = "", labels: Sequence[str] | None = None
                   ) -> None:
        """Constrain ``lb <= expr <= ub`` (vector ``expr``: one row per element)."""
        self._check_name(name)
        expr = ca.SX(expr)
        n = int(expr.numel())
        labels = list(labels) if labels else (
            [name] if n == 1 else [f"{name}[{i}]" for i in range(n)])
        if len(labels) != n:
            raise ProblemError(f"constraint {name}: {len(labels)} labels for {n} rows")
        lo, hi = _vec(lb, n, f"{name} lb"), _vec(ub, n, f"{name} ub")
        if np.any(lo > hi):
            raise ProblemError(f"constraint {name}: lower bound above upper bound")
        self.constraints[name] = Constraint(name, ca.vec(expr), lo, hi,
                                            _vec(scale, n, f"{name} scale"), self._block, unit,
                                            labels)

    def equal(self, name: str, expr: Any, value: Any = 0.0, **kw: Any) -> None:
        """Constrain ``expr == value``."""
        self.subject_to(name, expr, value, value, **kw)

    def at_most(self, name: str, expr: Any, ub: Any = 0.0, **kw: Any) -> None:
        """Constrain ``expr <= ub``."""
        self.subject_to(name, expr, -INF, ub, **kw)

    def at_least(self, name: str, expr: Any, lb: Any = 0.0, **kw: Any) -> None:
        """Constrain ``expr >= lb``."""
        self.subject_to(name, expr, lb, INF, **kw)

    def minimize(self, expr: Any, scale: float = 1.0) -> None:
        """Set the objective to minimise ``expr`` (divided by ``scale`` in the NLP)."""
        self._objective, self._sense, self._obj_scale = ca.SX(expr), 1.0, scale

    def maximize(self, expr: Any, scale: float = 1.0) -> None:
        """Set the objective to maximise ``expr``."""
        self._objective, self._sense, self._obj_scale = ca.SX(expr), -1.0, scale

    @contextlib.contextmanager
    def block(self, name: str) -> Iterator[None]:
        """Constraints declared inside belong to block ``name`` (switchable at solve time)."""
        prev, self._block = self._block, name
        try:
            yield
        finally:
            self._block = prev

    # ------------------------------------------------------------------ compile
    def compile(self) -> CompiledProblem:
        """Assemble the scaled parametric NLP and the name maps."""
        if self._objective is None:
            raise ProblemError(f"model '{self.name}': no objective declared")
        xs = ca.vertcat(*[v.scaled for v in self.variables.values()])
        ps = ca.vertcat(*[p.sym for p in self.parameters.values()]) if self.parameters else (
            ca.SX(0, 1))
        g = ca.vertcat(*[c.expr / ca.DM(c.scale) for c in self.constraints.values()])
        f = self._sense * self._objective / self._obj_scale
        free = ca.symvar(ca.vertcat(f, g))
        known = {s.name() for s in ca.symvar(xs)} | {s.name() for s in ca.symvar(ps)}
        stray = [s.name() for s in free if s.name() not in known]
        if stray:
            raise ProblemError(f"model '{self.name}': undeclared symbols {stray[:5]}")
        lbx = np.concatenate([_scale_bound(v.lb, v.scale) for v in self.variables.values()])
        ubx = np.concatenate([_scale_bound(v.ub, v.scale) for v in self.variables.values()])
        lbg = np.concatenate([_scale_bound(c.lb, c.scale) for c in self.constraints.values()])
        ubg = np.concatenate([_scale_bound(c.ub, c.scale) for c in self.constraints.values()])
        nlp = NLP(x=xs, p=ps, f=f, g=g, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, name=self.name)
        return CompiledProblem(self, nlp)


@dataclass
class Solution:
    """A solve result read back by name, in physical units."""

    result: SolveResult
    x: dict[str, np.ndarray]
    g: dict[str, np.ndarray]
    objective: float
    active: list[str] = field(default_factory=list)
    """Labels of the inequality rows that are active with a nonzero multiplier."""
    active_bounds: list[str] = field(default_factory=list)
    """Labels of the (not fixed) variables at a bound with a nonzero multiplier."""

    @property
    def success(self) -> bool:
        """True when the solve is optimal."""
        return self.result.success

    def value(self, name: str) -> float | np.ndarray:
        """Value of a variable or constraint expression by name."""
        v = self.x.get(name, self.g.get(name))
        if v is None:
            raise ProblemError(f"no variable or constraint named '{name}'")
        return float(v[0]) if v.size == 1 else v


class CompiledProblem:
    """A compiled model: the NLP plus name <-> index maps both ways."""

    ACTIVE_TOL = 1e-6
    """Scaled distance to a bound below which an inequality row counts as active."""
    MULTIPLIER_TOL = 1e-7
    """Scaled multiplier magnitude above which an active row counts as limiting."""

    def __init__(self, model: Model, nlp: NLP) -> None:
        self.model = model
        self.nlp = nlp
        self.var_slices: dict[str, slice] = {}
        self.con_slices: dict[str, slice] = {}
        self.par_slices: dict[str, slice] = {}
        k = 0
        for v in model.variables.values():
            self.var_slices[v.name] = slice(k, k + v.size)
            k += v.size
        k = 0
        for c in model.constraints.values():
            self.con_slices[c.name] = slice(k, k + c.size)
            k += c.size
        k = 0
        for p in model.parameters.values():
            self.par_slices[p.name] = slice(k, k + p.size)
            k += p.size
        self.x_labels = [lab for v in model.variables.values() for lab in v.labels]
        self.g_labels = [lab for c in model.constraints.values() for lab in c.labels]
        self.x_index = {lab: i for i, lab in enumerate(self.x_labels)}
        self.g_index = {lab: i for i, lab in enumerate(self.g_labels)}
        self.x_scale = np.concatenate([v.scale for v in model.variables.values()])
        self.g_scale = np.concatenate([c.scale for c in model.constraints.values()])
        self.blocks = sorted({c.block for c in model.constraints.values() if c.block})
        self._eval = ca.Function(f"{model.name}_g", [nlp.x, nlp.p], [nlp.g])

    # ------------------------------------------------------------------ vectors
    def x0(self, values: Mapping[str, Any] | None = None) -> np.ndarray:
        """Scaled initial guess from the declared inits, overridden by name."""
        phys = np.concatenate([v.init for v in self.model.variables.values()])
        for name, val in (values or {}).items():
            phys[self.var_slices[self._var(name)]] = val
        return phys / self.x_scale

    def p(self, values: Mapping[str, Any] | None = None) -> np.ndarray:
        """Parameter vector from the declared defaults, overridden by name."""
        if not self.model.parameters:
            return np.zeros(0)
        vec = np.concatenate([p.default for p in self.model.parameters.values()])
        for name, val in (values or {}).items():
            if name not in self.par_slices:
                raise ProblemError(f"unknown parameter '{name}'")
            vec[self.par_slices[name]] = val
        return vec

    def _var(self, name: str) -> str:
        if name not in self.var_slices:
            raise ProblemError(f"unknown variable '{name}'")
        return name

    def bounds(self, active_blocks: Sequence[str] = (),
               var_bounds: Mapping[str, tuple[Any, Any]] | None = None,
               con_bounds: Mapping[str, tuple[Any, Any]] | None = None) -> dict[str, np.ndarray]:
        """Scaled bounds: inactive blocks relaxed, named variable/constraint bounds replaced."""
        unknown = set(active_blocks) - set(self.blocks)
        if unknown:
            raise ProblemError(f"unknown blocks {sorted(unknown)}; known: {self.blocks}")
        lbx, ubx = self.nlp.lbx.copy(), self.nlp.ubx.copy()
        lbg, ubg = self.nlp.lbg.copy(), self.nlp.ubg.copy()
        for name, (lo, hi) in (var_bounds or {}).items():
            s = self.var_slices[self._var(name)]
            lbx[s] = _scale_bound(np.broadcast_to(lo, lbx[s].shape), self.x_scale[s])
            ubx[s] = _scale_bound(np.broadcast_to(hi, ubx[s].shape), self.x_scale[s])
        for c in self.model.constraints.values():
            s = self.con_slices[c.name]
            if c.block and c.block not in active_blocks:
                lbg[s], ubg[s] = -INF, INF
        for name, (lo, hi) in (con_bounds or {}).items():
            if name not in self.con_slices:
                raise ProblemError(f"unknown constraint '{name}'")
            s = self.con_slices[name]
            lbg[s] = _scale_bound(np.broadcast_to(lo, lbg[s].shape), self.g_scale[s])
            ubg[s] = _scale_bound(np.broadcast_to(hi, ubg[s].shape), self.g_scale[s])
        return {"lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}

    # ------------------------------------------------------------------ read back
    def unpack_x(self, xs: np.ndarray) -> dict[str, np.ndarray]:
        """Physical variable values by name from a scaled vector."""
        phys = np.asarray(xs, float) * self.x_scale
        return {n: phys[s] for n, s in self.var_slices.items()}

    def eval_g(self, xs: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
        """Physical constraint expression values by name."""
        g = np.asarray(self._eval(xs, p), float).ravel() * self.g_scale
        return {n: g[s] for n, s in self.con_slices.items()}

    def active_rows(self, result: SolveResult, p: np.ndarray,
                    bounds: Mapping[str, np.ndarray]) -> list[str]:
        """Labels of inequality rows at a bound with a nonzero multiplier."""
        g = np.asarray(self._eval(result.x, p), float).ravel()
        lbg, ubg = bounds["lbg"], bounds["ubg"]
        out = []
        for i, lab in enumerate(self.g_labels):
            if lbg[i] == ubg[i]:
                continue
            lam = result.lam_g[i]
            at_up = ubg[i] < INF and abs(g[i] - ubg[i]) <= self.ACTIVE_TOL * max(1, abs(ubg[i]))
            at_lo = lbg[i] > -INF and abs(g[i] - lbg[i]) <= self.ACTIVE_TOL * max(1, abs(lbg[i]))
            if (at_up and lam > self.MULTIPLIER_TOL) or (at_lo and lam < -self.MULTIPLIER_TOL):
                out.append(lab)
        return out

    def active_bounds(self, result: SolveResult, bounds: Mapping[str, np.ndarray]
                      ) -> list[str]:
        """Labels of free variables at a bound with a nonzero multiplier."""
        x, lam = result.x, result.lam_x
        lbx, ubx = bounds["lbx"], bounds["ubx"]
        out = []
        for i, lab in enumerate(self.x_labels):
            if lbx[i] == ubx[i]:
                continue
            at_up = ubx[i] < INF and abs(x[i] - ubx[i]) <= self.ACTIVE_TOL * max(1, abs(ubx[i]))
            at_lo = lbx[i] > -INF and abs(x[i] - lbx[i]) <= self.ACTIVE_TOL * max(1, abs(lbx[i]))
            tol = self.MULTIPLIER_TOL
            if (at_up and lam[i] > tol) or (at_lo and lam[i] < -tol):
                out.append(lab)
        return out

    def solve(self, x0: np.ndarray, p: np.ndarray, bounds: Mapping[str, np.ndarray],
              solver: str = "ipopt", lam_g0: np.ndarray | None = None,
              lam_x0: np.ndarray | None = None, options: dict[str, Any] | None = None
              ) -> Solution:
        """Solve and read the result back by name (scaled vectors in, physical out)."""
        res = solve(self.nlp, x0, p, solver=solver, lam_g0=lam_g0, lam_x0=lam_x0,
                    bounds=dict(bounds), options=options)
        x = self.unpack_x(res.x)
        g = self.eval_g(res.x, p) if np.all(np.isfinite(res.x)) else {
            n: np.full(s.stop - s.start, np.nan) for n, s in self.con_slices.items()}
        ok = bool(np.all(np.isfinite(res.x)))
        active = self.active_rows(res, p, bounds) if ok else []
        act_b = self.active_bounds(res, bounds) if ok else []
        obj = self.model._sense * res.f * self.model._obj_scale
        return Solution(result=res, x=x, g=g, objective=obj, active=active, active_bounds=act_b)
