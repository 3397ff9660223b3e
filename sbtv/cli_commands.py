"""Sub-commands of ``sbtv`` beyond ``vehicle`` (envelope, steering, ...)."""

from __future__ import annotations

import argparse


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="x5_e70_sbtv", help="bundled name or TOML path")
    p.add_argument("--mode", default="sbtv", choices=["sbw", "sbtv", "combined"])
    p.add_argument("--speed", type=float, default=50.0, help="speed in km/h")
    p.add_argument("--mu", type=float, default=1.0, help="road friction coefficient")
    p.add_argument("--slip-limits", default="drivable", help="drivable | tight | off")
    p.add_argument("--solver", default="ipopt", help="NLP solver (see `sbtv solvers list`)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a vehicle parameter (SI units), repeatable")
    p.add_argument("--plot", metavar="PNG", help="write a plot to this file")


def cmd_envelope(args: argparse.Namespace) -> int:
    """Compute one envelope and print its points, border criteria and ratings."""
    import sbtv
    from sbtv.cli import _parse_set

    env = sbtv.envelope(args.vehicle, mode=args.mode, speed_kph=args.speed, mu=args.mu,
                        slip_limits=args.slip_limits, solver=args.solver,
                        overrides=_parse_set(args.set or []),
                        accelerating_only=args.accelerating_only)
    print(f"{env.vehicle_name}  mode={env.mode}  v={args.speed:g} km/h  mu={env.mu:g}  "
          f"slip limits={args.slip_limits}  solver={args.solver}")
    print(f"{'kind':<10} {'a_x':>8} {'a_y':>8} {'dT [Nm]':>9} {'rack[mm]':>9}  "
          f"{'status':<10} {'it':>4}  border criterion")
    for p in sorted(env.points, key=lambda q: q.ax if q.success else (q.ax_target or 0.0)):
        print(f"{p.kind:<10} {p.ax:8.3f} {p.ay:8.3f} {p.torque_difference:9.1f} "
              f"{p.state['rack'] * 1e3:9.2f}  {p.status:<10} {p.iterations:4d}  "
              f"{', '.join(p.border) or '-'}")
    if not env.settings.accelerating_only:
        print(f"PI = {env.pi:.3f} (m/s^2)^2", end="   ")
    print(f"PI_acc = {env.pi_acc:.3f} (m/s^2)^2   a_y,max = {env.ay_max:.3f} m/s^2")
    print(f"{len(env.points)} points, {len(env.failed)} failed"
          + ("" if env.complete else "  (PI covers the converged points only)")
          + f"; wall time {env.wall_time:.2f} s")
    if args.plot:
        env.plot(args.plot)
        print(f"plot written to {args.plot}")
    return 0


def cmd_steering(args: argparse.Namespace) -> int:
    """Compute a steering characteristic and print SI and v_crit."""
    import math

    import sbtv
    from sbtv.cli import _parse_set

    sc = sbtv.steering_characteristic(args.vehicle, mode=args.mode, speed_kph=args.speed,
                                      mu=args.mu, slip_limits=args.slip_limits,
                                      solver=args.solver, n_points=args.points,
                                      overrides=_parse_set(args.set or []))
    from sbtv.problem.steering import NEUTRAL_SI, critical_speed_text

    print(f"steering characteristic: {args.vehicle}, {args.mode}, {args.speed:g} km/h, "
          f"mu = {args.mu:g}, slip limits {args.slip_limits}")
    print(f"{'a_y[m/s^2]':>10} {'rack[mm]':>9} {'af-ar[deg]':>11}  status")
    for p in sc.points:
        print(f"{p.ay:10.3f} {p.state['rack'] * 1e3:9.2f} "
              f"{math.degrees(sc.slip_angle_difference(p)):11.4f}  {p.status}")
    print(f"SI = {sc.steering_index:.5g} rad/(m/s^2) (fit over a_y in "
          f"[{sc.fit_range[0]:.2f}, {sc.fit_range[1]:.2f}] m/s^2, {sc.fit_points} points); "
          f"SI at a_y -> 0 = {sc.steering_index_linear:.5g} rad/(m/s^2)")
    print(f"{sc.word} (neutral band |SI| <= {NEUTRAL_SI:g}); v_crit = "
          f"{critical_speed_text(sc.steering_index, sc.wheelbase)}"
          + (f"; {sc.reason}" if sc.reason else ""))
    if args.plot:
        sc.plot(args.plot)
        print(f"plot written to {args.plot}")
    return 0 if sc.word != "not determined" else 1


def cmd_run(args: argparse.Namespace) -> int:
    """Validate a study, then compute it into one HDF5 file."""
    from pathlib import Path

    from sbtv.study import load_study
    from sbtv.study.schema import MAX_CASES_WITHOUT_CONFIRM

    study = load_study(args.study)
    n = len(study.cases)
    out = Path(args.out) if args.out else Path("results") / f"{study.name}.h5"
    print(f"study {study.name}: {n} cases "
          f"({sum(c.kind == 'grid' for c in study.cases)} grid, "
          f"{sum(c.kind == 'sensitivity' for c in study.cases)} sensitivity) -> {out}")
    if args.dry_run:
        for c in study.cases:
            print(f"  {c.case_id}  {c.kind:<11} {c.label}")
        return 0
    if n > MAX_CASES_WITHOUT_CONFIRM and not args.yes:
        print(f"sbtv: {n} cases is more than {MAX_CASES_WITHOUT_CONFIRM}; check with --dry-run "
              "and confirm with --yes")
        return 2
    from sbtv.study.runner import run_study

    summary = run_study(study, out, executor=args.executor, workers=args.workers,
                        scheduler=args.scheduler, resume=args.resume, overwrite=args.overwrite,
                        quiet=args.quiet)
    print(f"{summary.computed} cases computed, {summary.skipped} already in the file, "
          f"{summary.failed} failed, {summary.warnings} with a rating not determined "
          f"(status 'warning'); {summary.wall_time:.1f} s -> {summary.path}")
    from sbtv.problem.steering import steering_word
    from sbtv.store.hdf5 import open_results

    res = open_results(out)
    print(f"{'case':<40} {'PI':>8} {'PI_acc':>8} {'ay_max':>7} {'SI':>10} {'':<14} "
          f"{'v_crit':>8}  status")
    for c in res.cases.values():
        a = c.attrs
        vc = a.get("critical_speed", float("nan"))
        vc_s = "-" if not vc == vc else f"{vc * 3.6:.0f}km/h"
        si = a.get("steering_index", float("nan"))
        word = steering_word(si) if c.steering else "-"
        print(f"{c.label:<40} {a.get('performance_index', float('nan')):8.2f} "
              f"{a.get('performance_index_acc', float('nan')):8.2f} "
              f"{a.get('ay_max', float('nan')):7.3f} {si:10.5f} {word:<14}"
              f" {vc_s:>8}  {a.get('status')}")
    return 0 if summary.failed == 0 else 1


def cmd_solvers_list(args: argparse.Namespace) -> int:
    """List the registered NLP solvers."""
    from sbtv.solvers import available_solvers

    for name in available_solvers():
        print(name)
    return 0


def cmd_solvers_compare(args: argparse.Namespace) -> int:
    """Solve the QSS point set with every solver, warm and cold; write HDF5; print summary."""
    from sbtv.solvers import available_solvers
    from sbtv.study.compare import collect_points, compare, summary, write_comparison

    solvers = args.solvers.split(",") if args.solvers else available_solvers()
    unknown = set(solvers) - set(available_solvers())
    if unknown:
        from sbtv.errors import ConfigError

        raise ConfigError("<command line>", "--solvers", f"names from {available_solvers()}",
                          sorted(unknown))
    grid = None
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


def cmd_report(args: argparse.Namespace) -> int:
    """Write the HTML report of a results file."""
    from sbtv.report import build_report

    index = build_report(args.results, args.out)
    print(f"report written to {index}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export envelopes as CSV / JSON / g-g-v table."""
    from sbtv.report import export

    out = export(args.results, args.format, args.out, args.mode, args.mu)
    print(f"exported to {out}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the computation sub-commands to the ``sbtv`` parser."""
    rp = sub.add_parser("report", help="HTML report (figures, tables) of a results file")
    rp.add_argument("results", help="results file (.h5): a study or a solver comparison")
    rp.add_argument("--out", help="output folder (default reports/<file stem>/)")
    rp.set_defaults(func=cmd_report)
    ex = sub.add_parser("export", help="export envelopes (csv, json, ggv-csv)")
    ex.add_argument("results")
    ex.add_argument("--format", required=True, choices=["csv", "json", "ggv-csv"])
    ex.add_argument("--out")
    ex.add_argument("--mode", help="ggv-csv: steering mode (default: the first)")
    ex.add_argument("--mu", type=float, help="ggv-csv: friction level if several")
    ex.set_defaults(func=cmd_export)
    sol = sub.add_parser("solvers", help="list NLP solvers; compare them on QSS points")
    ssub = sol.add_subparsers(dest="solvers_command")
    sl = ssub.add_parser("list", help="registered NLP solvers")
    sl.set_defaults(func=cmd_solvers_list)
    sc = ssub.add_parser("compare", help="robustness/speed comparison on the QSS point set")
    sc.add_argument("--out", default="results/solvers.h5")
    sc.add_argument("--solvers", help="comma-separated subset (default: all registered)")
    sc.add_argument("--quick", action="store_true",
                    help="SbW and SbTV at 50 km/h, mu = 1, small envelopes only")
    sc.add_argument("--quiet", action="store_true")
    sc.set_defaults(func=cmd_solvers_compare)
    run = sub.add_parser("run", help="compute a study (TOML) into one HDF5 results file")
    run.add_argument("study", help="study file, e.g. studies/quickstart.toml")
    run.add_argument("--out", help="results file (default results/<study name>.h5)")
    run.add_argument("--dry-run", action="store_true", help="validate and list the cases")
    run.add_argument("--resume", action="store_true", help="compute only missing cases")
    run.add_argument("--overwrite", action="store_true", help="replace an existing file")
    run.add_argument("--executor", default="processes", choices=["serial", "processes", "dask"])
    run.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    run.add_argument("--scheduler", help="Dask scheduler address tcp://host:port (executor "
                     "dask; default a LocalCluster)")
    run.add_argument("--yes", action="store_true", help="confirm a large study")
    run.add_argument("--quiet", action="store_true", help="log lines instead of a progress bar")
    run.set_defaults(func=cmd_run)
    env = sub.add_parser("envelope", help="compute one performance envelope (quick look)")
    _common(env)
    env.add_argument("--accelerating-only", action="store_true",
                     help="only the a_x >= 0 side (thesis ch. 8)")
    env.set_defaults(func=cmd_envelope)
    st = sub.add_parser("steering", help="compute a steering characteristic, SI and v_crit")
    _common(st)
    st.add_argument("--points", type=int, default=10, help="rack positions")
    st.set_defaults(func=cmd_steering)
