"""A small declarative modelling layer over CasADi (after Pyomo and CasADi's Opti).

Declare variables, parameters, named constraints, named outputs and an objective;
``compile()`` gives one parametric, scaled :class:`~sbtv.solvers.NLP`. Everything a caller
hands in or reads back is physical and named; the scaling lives here only::

    m = Model("demo")
    x = m.variable("x", lb=0, scale=10, unit="m")
    a = m.parameter("a")
    m.at_least("floor", x - a, 0.0)
    with m.block("cap"):                 # a component switched on per solve
        m.at_most("ceiling", x, 2.0)
    m.output("twice_x", 2 * x)           # an expression to differentiate later
    m.minimize((x - 3) ** 2)
    prob = m.compile()
    sol = prob.solve({"x": 1.0}, {"a": 0.5}, blocks=["cap"])
    sol["x"], sol.dual("ceiling"), sol.active           # 2.0, its multiplier, ["ceiling"]
    again = prob.solve(sol, {"a": 0.6}, blocks=["cap"])   # warm start

Blocks switch groups of constraints on and off *without recompiling*: a constraint
declared inside ``with m.block("sbw"):`` keeps its row, and :meth:`CompiledProblem.bounds`
relaxes the rows of inactive blocks to +-inf.

Scaling: the NLP variable is x / scale, a constraint row is g / scale, the NLP objective
is sense * f / objective_scale (sense -1 for a maximisation). What the exact
sensitivities need of the scaled NLP is public here: :meth:`CompiledProblem.
lagrangian_parameter_jacobian`, :meth:`CompiledProblem.solution_sensitivity` (the KKT
system with the active set held), :attr:`CompiledProblem.sense` and
:attr:`CompiledProblem.objective_scale`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from sbtv.buffered import densified, in_place
from sbtv.errors import ProblemError
from sbtv.solvers import INF, NLP, SolveResult, solve


def _scale_bound(b: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """b/scale, keeping +-INF (no bound) infinite."""
    b = np.asarray(b, float)
    out = np.clip(b / scale, -INF, INF)
    out[b >= INF] = INF
    out[b <= -INF] = -INF
    return out


def _active(v: np.ndarray, lam: np.ndarray, lb: np.ndarray, ub: np.ndarray, tol: float,
            lam_tol: float) -> np.ndarray:
    """Indices of the entries of ``v`` (finite; not fixed, ``lb < ub``) within ``tol``
    (relative to max(1, |bound|)) of a finite bound whose multiplier ``lam`` has that
    bound's sign beyond ``lam_tol`` (CasADi's: > 0 at the upper bound, < 0 at the lower)."""
    free = lb != ub
    at_up = (ub < INF) & (np.abs(v - ub) <= tol * np.maximum(1.0, np.abs(ub)))
    at_lo = (lb > -INF) & (np.abs(v - lb) <= tol * np.maximum(1.0, np.abs(lb)))
    return np.flatnonzero(free & ((at_up & (lam > lam_tol)) | (at_lo & (lam < -lam_tol))))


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
    if isinstance(v, ca.SX | ca.MX):
        raise ProblemError(f"{what}: a number (a bound or scale cannot be an expression; "
                           "move parameters into the constraint expression)")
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
        self.outputs: dict[str, ca.SX] = {}
        self._objective: ca.SX | None = None
        self._sense = 1.0
        self._obj_scale = 1.0
        self._block: str | None = None
        self._apart: set[str] = set()
        """Blocks whose rows are differentiated and compiled apart (:meth:`block`)."""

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

    def output(self, name: str, expr: Any) -> None:
        """Declare a named scalar output (an expression of variables and parameters that is
        no constraint), for :meth:`CompiledProblem.solution_sensitivity`."""
        if name in self.outputs:
            raise ProblemError(f"model '{self.name}': output '{name}' declared twice")
        expr = ca.SX(expr)
        if expr.numel() != 1:
            raise ProblemError(f"output {name}: a scalar expression, got {expr.numel()} values")
        self.outputs[name] = expr

    def minimize(self, expr: Any, scale: float = 1.0) -> None:
        """Set the objective to minimise ``expr`` (divided by ``scale`` in the NLP)."""
        self._objective, self._sense, self._obj_scale = ca.SX(expr), 1.0, scale

    def maximize(self, expr: Any, scale: float = 1.0) -> None:
        """Set the objective to maximise ``expr``."""
        self._objective, self._sense, self._obj_scale = ca.SX(expr), -1.0, scale

    @contextlib.contextmanager
    def block(self, name: str, compile_apart: bool = False) -> Iterator[None]:
        """Constraints declared inside belong to block ``name`` (switchable at solve time).

        ``compile_apart``: the block's rows get derivative Functions of their own
        (:attr:`sbtv.solvers.base.NLP.apart`), compiled beside the rest's and summed: for
        rows whose derivatives dwarf the others' (a row that is itself a derivative of the
        model), so no single generated C function holds both and gcc's superlinear time
        and memory stay those of the parts.
        """
        prev, self._block = self._block, name
        if compile_apart:
            self._apart.add(name)
        try:
            yield
        finally:
            self._block = prev

    # ------------------------------------------------------------------ compile
    def compile(self, base_name: str = "", rarely_used: bool = False) -> CompiledProblem:
        """Assemble the scaled parametric NLP and the name maps; ``base_name``: the model
        this one is without its ``compile_apart`` blocks, declared in the same order
        (:attr:`sbtv.solvers.base.NLP.base_name`); ``rarely_used``: solved a few times per
        envelope (:attr:`sbtv.solvers.base.NLP.rarely_used`)."""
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
        k = 0
        groups: dict[str, list[int]] = {}
        for c in self.constraints.values():
            if c.block in self._apart:
                groups.setdefault(c.block, []).extend(range(k, k + c.size))
            k += c.size
        apart = [np.array(rows, dtype=int) for rows in groups.values()]
        nlp = NLP(x=xs, p=ps, f=f, g=g, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, name=self.name,
                  apart=tuple(apart), base_name=base_name if apart else "",
                  rarely_used=rarely_used)
        return CompiledProblem(self, nlp)


@dataclass(frozen=True)
class Bounds:
    """Scaled bounds of one solve: ``lbx <= x <= ubx``, ``lbg <= g <= ubg`` (+-INF: none).

    Also carries bound *rates* (the same four arrays with a trailing parameter axis, see
    :func:`sbtv.problem.sensitivity.bound_rates`)."""

    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray

    def as_dict(self) -> dict[str, np.ndarray]:
        """The ``lbx/ubx/lbg/ubg`` mapping the generic solvers take."""
        return {"lbx": self.lbx, "ubx": self.ubx, "lbg": self.lbg, "ubg": self.ubg}

    def clip(self, x: np.ndarray) -> np.ndarray:
        """``x`` clipped into the variable bounds."""
        return np.clip(x, self.lbx, self.ubx)


@dataclass
class Instance:
    """One NLP instance as handed to a solver: scaled parameters, bounds and start (enough
    to re-solve exactly this point, e.g. in the solver comparison)."""

    p: np.ndarray
    bounds: Bounds
    x0: np.ndarray
    lam_g0: np.ndarray | None
    lam_x0: np.ndarray | None


@dataclass
class Solution:
    """A solve result read back by name, in physical units.

    ``sol["state"]`` is a variable block, ``sol["state.rack"]`` one labelled entry (a
    constraint name reads the constraint expression's value); :meth:`dual` reads
    multipliers the same way; :attr:`active` names the limiting inequality rows.
    """

    problem: CompiledProblem = field(repr=False)
    result: SolveResult
    instance: Instance = field(repr=False)
    x: dict[str, np.ndarray]
    g: dict[str, np.ndarray]
    objective: float
    active: list[str] = field(default_factory=list)
    """Labels of the inequality rows that are active with a nonzero multiplier."""
    active_bounds: list[str] = field(default_factory=list)
    """Labels of the (not fixed) variables at a bound with a nonzero multiplier."""

    @property
    def success(self) -> bool:
        """True when the solve is optimal (verified, see :func:`sbtv.solvers.solve`)."""
        return self.result.success

    def __getitem__(self, name: str) -> float | np.ndarray:
        return self.value(name)

    def value(self, name: str) -> float | np.ndarray:
        """Physical value of a variable or constraint expression (``name``) or of one of
        its labelled entries (``name.label``)."""
        block, idx = self.problem.locate(name)
        src = self.x if block in self.x else self.g
        v = src[block] if idx is None else src[block][idx:idx + 1]
        return float(v[0]) if v.size == 1 else v

    def dual(self, name: str) -> float | np.ndarray:
        """Multiplier of a constraint (or of a variable's bounds) by name or ``name.label``,
        in physical units: ``lam = objective_scale * lam_scaled / row_scale``, the CasADi
        sign convention of the physical problem min sense * f (positive at an active upper
        bound, negative at a lower one)."""
        block, idx = self.problem.locate(name)
        cp = self.problem
        if block in cp.con_slices:
            sl, lam, sc = cp.con_slices[block], self.result.lam_g, cp.g_scale
        else:
            sl, lam, sc = cp.var_slices[block], self.result.lam_x, cp.x_scale
        v = (cp.objective_scale * lam[sl] / sc[sl])
        v = v if idx is None else v[idx:idx + 1]
        return float(v[0]) if v.size == 1 else v

    def is_active(self, name: str) -> bool:
        """Whether the row (or variable bound) ``name.label`` limits the solution."""
        block, idx = self.problem.locate(name)
        labels = (self.problem.g_labels if block in self.problem.con_slices
                  else self.problem.x_labels)
        sl = (self.problem.con_slices if block in self.problem.con_slices
              else self.problem.var_slices)[block]
        names = labels[sl] if idx is None else [labels[sl][idx]]
        pool = self.active if block in self.problem.con_slices else self.active_bounds
        return any(n in pool for n in names)


class CompiledProblem:
    """A compiled model: the NLP, name <-> index maps both ways, and the derived functions
    the sensitivities need (owned here, built on first use: :attr:`_functions`, keyed by
    the function's name and, for the solution sensitivity, the parameter indices)."""

    ACTIVE_TOL = 1e-6
    """Scaled distance to a bound below which an inequality row counts as active."""
    MULTIPLIER_TOL = 1e-7
    """Scaled multiplier magnitude above which an active row counts as limiting."""
    SENSITIVITY_ACTIVE_TOL = 1e-7
    """Scaled distance to a bound below which a row or variable bound is held in the
    implicit-function system of :meth:`solution_sensitivity`."""
    SENSITIVITY_MULTIPLIER_TOL = 1e-6
    SENSITIVITY_NEAR_TOL = 1e-5
    """A row or bound whose multiplier exceeds SENSITIVITY_MULTIPLIER_TOL (scaled) is held
    too when it is within SENSITIVITY_NEAR_TOL of its bound: an interior-point solution
    sits at distance ~mu / lambda from a strongly active bound (2.6e-7 with lambda 0.025
    seen at an a_y,max point), and leaving such a row out of the system made the corner
    term of the free-a_x points wrong by 30 % (tests/test_require.py)."""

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
        self.output_names = list(model.outputs)
        self._bound_templates: dict[frozenset[str], tuple[np.ndarray, np.ndarray]] = {}
        """Scaled row bounds by set of active blocks (:meth:`bounds`; structure, never a
        call's values: those are applied to a copy)."""
        self._functions: dict[str, ca.Function] = {
            "g": ca.Function(f"{model.name}_g", [nlp.x, nlp.p], [nlp.g])}

    # ------------------------------------------------------------------ objective
    @property
    def sense(self) -> float:
        """+1 for a minimisation, -1 for a maximisation."""
        return self.model._sense

    @property
    def objective_scale(self) -> float:
        """The NLP objective is ``sense * f / objective_scale``."""
        return self.model._obj_scale

    def physical_objective(self, f_scaled: float) -> float:
        """The declared objective f from the NLP's scaled objective value."""
        return self.sense * f_scaled * self.objective_scale

    def same_declaration(self, other: CompiledProblem) -> bool:
        """Whether ``other`` declares the same variables, rows and parameters (e.g. the same
        model compiled twice), so its solutions can start this problem."""
        return (self.model.name == other.model.name and self.x_labels == other.x_labels
                and self.g_labels == other.g_labels and self.par_slices == other.par_slices)

    # ------------------------------------------------------------------ names
    def locate(self, name: str) -> tuple[str, int | None]:
        """``(block, index within it or None)`` of a variable, constraint, or labelled
        entry ``block.label``."""
        if name in self.var_slices or name in self.con_slices:
            return name, None
        block, _, label = name.partition(".")
        for slices, labels in ((self.var_slices, self.x_labels),
                               (self.con_slices, self.g_labels)):
            if block in slices and label:
                sub = labels[slices[block]]
                if label in sub:
                    return block, sub.index(label)
        raise ProblemError(f"model '{self.model.name}': no variable, constraint or entry "
                           f"'{name}' (variables {list(self.var_slices)}, constraints "
                           f"{list(self.con_slices)})")

    def parameter_index(self, name: str, label: str | None = None) -> int:
        """Index in the parameter vector of a scalar parameter or of an entry of a vector
        parameter (by its label)."""
        if name not in self.par_slices:
            raise ProblemError(f"unknown parameter '{name}'")
        s = self.par_slices[name]
        if label is None:
            return s.start
        labels = self.model.parameters[name].labels
        if label not in labels:
            raise ProblemError(f"parameter '{name}' has no entry '{label}'")
        return s.start + labels.index(label)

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
               con_bounds: Mapping[str, tuple[Any, Any]] | None = None) -> Bounds:
        """Scaled bounds: inactive blocks relaxed, named variable/constraint bounds replaced
        (physical values)."""
        key = frozenset(active_blocks)
        template = self._bound_templates.get(key)
        if template is None:  # the declared row bounds with these blocks: built once
            unknown = set(active_blocks) - set(self.blocks)
            if unknown:
                raise ProblemError(f"unknown blocks {sorted(unknown)}; known: {self.blocks}")
            lbg, ubg = self.nlp.lbg.copy(), self.nlp.ubg.copy()
            for c in self.model.constraints.values():
                s = self.con_slices[c.name]
                if c.block and c.block not in active_blocks:
                    lbg[s], ubg[s] = -INF, INF
            template = self._bound_templates[key] = (lbg, ubg)
        lbx, ubx = self.nlp.lbx.copy(), self.nlp.ubx.copy()
        lbg, ubg = template[0].copy(), template[1].copy()
        for name, (lo, hi) in (var_bounds or {}).items():
            s = self.var_slices[self._var(name)]
            lbx[s] = _scale_bound(np.broadcast_to(lo, lbx[s].shape), self.x_scale[s])
            ubx[s] = _scale_bound(np.broadcast_to(hi, ubx[s].shape), self.x_scale[s])
        for name, (lo, hi) in (con_bounds or {}).items():
            if name not in self.con_slices:
                raise ProblemError(f"unknown constraint '{name}'")
            s = self.con_slices[name]
            lbg[s] = _scale_bound(np.broadcast_to(lo, lbg[s].shape), self.g_scale[s])
            ubg[s] = _scale_bound(np.broadcast_to(hi, ubg[s].shape), self.g_scale[s])
        return Bounds(lbx, ubx, lbg, ubg)

    # ------------------------------------------------------------------ read back
    def unpack_x(self, xs: np.ndarray) -> dict[str, np.ndarray]:
        """Physical variable values by name from a scaled vector."""
        phys = np.asarray(xs, float) * self.x_scale
        return {n: phys[s] for n, s in self.var_slices.items()}

    def constraint_values(self, xs: np.ndarray, p: np.ndarray) -> np.ndarray:
        """The scaled constraint vector g(x, p) of the NLP (evaluated in place, per
        thread: a third of the plain call's time)."""
        (g,) = in_place(self, "g", lambda: densified(self._functions["g"]))(
            np.asarray(xs, float), np.asarray(p, float))
        return g.ravel()

    def outputs(self, xs: np.ndarray, p: np.ndarray) -> dict[str, float]:
        """The declared outputs by name at a scaled point ``xs`` and parameter vector ``p``
        (one interpreted Function of every output, built on first use)."""
        nlp = self.nlp

        def build() -> ca.Function:
            out = ca.vertcat(*self.model.outputs.values()) if self.model.outputs \
                else ca.SX(0, 1)
            return ca.Function(f"{self.model.name}_outputs", [nlp.x, nlp.p], [out])

        vals = np.asarray(self._function("outputs", build)(
            np.asarray(xs, float), np.asarray(p, float)), float).ravel()
        return dict(zip(self.output_names, map(float, vals), strict=True))

    def eval_g(self, xs: np.ndarray, p: np.ndarray) -> dict[str, np.ndarray]:
        """Physical constraint expression values by name."""
        g = self.constraint_values(xs, p) * self.g_scale
        return {n: g[s] for n, s in self.con_slices.items()}

    def active_rows(self, result: SolveResult, p: np.ndarray, bounds: Bounds,
                    g: np.ndarray | None = None) -> list[str]:
        """Labels of inequality rows at a bound with a nonzero multiplier (``g``: the scaled
        constraint values at the result, if already computed)."""
        g = self.constraint_values(result.x, p) if g is None else g
        rows = _active(np.asarray(g, float), np.asarray(result.lam_g, float), bounds.lbg,
                       bounds.ubg, self.ACTIVE_TOL, self.MULTIPLIER_TOL)
        return [self.g_labels[i] for i in rows]

    def active_bounds(self, result: SolveResult, bounds: Bounds) -> list[str]:
        """Labels of free variables at a bound with a nonzero multiplier."""
        cols = _active(np.asarray(result.x, float), np.asarray(result.lam_x, float),
                       bounds.lbx, bounds.ubx, self.ACTIVE_TOL, self.MULTIPLIER_TOL)
        return [self.x_labels[i] for i in cols]

    # ------------------------------------------------------------------ solve
    def solve(self, start: Solution | Mapping[str, Any] | None = None,
              params: Mapping[str, Any] | None = None, bounds: Bounds | None = None,
              solver: str = "ipopt", duals: bool = True, options: dict[str, Any] | None = None,
              blocks: Sequence[str] | None = None) -> Solution:
        """Solve from a start, at named parameters, within bounds.

        Parameters
        ----------
        start : Solution or mapping, optional
            A previous solution of this problem (its primal point, and with ``duals`` its
            multipliers, warm-start the solve) or physical initial values by variable name
            (the declared inits elsewhere). The start is clipped into ``bounds``.
        params : mapping, optional
            Physical parameter values by name (declared defaults elsewhere).
        bounds : Bounds, optional
            From :meth:`bounds` (default: ``self.bounds(blocks)``, the declared bounds
            with the ``blocks`` given switched on).
        solver : str
            A name of :func:`sbtv.solvers.available_solvers`.
        duals : bool
            Warm-start the multipliers from a ``Solution`` start (drop them when the start
            solved another objective: they would mislead the solver).
        options : dict, optional
            Solver options.
        blocks : sequence of str, optional
            The active blocks when ``bounds`` is not given.

        Returns
        -------
        Solution
            The result read back by name, with the :class:`Instance` it solved.
        """
        if bounds is not None and blocks is not None:
            raise ProblemError("give either bounds (which carry their blocks) or blocks")
        b = bounds if bounds is not None else self.bounds(blocks or ())
        p = self.p(params)
        lg = lx = None
        if isinstance(start, Solution):
            if start.problem is not self and not self.same_declaration(start.problem):
                raise ProblemError(f"a start from problem '{start.problem.model.name}' given "
                                   f"to '{self.model.name}' (other variables or rows)")
            x0 = start.result.x
            if duals:
                lg, lx = start.result.lam_g, start.result.lam_x
        else:
            x0 = self.x0(start)
        x0 = b.clip(x0)
        return self.solve_instance(Instance(p, b, x0, lg, lx), solver=solver, options=options)

    def solve_instance(self, inst: Instance, solver: str = "ipopt",
                       options: dict[str, Any] | None = None) -> Solution:
        """Solve an :class:`Instance` as it is (scaled data, no clipping)."""
        res = solve(self.nlp, inst.x0, inst.p, solver=solver, lam_g0=inst.lam_g0,
                    lam_x0=inst.lam_x0, bounds=inst.bounds.as_dict(), options=options)
        return self._read(res, inst)

    def _read(self, res: SolveResult, inst: Instance) -> Solution:
        x = self.unpack_x(res.x)
        ok = bool(np.all(np.isfinite(res.x)))
        if not ok:
            gs = np.full(self.nlp.ng, np.nan)
        elif res.g is not None and res.g.shape == (self.nlp.ng,):
            gs = res.g  # the verification's own g(x, p) (sbtv.solvers.verify)
        else:
            gs = self.constraint_values(res.x, inst.p)
        g_phys = gs * self.g_scale
        g = {n: g_phys[s] for n, s in self.con_slices.items()}
        active = self.active_rows(res, inst.p, inst.bounds, gs) if ok else []
        act_b = self.active_bounds(res, inst.bounds) if ok else []
        return Solution(problem=self, result=res, instance=inst, x=x, g=g,
                        objective=self.physical_objective(res.f), active=active,
                        active_bounds=act_b)

    # ------------------------------------------------------------------ sensitivities
    def _function(self, key: str, build: Any) -> ca.Function:
        if key not in self._functions:
            self._functions[key] = build()
        return self._functions[key]

    def lagrangian_parameter_jacobian(self, x: np.ndarray, p: np.ndarray, lam_g: np.ndarray
                                      ) -> np.ndarray:
        """dL/dp of the scaled NLP at (x, p, lam_g), L = f + lam_g^T g (the bound terms of
        L do not depend on p), one value per parameter-vector entry."""
        nlp = self.nlp

        def build() -> ca.Function:
            lam = ca.SX.sym("lam", nlp.ng)
            lag = nlp.f + ca.dot(lam, nlp.g)
            return ca.Function("dLdp", [nlp.x, nlp.p, lam], [ca.jacobian(lag, nlp.p)])

        return np.asarray(self._function("dL_dp", build)(x, p, lam_g), float).ravel()

    def _kkt_derivatives(self, idx: Sequence[int]) -> ca.Function:
        """(x, p, lam_g) -> H, d(grad L)/dq, J, dg/dq, d out/dx, d out/dq with q = p[idx]
        and out the declared outputs."""
        nlp = self.nlp

        def build() -> ca.Function:
            q = ca.vertcat(*[nlp.p[i] for i in idx])
            lam = ca.SX.sym("lam", nlp.ng)
            lag = nlp.f + ca.dot(lam, nlp.g)
            grad_l = ca.gradient(lag, nlp.x)
            out = ca.vertcat(*self.model.outputs.values())
            return ca.Function("ift", [nlp.x, nlp.p, lam],
                               [ca.hessian(lag, nlp.x)[0], ca.jacobian(grad_l, q),
                                ca.jacobian(nlp.g, nlp.x), ca.jacobian(nlp.g, q),
                                ca.jacobian(out, nlp.x), ca.jacobian(out, q)])

        return self._function(f"ift:{tuple(idx)}", build)

    def solution_sensitivity(self, sol: Solution, idx: Sequence[int],
                             bound_rates: Bounds | None = None) -> dict[str, np.ndarray]:
        """d(output)/dq of every declared output at a solution, q = p[idx].

        Implicit-function theorem on the KKT system with the active set held fixed:
        ``[H J_A^T E_B^T; J_A 0 0; E_B 0 0] [dx; dlam_A; dlam_B] = -[L_xq; g_A,q - b_A,q;
        -b_B,q]``, where A are the equality rows and the inequality rows within
        :attr:`SENSITIVITY_ACTIVE_TOL` of a bound (or with a multiplier above
        :attr:`SENSITIVITY_MULTIPLIER_TOL` within :attr:`SENSITIVITY_NEAR_TOL` of it),
        B the variables at a bound likewise (fixed ones
        included) and b the bounds they are held at, whose rates in q are
        ``bound_rates`` (zero when None). Solved in the least-squares sense, which also
        covers a degenerate active set.

        Returns
        -------
        dict
            Output name -> its derivative, one value per entry of ``idx``.
        """
        dx, ox, oq = self.solution_dx(sol, idx, bound_rates, outputs=True)
        d_out = ox @ dx + oq
        return {name: d_out[k] for k, name in enumerate(self.output_names)}

    def solution_dx(self, sol: Solution, idx: Sequence[int], bound_rates: Bounds | None = None,
                    outputs: bool = False) -> Any:
        """dx/dq (scaled x, one column per entry of ``idx``) at a solution, by the
        implicit-function theorem of :meth:`solution_sensitivity`; with ``outputs`` also
        d(out)/dx and d(out)/dq of the declared outputs, ``(dx, ox, oq)``."""
        nq = len(idx)
        inst = sol.instance
        p, b, x = inst.p, inst.bounds, sol.result.x
        h, lxq, jac, gq, ox, oq = (np.asarray(v, float)
                                   for v in self._kkt_derivatives(idx)(x, p, sol.result.lam_g))
        g = self.constraint_values(x, p)
        tol, near = self.SENSITIVITY_ACTIVE_TOL, self.SENSITIVITY_NEAR_TOL
        lam_tol = self.SENSITIVITY_MULTIPLIER_TOL
        strong_g = np.abs(sol.result.lam_g) > lam_tol
        strong_x = np.abs(sol.result.lam_x) > lam_tol
        d_lo_g, d_up_g = np.abs(g - b.lbg), np.abs(g - b.ubg)
        d_lo_x, d_up_x = np.abs(x - b.lbx), np.abs(x - b.ubx)
        at_lo_g = (d_lo_g <= tol) | (strong_g & (d_lo_g <= near) & (d_lo_g <= d_up_g))
        at_up_g = ((d_up_g <= tol) | (strong_g & (d_up_g <= near))) & ~at_lo_g
        at_lo_x = (d_lo_x <= tol) | (strong_x & (d_lo_x <= near) & (d_lo_x <= d_up_x))
        at_up_x = ((d_up_x <= tol) | (strong_x & (d_up_x <= near))) & ~at_lo_x
        act_g = (b.lbg == b.ubg) | at_lo_g | at_up_g
        act_x = (b.lbx == b.ubx) | at_lo_x | at_up_x
        nx, na, nb = x.size, int(act_g.sum()), int(act_x.sum())
        e_b = np.eye(nx)[act_x]
        kkt = np.zeros((nx + na + nb, nx + na + nb))
        kkt[:nx, :nx] = h
        kkt[:nx, nx:nx + na] = jac[act_g].T
        kkt[:nx, nx + na:] = e_b.T
        kkt[nx:nx + na, :nx] = jac[act_g]
        kkt[nx + na:, :nx] = e_b
        bg = np.zeros((g.size, nq))
        bx = np.zeros((nx, nq))
        if bound_rates is not None and bound_rates.lbg.size:
            r = bound_rates
            bg = np.where(at_up_g[:, None], r.ubg, r.lbg)
            bx = np.where(at_up_x[:, None], r.ubx, r.lbx)
        rhs = -np.vstack([lxq, gq[act_g] - bg[act_g], -bx[act_x]])
        dx = np.linalg.lstsq(kkt, rhs, rcond=None)[0][:nx]
        return (dx, ox, oq) if outputs else dx
