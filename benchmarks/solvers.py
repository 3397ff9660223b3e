"""Solver benchmark: per solver, median and 90th-percentile time per QSS point and the ratio
of the median against IPOPT measured in the same run, warm and cold.

Run:  python benchmarks/solvers.py [--quick | --holdout] [--solvers ipopt,sqp-osqp,sqp-proxqp]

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
from sbtv.study.compare import collect_points, compare  # noqa: E402

HOLDOUT_GRID = {"modes": ["sbw", "sbtv", "combined"], "speeds_kph": [30.0, 75.0, 130.0],
                "mu": [0.66]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--holdout", action="store_true")
    ap.add_argument("--solvers", default=",".join(available_solvers()))
    args = ap.parse_args()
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


if __name__ == "__main__":
    main()
