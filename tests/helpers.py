"""Shared test helpers: study files, square equilibrium solves of the QSS model (scipy +
CasADi Jacobian), the mirror image of a QSS point."""

from __future__ import annotations

import textwrap
from collections.abc import Callable
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.optimize as so

from sbtv.model.vehicle import INPUT_NAMES, STATE_NAMES, QSSModel


def write_study(directory: Path, text: str, name: str = "s.toml") -> Path:
    """Write a (dedented) study file into ``directory``; its path."""
    p = directory / name
    p.write_text(textwrap.dedent(text))
    return p


def refused_study(directory: Path, text: str, *fragments: str) -> str:
    """Write the study ``text`` into ``directory`` and assert that loading it is refused with
    a ConfigError naming the file and every one of ``fragments``; the message."""
    import pytest

    from sbtv.errors import ConfigError
    from sbtv.study import load_study

    p = write_study(directory, text)
    with pytest.raises(ConfigError) as exc:
        load_study(p)
    msg = str(exc.value)
    assert str(p) in msg
    for f in fragments:
        assert f in msg, msg
    return msg


def run_small_study(directory: Path, text: str, name: str) -> Path:
    """Write the study ``text`` as ``<name>.toml`` in ``directory`` and compute it serially
    into ``<name>.h5``; the results file."""
    from sbtv.study import load_study
    from sbtv.study.runner import run_study

    out = directory / f"{name}.h5"
    run_study(load_study(write_study(directory, text, f"{name}.toml")), out,
              executor="serial", quiet=True)
    return out


def solve_steady(model: QSSModel, speed: float, fixed: dict[str, float],
                 extra: Callable[[dict, dict], list] | None = None,
                 x0: np.ndarray | None = None, mu: float = 1.0,
                 p: np.ndarray | None = None, steps: int = 8) -> tuple[np.ndarray, dict, dict]:
    """Like :func:`solve_square`, reaching a fixed rack position by continuation from 0."""
    rack = fixed.get("rack", 0.0)
    z = x0
    for k in range(1, steps + 1):
        f = dict(fixed)
        if "rack" in fixed:
            f["rack"] = rack * k / steps
        z, res, out = solve_square(model, speed, f, extra, z, mu, p)
    return z, res, out


def solve_square(model: QSSModel, speed: float, fixed: dict[str, float],
                 extra: Callable[[dict, dict], list] | None = None,
                 x0: np.ndarray | None = None, mu: float = 1.0,
                 p: np.ndarray | None = None) -> tuple[np.ndarray, dict, dict]:
    """Solve residual = 0 (+ extra equations) for every state/input not in ``fixed``.

    Returns the full [state, input] vector and the residual and output dicts.
    """
    names = STATE_NAMES + INPUT_NAMES
    z = ca.SX.sym("z", len(names))
    pv = model.param_vector(model.template) if p is None else p
    r, o = model.function(z[: len(STATE_NAMES)], z[len(STATE_NAMES):], [speed, mu], pv)
    outs = {n: o[k] for k, n in enumerate(model.output_names)}
    ins = {n: z[k] for k, n in enumerate(names)}
    eqs = [r] + (extra(ins, outs) if extra else [])
    free = [k for k, n in enumerate(names) if n not in fixed]
    zf = ca.SX.sym("zf", len(free))
    full = ca.SX(len(names), 1)
    fi = 0
    for k, n in enumerate(names):
        if n in fixed:
            full[k] = fixed[n]
        else:
            full[k] = zf[fi]
            fi += 1
    g = ca.substitute(ca.vertcat(*eqs), z, full)
    assert g.numel() == len(free), (g.numel(), len(free))
    fun = ca.Function("f", [zf], [g, ca.jacobian(g, zf)])
    start = np.zeros(len(names))
    start[: len(STATE_NAMES)] = (model.design_state(speed, model.template) if x0 is None
                                 else x0[: len(STATE_NAMES)])
    if x0 is not None:
        start[len(STATE_NAMES):] = x0[len(STATE_NAMES):]
    sol = so.root(lambda v: np.asarray(fun(v)[0]).ravel(), start[free],
                  jac=lambda v: np.asarray(fun(v)[1]), method="hybr", options={"xtol": 1e-12})
    assert sol.success, sol.message
    zfull = start.copy()
    zfull[free] = sol.x
    for n, v in fixed.items():
        zfull[names.index(n)] = v
    res, out = model.evaluate(zfull[: len(STATE_NAMES)], zfull[len(STATE_NAMES):], speed, mu,
                              model.template)
    assert max(abs(v) for v in res.values()) < 1e-6, res
    return zfull, res, out


def mirror_point(model: QSSModel, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The left-right mirror image of a state and inputs of ``model`` (any architecture's
    structure): roll, racks, side slip and yaw rate change sign, left and right travels,
    spins, motors and brakes swap, rack forces change sign."""
    sx = dict(zip(model.state_names, x, strict=True))
    m = dict(sx)
    for k in ("roll", "rack", "rack_rear", "sideslip", "yaw_rate"):
        if k in m:
            m[k] = -sx[k]
    for a, b in (("z1", "z2"), ("z3", "z4"), ("omega1", "omega2"), ("omega3", "omega4")):
        m[a], m[b] = sx[b], sx[a]
    su = dict(zip(model.input_names, u, strict=True))
    n = dict(su)
    for k in ("rack_force", "rack_force_rear"):
        if k in n:
            n[k] = -su[k]
    pairs = [("motor_torque_left", "motor_torque_right"),
             ("motor_torque_left_rear", "motor_torque_right_rear"),
             ("brake_torque1", "brake_torque2"), ("brake_torque3", "brake_torque4")]
    for a, b in pairs:
        if a in n:
            n[a], n[b] = su[b], su[a]
    return (np.array([m[k] for k in model.state_names]),
            np.array([n[k] for k in model.input_names]))


def mirror_residual(r: dict[str, float]) -> dict[str, float]:
    """The residual rows (by name) the mirror image of a point has: the lateral, roll, yaw
    and rack rows change sign, left and right rows swap."""
    m = dict(r)
    for k in ("chassis_y", "chassis_roll", "chassis_yaw", "rack", "rack_rear"):
        if k in m:
            m[k] = -r[k]
    for a, b in (("susp1", "susp2"), ("susp3", "susp4"), ("spin1", "spin2"), ("spin3", "spin4")):
        m[a], m[b] = r[b], r[a]
    return m


def tiny_study(name: str, speeds: str = "50.0", extra: str = "") -> str:
    """A study file of small SbW envelopes (3 initial, at most 8 points, no steering) at
    ``speeds`` (a TOML list's contents, km/h), ``extra`` TOML tables appended: the cheapest
    study that writes real results."""
    return (f'[study]\nname = "{name}"\n{extra}[cases]\nmodes = ["sbw"]\n'
            f"speeds_kph = [{speeds}]\nsteering = false\n"
            "[envelope]\nn_initial = 3\nmax_points = 8\n")
