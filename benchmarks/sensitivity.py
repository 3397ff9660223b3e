"""Sensitivity benchmark: exact 5-parameter sensitivity of PI, PI_acc, a_y,max (envelope
theorem, from one solved envelope) against central finite differences (10 extra
envelopes), as a time ratio measured in the same process; and the wall time of the thesis'
table 8-1 optimisation (SbTV PI_acc over wheel_x_offset and spacer_width) with SLSQP on the
exact gradient against derivative-free Nelder-Mead.

Run:  python benchmarks/sensitivity.py [--mode sbtv] [--no-optimisation]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import sbtv  # noqa: E402
from sbtv.api import get_problem  # noqa: E402
from sbtv.problem.sensitivity import envelope_gradients  # noqa: E402

PARAMS = {"front.kingpin.caster_trail": 1e-3, "front.kingpin.kingpin_offset": 1e-3,
          "front.spacer_width": 1e-3, "front.anti_roll_bar_rate": 500.0,
          "rear.anti_roll_bar_rate": 500.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--mode", default="sbtv")
    ap.add_argument("--no-optimisation", action="store_true")
    args = ap.parse_args()
    veh = sbtv.default_vehicle()
    prob = get_problem(veh)
    sbtv.envelope(veh, mode=args.mode)  # warm-up: IPOPT instance creation
    t0 = time.perf_counter()
    env = sbtv.envelope(veh, mode=args.mode)
    t_env = time.perf_counter() - t0
    t0 = time.perf_counter()
    ex = envelope_gradients(prob, env, list(PARAMS))
    t_exact = time.perf_counter() - t0
    t0 = time.perf_counter()
    fd = {}
    for name, h in PARAMS.items():
        p0 = veh.get(name)
        lo = max(p0 - h, 0.0)
        ep = sbtv.envelope(veh, mode=args.mode, overrides={name: p0 + h})
        em = sbtv.envelope(veh, mode=args.mode, overrides={name: lo})
        fd[name] = (ep.pi - em.pi) / (p0 + h - lo)
    t_fd = time.perf_counter() - t0
    print(f"mode {args.mode}: base envelope {t_env:.3f} s ({len(env.points)} points)")
    print(f"exact, 5 parameters: {1e3 * t_exact:.1f} ms after the base envelope")
    print(f"finite differences, 10 extra envelopes: {t_fd:.2f} s")
    print(f"ratio FD / exact: {t_fd / t_exact:.0f}x; incl. the base envelope: "
          f"{(t_env + t_fd) / (t_env + t_exact):.1f}x")
    print(f"{'parameter':<32} {'dPI/dp exact':>14} {'dPI/dp FD':>12}")
    for name in PARAMS:
        print(f"{name:<32} {ex[name]['pi']:14.5g} {fd[name]:12.5g}")
    if args.no_optimisation:
        return
    from sbtv.study.optimise import OptimisationSpec, optimise

    print("table 8-1 optimisation (SbTV PI_acc, 50 km/h):")
    for method in ("slsqp", "nelder-mead"):
        spec = OptimisationSpec(name=method, objective="pi_acc", method=method,
                                parameters={"front.wheel_x_offset": (-0.03, 0.03),
                                            "front.spacer_width": (0.0, 0.1)},
                                max_iterations=30, envelope={"n_initial": 9, "max_points": 19})
        t0 = time.perf_counter()
        res = optimise(spec, veh)
        wall = time.perf_counter() - t0
        print(f"  {method:<12} {wall:6.1f} s, {len(res.evaluations):3d} envelopes, "
              f"PI_acc {res.initial_value:.3f} -> {res.value:.3f} at "
              + ", ".join(f"{k}={1e3 * v:.1f} mm" for k, v in res.optimum.items()))


if __name__ == "__main__":
    main()
