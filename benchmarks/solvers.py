"""Solver benchmark: per solver, median and 90th-percentile time per QSS point and the ratio
of the median against IPOPT measured in the same run, warm and cold.

Run:  python benchmarks/solvers.py [--quick | --holdout] [--solvers ipopt,sqp-osqp,sqp-proxqp]
      python benchmarks/solvers.py --stress 500 --seed 1

``--stress N --seed S``: a seeded random set of at least N points nobody tuned on
(``sbtv.study.compare.collect_stress_points``: random modes, speeds 20-180 km/h, mu 0.2-1.2,
every slip preset including ``off``, and +-20 % on kingpin offset, caster trail, total mass,
CoG height, spring and anti-roll-bar rates). Per solver and regime it prints the share
solved, the false successes (status optimal but failing the KKT or objective check), the
median, p90 and largest time and the largest time over the median (goals: >= 99.5 %
solved, no false success, no solve above 20x the median).

The point set and the success rule are those of ``sbtv solvers compare``
(sbtv/study/compare.py): all points of the default vehicle's SbW, SbTV and combined
envelopes at 50 and 100 km/h, mu = 1.0 and 0.33 (``--quick``: SbW and SbTV at 50 km/h, mu = 1).
The SQP's constants were tuned on those points; ``--holdout`` measures on points it was never
tuned on: the three modes at 30, 75 and 130 km/h, mu = 0.66.
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

from sbtv.solvers import available_solvers  # noqa: E402
from sbtv.store.comparison import summary  # noqa: E402
from sbtv.study.compare import (  # noqa: E402
    collect_points,
    collect_stress_points,
    compare,
)

HOLDOUT_GRID = {"modes": ["sbw", "sbtv", "combined"], "speeds_kph": [30.0, 75.0, 130.0],
                "mu": [0.66]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--holdout", action="store_true")
    ap.add_argument("--solvers", default=",".join(available_solvers()))
    ap.add_argument("--stress", type=int, metavar="N", help="a random stress set of N points")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    if args.stress:
        stress(args.stress, args.seed, args.solvers.split(","))
        return
    grid = {"modes": ["sbw", "sbtv"], "speeds_kph": [50.0], "mu": [1.0]} if args.quick else None
    if args.holdout:
        grid = HOLDOUT_GRID
    points, prob = collect_points(grid, quick=args.quick)
    rows = compare(points, prob, args.solvers.split(","), progress=False)
    print(f"{len(points)} QSS points")
    print(f"{'solver':<18} {'regime':<6} {'solved':>10} {'median [ms]':>12} {'p90 [ms]':>9} "
          f"{'median/ipopt':>13}")
    for r in summary(rows):
        print(f"{r['solver']:<18} {r['regime']:<6} {100 * r['success_rate']:9.1f}% "
              f"{1e3 * r['median_time']:12.2f} {1e3 * r['p90_time']:9.2f} "
              f"{r['median_ratio_vs_ipopt']:13.2f}")


def stress(n: int, seed: int, solvers: list[str]) -> None:
    """The stress benchmark (module docstring)."""
    import time

    import numpy as np

    t0 = time.perf_counter()
    points, prob, configs = collect_stress_points(n, seed)
    gen = time.perf_counter() - t0
    rows = compare(points, prob, solvers, progress=False, seed=seed)
    presets = sorted({c["slip_limits"] for c in configs})
    print(f"stress set: {len(points)} points from {len(configs)} random configurations "
          f"(seed {seed}; presets {presets}; generated in {gen:.0f} s)")
    print(f"{'solver':<18} {'regime':<6} {'solved':>8} {'false ok':>9} {'median':>8} "
          f"{'p90':>8} {'max':>8} {'max/med':>8}  [ms]")
    for solver in solvers:
        for regime in ("warm", "cold"):
            sel = [r for r in rows if r["solver"] == solver and r["regime"] == regime]
            t = np.array([r["time"] for r in sel], float)
            ok = np.array([r["success"] for r in sel])
            false_ok = sum(r["status"] == "optimal" and not r["success"] for r in sel)
            med = float(np.nanmedian(t))
            print(f"{solver:<18} {regime:<6} {100 * ok.mean():7.1f}% {false_ok:9d} "
                  f"{1e3 * med:8.2f} {1e3 * np.nanpercentile(t, 90):8.2f} "
                  f"{1e3 * np.nanmax(t):8.2f} {np.nanmax(t) / med:8.1f}")
    fails = [r for r in rows if not r["success"]]
    if fails:
        print("failures:")
        for r in fails[:40]:
            print(f"  {r['solver']:<14} {r['regime']:<5} {r['point_id']:<14} {r['kind']:<9} "
                  f"{r['mode']:<8} {r['speed_kph']:5.0f} km/h mu {r['mu']:.2f}: {r['reason']}"
                  [:150])


if __name__ == "__main__":
    main()
