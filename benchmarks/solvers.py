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

``--stress N --seeds S1,S2,...``: the stress benchmark on several seeded sets, each printed
as above, then the spread over the seeds per solver and regime: the smallest, median and
largest share solved and the failures summed (a share from one seed hides how much it moves
with the draw; choose seeds after any tuning).

``--stress N --seed S --lean-ab``: the same points by ``sqp-daqp`` with its compiled lean
path (``sbtv/solvers/sqp/lean.py``) and by the Python SQP alone (``SBTV_SQP_LEAN=0``), two
interleaved rounds, the best time kept: the share solved by each, the points where the two
differ in success or, both solved, in the optimal objective (by more than 1e-6 relative),
the points with the same objective at another solution (a flat optimum set: redundant
actuators), the summed solve times and their ratio, and the lean path's hand-overs.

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
    ap.add_argument("--seeds", help="with --stress: comma-separated seeds, and their spread")
    ap.add_argument("--lean-ab", action="store_true",
                    help="with --stress: sqp-daqp with its compiled lean path against the "
                    "Python SQP alone (SBTV_SQP_LEAN=0) on the same points, interleaved")
    args = ap.parse_args()
    if args.stress and args.lean_ab:
        lean_ab(args.stress, args.seed)
        return
    if args.stress and args.seeds:
        spread(args.stress, [int(v) for v in args.seeds.split(",")], args.solvers.split(","))
        return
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


def lean_ab(n: int, seed: int, rounds: int = 2) -> None:
    """The lean path's A/B on a stress set: per regime, success of each, points where they
    differ (success, or scaled x by more than 1e-6 where both succeed), summed time and
    its ratio, the lean path's hand-overs; ``rounds`` interleaved, the best time kept."""
    import os

    import numpy as np

    from sbtv.solvers.sqp import lean

    points, prob, _ = collect_stress_points(n, seed)
    best: dict[str, list[dict]] = {}
    stats = {}
    for _ in range(rounds):
        for tag, flag in (("lean", "1"), ("python", "0")):
            os.environ["SBTV_SQP_LEAN"] = flag
            lean.reset_stats()
            rows = compare(points, prob, ["sqp-daqp"], progress=False, seed=seed,
                           keep_x=True)
            stats[tag] = dict(lean.STATS)
            if tag not in best:
                best[tag] = rows
            else:
                for a, b in zip(best[tag], rows, strict=True):
                    a["time"] = min(a["time"], b["time"])
    os.environ.pop("SBTV_SQP_LEAN", None)
    print(f"lean A/B: {len(points)} stress points (seed {seed}), sqp-daqp, best of {rounds}")
    print(f"{'regime':<6} {'lean ok':>8} {'python ok':>10} {'ok differs':>11} "
          f"{'f differs':>10} {'x differs':>10} {'lean s':>8} {'python s':>9} {'ratio':>6}")
    notes = []
    for regime in ("warm", "cold"):
        a = [r for r in best["lean"] if r["regime"] == regime]
        b = [r for r in best["python"] if r["regime"] == regime]
        ok_diff = f_diff = x_diff = 0
        for ra, rb in zip(a, b, strict=True):
            if ra["success"] != rb["success"]:
                ok_diff += 1
                notes.append(f"  {regime} {ra['point_id']} {ra['kind']} {ra['mode']}: lean "
                             f"{ra['reason'] or 'ok'}; python {rb['reason'] or 'ok'}")
            elif ra["success"]:
                fa, fb = ra["objective"], rb["objective"]
                if abs(fa - fb) > 1e-6 * max(1.0, abs(fb)):
                    f_diff += 1
                    notes.append(f"  {regime} {ra['point_id']} {ra['kind']} {ra['mode']}: "
                                 f"objective {fa:.8g} against {fb:.8g}")
                elif np.abs(np.asarray(ra["x"]) - np.asarray(rb["x"])).max() > 1e-6:
                    x_diff += 1  # the same optimum value at another point of a flat set
        ta, tb = sum(r["time"] for r in a), sum(r["time"] for r in b)
        print(f"{regime:<6} {100 * np.mean([r['success'] for r in a]):7.1f}% "
              f"{100 * np.mean([r['success'] for r in b]):9.1f}% {ok_diff:11d} {f_diff:10d} "
              f"{x_diff:10d} {ta:8.3f} {tb:9.3f} {ta / tb:6.2f}")
    for line in notes:
        print(line)
    print(f"lean path (last round): {stats['lean']['lean']} finished in C, "
          f"{stats['lean']['fallback']} handed to the Python SQP")


def spread(n: int, seeds: list[int], solvers: list[str]) -> None:
    """The stress benchmark on each of ``seeds``, then the spread of the shares solved."""
    import numpy as np

    shares: dict[tuple[str, str], list[float]] = {}
    failed: dict[tuple[str, str], int] = {}
    for seed in seeds:
        for key, (share, fails) in stress(n, seed, solvers).items():
            shares.setdefault(key, []).append(share)
            failed[key] = failed.get(key, 0) + fails
        print()
    print(f"spread over seeds {seeds} ({n} points each):")
    print(f"{'solver':<18} {'regime':<6} {'min':>7} {'median':>7} {'max':>7} {'failed':>7}")
    for (solver, regime), v in shares.items():
        print(f"{solver:<18} {regime:<6} {100 * min(v):6.1f}% {100 * np.median(v):6.1f}% "
              f"{100 * max(v):6.1f}% {failed[solver, regime]:7d}")


def stress(n: int, seed: int, solvers: list[str]) -> dict[tuple[str, str], tuple[float, int]]:
    """The stress benchmark (module docstring); returns (share solved, failures) per
    (solver, regime)."""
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
    out: dict[tuple[str, str], tuple[float, int]] = {}
    for solver in solvers:
        for regime in ("warm", "cold"):
            sel = [r for r in rows if r["solver"] == solver and r["regime"] == regime]
            t = np.array([r["time"] for r in sel], float)
            ok = np.array([r["success"] for r in sel])
            false_ok = sum(r["status"] == "optimal" and not r["success"] for r in sel)
            med = float(np.nanmedian(t))
            out[solver, regime] = (float(ok.mean()), int((~ok).sum()))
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
    return out


if __name__ == "__main__":
    main()
