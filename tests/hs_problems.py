"""Hock-Schittkowski test problems with published optima (Hock & Schittkowski 1981;
Schittkowski, "More test examples for nonlinear programming codes", 1987), plus a few
degenerate problems and the Maratos example (Nocedal & Wright, Example 15.4)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from sbtv.solvers import INF, NLP


@dataclass
class RefProblem:
    name: str
    nlp: NLP
    x0: np.ndarray
    f_opt: float
    x_opt: np.ndarray | None = None


def _make(name, n, f_fn, cons, x0, f_opt, x_opt=None, lbx=None, ubx=None):
    x = ca.SX.sym("x", n)
    f = f_fn(x)
    g, lbg, ubg = [], [], []
    for kind, fn in cons:
        g.append(fn(x))
        lbg.append(0.0)
        ubg.append(0.0 if kind == "eq" else INF)   # "ge": fn(x) >= 0
    nlp = NLP(x=x, p=ca.SX(0, 1), f=f, g=ca.vertcat(*g) if g else ca.SX(0, 1),
              lbx=np.full(n, -INF) if lbx is None else np.asarray(lbx, float),
              ubx=np.full(n, INF) if ubx is None else np.asarray(ubx, float),
              lbg=np.array(lbg), ubg=np.array(ubg), name=name)
    return RefProblem(name, nlp, np.asarray(x0, float), f_opt,
                       None if x_opt is None else np.asarray(x_opt, float))


S2 = math.sqrt(2.0)


def hs_problems() -> list[RefProblem]:
    P = []
    P.append(_make("hs006", 2, lambda x: (1 - x[0]) ** 2,
                   [("eq", lambda x: 10 * (x[1] - x[0] ** 2))], [-1.2, 1.0], 0.0, [1, 1]))
    P.append(_make("hs007", 2, lambda x: ca.log(1 + x[0] ** 2) - x[1],
                   [("eq", lambda x: (1 + x[0] ** 2) ** 2 + x[1] ** 2 - 4)], [2.0, 2.0],
                   -math.sqrt(3), [0, math.sqrt(3)]))
    P.append(_make("hs014", 2, lambda x: (x[0] - 2) ** 2 + (x[1] - 1) ** 2,
                   [("eq", lambda x: x[0] - 2 * x[1] + 1),
                    ("ge", lambda x: -x[0] ** 2 / 4 - x[1] ** 2 + 1)], [2.0, 2.0],
                   9 - 23 * math.sqrt(7) / 8,
                   [0.5 * (math.sqrt(7) - 1), 0.25 * (math.sqrt(7) + 1)]))
    P.append(_make("hs021", 2, lambda x: 0.01 * x[0] ** 2 + x[1] ** 2 - 100,
                   [("ge", lambda x: 10 * x[0] - x[1] - 10)], [-1.0, -1.0], -99.96, [2, 0],
                   lbx=[2, -50], ubx=[50, 50]))
    P.append(_make("hs026", 3, lambda x: (x[0] - x[1]) ** 2 + (x[1] - x[2]) ** 4,
                   [("eq", lambda x: (1 + x[1] ** 2) * x[0] + x[2] ** 4 - 3)], [-2.6, 2.0, 2.0],
                   0.0))
    P.append(_make("hs035", 3, lambda x: 9 - 8 * x[0] - 6 * x[1] - 4 * x[2] + 2 * x[0] ** 2
                   + 2 * x[1] ** 2 + x[2] ** 2 + 2 * x[0] * x[1] + 2 * x[0] * x[2],
                   [("ge", lambda x: 3 - x[0] - x[1] - 2 * x[2])], [0.5, 0.5, 0.5], 1 / 9,
                   [4 / 3, 7 / 9, 4 / 9], lbx=[0, 0, 0]))
    P.append(_make("hs039", 4, lambda x: -x[0],
                   [("eq", lambda x: x[1] - x[0] ** 3 - x[2] ** 2),
                    ("eq", lambda x: x[0] ** 2 - x[1] - x[3] ** 2)], [2.0] * 4, -1.0,
                   [1, 1, 0, 0]))
    P.append(_make("hs040", 4, lambda x: -x[0] * x[1] * x[2] * x[3],
                   [("eq", lambda x: x[0] ** 3 + x[1] ** 2 - 1),
                    ("eq", lambda x: x[0] ** 2 * x[3] - x[2]),
                    ("eq", lambda x: x[3] ** 2 - x[1])], [0.8] * 4, -0.25,
                   [2 ** (-1 / 3), 2 ** (-1 / 2), 2 ** (-11 / 12), 2 ** (-1 / 4)]))
    P.append(_make("hs043", 4, lambda x: x[0] ** 2 + x[1] ** 2 + 2 * x[2] ** 2 + x[3] ** 2
                   - 5 * x[0] - 5 * x[1] - 21 * x[2] + 7 * x[3],
                   [("ge", lambda x: 8 - x[0] ** 2 - x[1] ** 2 - x[2] ** 2 - x[3] ** 2 - x[0]
                     + x[1] - x[2] + x[3]),
                    ("ge", lambda x: 10 - x[0] ** 2 - 2 * x[1] ** 2 - x[2] ** 2 - 2 * x[3] ** 2
                     + x[0] + x[3]),
                    ("ge", lambda x: 5 - 2 * x[0] ** 2 - x[1] ** 2 - x[2] ** 2 - 2 * x[0] + x[1]
                     + x[3])], [0.0] * 4, -44.0, [0, 1, 2, -1]))
    P.append(_make("hs071", 4, lambda x: x[0] * x[3] * (x[0] + x[1] + x[2]) + x[2],
                   [("ge", lambda x: x[0] * x[1] * x[2] * x[3] - 25),
                    ("eq", lambda x: x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + x[3] ** 2 - 40)],
                   [1.0, 5.0, 5.0, 1.0], 17.0140173, [1.0, 4.7429996, 3.8211499, 1.3794082],
                   lbx=[1] * 4, ubx=[5] * 4))
    P.append(_make("hs076", 4, lambda x: x[0] ** 2 + 0.5 * x[1] ** 2 + x[2] ** 2
                   + 0.5 * x[3] ** 2 - x[0] * x[2] + x[2] * x[3] - x[0] - 3 * x[1] + x[2] - x[3],
                   [("ge", lambda x: 5 - x[0] - 2 * x[1] - x[2] - x[3]),
                    ("ge", lambda x: 4 - 3 * x[0] - x[1] - 2 * x[2] + x[3]),
                    ("ge", lambda x: x[1] + 4 * x[2] - 1.5)], [0.5] * 4, -4.681818181,
                   [0.2727273, 2.090909, 0.0, 0.5454545], lbx=[0] * 4))
    P.append(_make("hs077", 5, lambda x: (x[0] - 1) ** 2 + (x[0] - x[1]) ** 2 + (x[2] - 1) ** 2
                   + (x[3] - 1) ** 4 + (x[4] - 1) ** 6,
                   [("eq", lambda x: x[0] ** 2 * x[3] + ca.sin(x[3] - x[4]) - 2 * S2),
                    ("eq", lambda x: x[1] + x[2] ** 4 * x[3] ** 2 - 8 - S2)], [2.0] * 5,
                   0.24150513, [1.166172, 1.182111, 1.380257, 1.506036, 0.6109203]))
    P.append(_make("hs079", 5, lambda x: (x[0] - 1) ** 2 + (x[0] - x[1]) ** 2 + (x[1] - x[2]) ** 2
                   + (x[2] - x[3]) ** 4 + (x[3] - x[4]) ** 4,
                   [("eq", lambda x: x[0] + x[1] ** 2 + x[2] ** 3 - 2 - 3 * S2),
                    ("eq", lambda x: x[1] - x[2] ** 2 + x[3] + 2 - 2 * S2),
                    ("eq", lambda x: x[0] * x[4] - 2)], [2.0] * 5, 0.0787768209,
                   [1.191127, 1.362603, 1.472818, 1.635017, 1.679081]))
    P.append(_make("hs100", 7, lambda x: (x[0] - 10) ** 2 + 5 * (x[1] - 12) ** 2 + x[2] ** 4
                   + 3 * (x[3] - 11) ** 2 + 10 * x[4] ** 6 + 7 * x[5] ** 2 + x[6] ** 4
                   - 4 * x[5] * x[6] - 10 * x[5] - 8 * x[6],
                   [("ge", lambda x: 127 - 2 * x[0] ** 2 - 3 * x[1] ** 4 - x[2] - 4 * x[3] ** 2
                     - 5 * x[4]),
                    ("ge", lambda x: 282 - 7 * x[0] - 3 * x[1] - 10 * x[2] ** 2 - x[3] + x[4]),
                    ("ge", lambda x: 196 - 23 * x[0] - x[1] ** 2 - 6 * x[5] ** 2 + 8 * x[6]),
                    ("ge", lambda x: -4 * x[0] ** 2 - x[1] ** 2 + 3 * x[0] * x[1] - 2 * x[2] ** 2
                     - 5 * x[5] + 11 * x[6])], [1, 2, 0, 4, 0, 1, 1], 680.6300573,
                   [2.330499, 1.951372, -0.4775414, 4.365726, -0.6244870, 1.038131, 1.594227]))
    # degenerate: a duplicated constraint (LICQ fails), and a weakly active bound
    P.append(_make("dup_constraint", 2, lambda x: x[0] ** 2 + x[1] ** 2,
                   [("ge", lambda x: x[0] + x[1] - 1), ("ge", lambda x: 2 * x[0] + 2 * x[1] - 2)],
                   [3.0, -1.0], 0.5, [0.5, 0.5]))
    P.append(_make("weakly_active", 2, lambda x: x[0] ** 2 + (x[1] - 1) ** 2,
                   [("ge", lambda x: x[0])], [1.0, 0.0], 0.0, [0, 1]))
    P.append(_make("redundant_equalities", 3, lambda x: (x[0] - 1) ** 2 + (x[1] - 2) ** 2
                   + x[2] ** 2,
                   [("eq", lambda x: x[0] + x[1] + x[2] - 6),
                    ("eq", lambda x: 2 * x[0] + 2 * x[1] + 2 * x[2] - 12)], [0.0, 0.0, 0.0],
                   3.0, [2, 3, 1]))
    return P


def maratos() -> RefProblem:
    """N&W Example 15.4: min 2(x1^2 + x2^2 - 1) - x1 s.t. x1^2 + x2^2 = 1, x* = (1, 0)."""
    return _make("maratos", 2, lambda x: 2 * (x[0] ** 2 + x[1] ** 2 - 1) - x[0],
                 [("eq", lambda x: x[0] ** 2 + x[1] ** 2 - 1)],
                 [math.cos(0.3), math.sin(0.3)], -1.0, [1.0, 0.0])
