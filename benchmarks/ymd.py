"""Yaw-moment-diagram benchmark: time per diagram point and per diagram, against the time a
time-simulated point of the same model would need.

Run:  python benchmarks/ymd.py [--grid 15] [--modes sbw,sbtv,combined] [--speeds 50,100]
      [--solver ipopt]

Each diagram: the default vehicle at the speed, mu = 1, a ``--grid`` x ``--grid`` grid of
body slip angles (-8..8 deg) and steering inputs (road-wheel angle -4..4 deg, or the front
torque difference -1500..1500 N m in SbTV), with its trims, limit, derivatives and control
authority, as ``sbtv.yaw_moment_diagram`` computes it (compiled once beforehand, so the
figures are warm). Printed per diagram: wall and CPU time, points solved (grid and the
rest), CPU per point, failed grid points.

The reference is a time-simulated point (TUMFTM's YawMomentDiagrams holds each grid point
with a controller in a time simulation until it settles): the fewest explicit steps the
same model allows, ``n = T_settle / dt`` with ``T_settle = 4 / sigma_min`` (four time
constants of the slowest decaying mode of the straight-running point's linearised motion,
eigenvalues of :mod:`sbtv.model.stability`, tyre lag included, |Re| > 1e-3 1/s) and
``dt = min 2 |Re lambda| / |lambda|^2`` (the explicit Euler stability limit, |1 + lambda dt|
< 1, of the most restrictive mode: a lightly damped one, the wheel hop), each
step one call of the compiled linearisation Function (the residual's Jacobians, which hold
the mass matrix an explicit step of the descriptor system must solve with): a lower bound,
since RK4 needs four evaluations a step and a factorisation, and a controller needs the
settling of its own loop on top. The goal (issue #29) is >= 100x per grid point.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

import sbtv  # noqa: E402
from sbtv.api import get_problem  # noqa: E402
from sbtv.problem.ymd import YMDSettings  # noqa: E402

DEG = np.pi / 180
EIG_TOL = 1e-3
"""|Re lambda| below this (1/s) is a neutral mode (no settling to wait for)."""


def cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def reference_point_time(veh, mode: str, kph: float) -> tuple[float, float, int]:
    """(seconds a time-simulated point needs, seconds per step, steps): module docstring."""
    from sbtv.model.stability import analyser_for
    from sbtv.problem.envelope import EnvelopeComputer, EnvelopeSettings
    from sbtv.solvers.jit import compiled

    prob = get_problem(veh, architecture=mode)
    v = kph / 3.6
    comp = EnvelopeComputer(prob, veh, mode, v, 1.0, "off", EnvelopeSettings(stability=False))
    eq = comp.solve_straight(0.0, None, "equilibrium", brake_free=False)
    x, u = prob.model.embed(eq.state, eq.inputs)
    an = analyser_for(prob.model, compiled)
    st = an.analyse(x, u, v, 1.0, veh, "held")
    lam = st.eigenvalues
    lam = lam[np.abs(lam.real) > EIG_TOL]
    # explicit Euler is stable where |1 + lambda dt| < 1: dt < 2 |Re lambda| / |lambda|^2
    t_settle = 4.0 / float(np.abs(lam.real).min())
    dt = float(np.min(2.0 * np.abs(lam.real) / np.abs(lam) ** 2))
    n = int(np.ceil(t_settle / dt))
    reps = 200
    an.linearise_all(x, u, v, 1.0, veh)
    t0 = time.perf_counter()
    for _ in range(reps):
        an.linearise_all(x, u, v, 1.0, veh)
    step = (time.perf_counter() - t0) / reps
    return n * step, step, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", type=int, default=15)
    ap.add_argument("--modes", default="sbw,sbtv,combined")
    ap.add_argument("--speeds", default="50,100")
    ap.add_argument("--solver", default="ipopt")
    a = ap.parse_args()
    veh = sbtv.load_vehicle("x5_e70_sbtv")
    betas = tuple(np.linspace(-8, 8, a.grid) * DEG)
    # warm: compile (or load) every problem first, outside the timing
    for mode in a.modes.split(","):
        sbtv.yaw_moment_diagram(veh, mode, settings=YMDSettings(
            betas=(0.0, DEG), steers=(0.0, 100.0) if mode == "sbtv" else (0.0, DEG),
            solver=a.solver, authority=False))
    print(f"{'diagram':<22}{'wall s':>8}{'cpu s':>8}{'points':>8}{'grid':>6}{'failed':>8}"
          f"{'ms/pt':>8}{'ref ms/pt':>11}{'steps':>8}{'ratio':>8}")
    totals = []
    for kph in (float(s) for s in a.speeds.split(",")):
        for mode in a.modes.split(","):
            steers = tuple(np.linspace(-1500, 1500, a.grid)) if mode == "sbtv" else \
                tuple(np.linspace(-4, 4, a.grid) * DEG)
            st = YMDSettings(betas=betas, steers=steers, solver=a.solver)
            c0, w0 = cpu(), time.perf_counter()
            d = sbtv.yaw_moment_diagram(veh, mode, speed_kph=kph, settings=st)
            wall, used = time.perf_counter() - w0, cpu() - c0
            n_pts = len(d.points)
            ref, step, n = reference_point_time(veh, mode, kph)
            per = used / n_pts
            totals.append((wall, used, n_pts, d.n_failed, ref / per))
            print(f"{mode + f' {kph:.0f} km/h':<22}{wall:8.2f}{used:8.2f}{n_pts:8d}"
                  f"{len(d.grid):6d}{d.n_failed:8d}{per * 1e3:8.2f}{ref * 1e3:11.1f}{n:8d}"
                  f"{ref / per:8.0f}")
    wall = sum(t[0] for t in totals)
    used = sum(t[1] for t in totals)
    pts = sum(t[2] for t in totals)
    print(f"{'all':<22}{wall:8.2f}{used:8.2f}{pts:8d}{'':6}{sum(t[3] for t in totals):8d}"
          f"{used / pts * 1e3:8.2f}{'':11}{'':8}{min(t[4] for t in totals):8.0f} (least)")
    print("goal: ratio >= 100 (a time-simulated point of the same model over a QSS one)")


if __name__ == "__main__":
    main()
