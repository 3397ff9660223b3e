"""``sbtv solvers list|compare``: the registered NLP solvers and their comparison."""

from __future__ import annotations

import argparse
from typing import Any


def cmd_solvers_list(args: argparse.Namespace) -> int:
    """List the registered NLP solvers."""
    from sbtv.solvers import available_solvers

    for name in available_solvers():
        print(name)
    return 0


def cmd_solvers_compare(args: argparse.Namespace) -> int:
    """Solve the QSS point set with every solver, warm and cold; write HDF5; print summary."""
    from sbtv.solvers import available_solvers
    from sbtv.store.comparison import summary
    from sbtv.study.compare import collect_points, compare, write_comparison

    solvers = args.solvers.split(",") if args.solvers else available_solvers()
    unknown = set(solvers) - set(available_solvers())
    if unknown:
        from sbtv.errors import ConfigError

        raise ConfigError("<command line>", "--solvers", f"names from {available_solvers()}",
                          sorted(unknown))
    grid: dict[str, list[Any]] | None = None
    if args.quick:
        grid = {"modes": ["sbw", "sbtv"], "speeds_kph": [50.0], "mu": [1.0]}
    points, prob = collect_points(grid, quick=args.quick)
    print(f"{len(points)} QSS points x {len(solvers)} solvers x 2 regimes")
    rows = compare(points, prob, solvers, progress=not args.quiet)
    write_comparison(args.out, rows, {"solvers": solvers, "points": len(points),
                                      "quick": args.quick})
    print(f"{'solver':<18} {'regime':<5} {'solved':>9} {'rate':>7} {'sgm [ms]':>9} "
          f"{'median':>8} {'p90':>8} {'vs ipopt':>8} {'iters':>6}")
    for r in summary(rows):
        print(f"{r['solver']:<18} {r['regime']:<5} {r['solved']:>4}/{r['points']:<4} "
              f"{100 * r['success_rate']:6.1f}% {1e3 * r['sgm_time']:9.2f} "
              f"{1e3 * r['median_time']:8.2f} {1e3 * r['p90_time']:8.2f} "
              f"{r['median_ratio_vs_ipopt']:8.2f} {r['median_iterations']:6.0f}")
    print(f"written to {args.out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``solvers list`` and ``solvers compare``."""
    sol = sub.add_parser("solvers", help="list NLP solvers; compare them on QSS points")
    ssub = sol.add_subparsers(dest="solvers_command")
    sl = ssub.add_parser("list", help="registered NLP solvers")
    sl.set_defaults(func=cmd_solvers_list)
    sc = ssub.add_parser("compare", help="robustness/speed comparison on the QSS point set")
    sc.add_argument("--out", default="results/solvers.h5",
                    help="the comparison's results file (HDF5; `sbtv report` reads it)")
    sc.add_argument("--solvers", help="comma-separated subset (default: all registered)")
    sc.add_argument("--quick", action="store_true",
                    help="SbW and SbTV at 50 km/h, mu = 1, small envelopes only")
    sc.add_argument("--quiet", action="store_true")
    sc.set_defaults(func=cmd_solvers_compare)
