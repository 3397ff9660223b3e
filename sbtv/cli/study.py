"""``sbtv run``: validate a study file, then compute it into one HDF5 file."""

from __future__ import annotations

import argparse
from typing import Any

from sbtv.conventions import EXECUTORS


def cmd_run(args: argparse.Namespace) -> int:
    """Validate a study, then compute it into one HDF5 file."""
    from pathlib import Path

    from sbtv.errors import ConfigError
    from sbtv.study.schema import MAX_CASES_WITHOUT_CONFIRM, count_cases, expand, load_spec
    from sbtv.units import plural

    if args.resume and args.overwrite:
        raise ConfigError("<command line>", "--resume/--overwrite", "one of them (--resume "
                          "completes the file, --overwrite replaces it)")
    if args.scheduler and args.executor != "dask":
        raise ConfigError("<command line>", "--scheduler", "--executor dask with it (the "
                          f"{args.executor} executor would ignore the scheduler)",
                          args.scheduler)
    spec = load_spec(args.study)
    bound = count_cases(spec)  # before expanding: a huge grid is refused at once
    if bound > MAX_CASES_WITHOUT_CONFIRM and not (args.yes or args.dry_run):
        print(f"sbtv: up to {bound} cases is more than {MAX_CASES_WITHOUT_CONFIRM}; check with "
              "--dry-run and confirm with --yes")
        return 2
    study = expand(spec)
    n = len(study.cases)
    out = Path(args.out) if args.out else Path("results") / f"{study.name}.h5"
    print(f"study {study.name}: {plural(n, 'case')} "
          f"({sum(c.kind == 'grid' for c in study.cases)} grid, "
          f"{sum(c.kind == 'sensitivity' for c in study.cases)} sensitivity) -> {out}")
    if args.dry_run:
        from sbtv.study.estimate import estimate

        for c in study.cases:
            print(f"  {c.case_id}  {c.kind:<11} {c.label}")
        workers = 1 if args.executor == "serial" else args.workers
        print(estimate(study, workers).text())
        return 0
    from sbtv.study.runner import run_study

    summary = run_study(study, out, executor=args.executor, workers=args.workers,
                        scheduler=args.scheduler, resume=args.resume, overwrite=args.overwrite,
                        quiet=args.quiet)
    print(f"{plural(summary.computed, 'case')} computed, {summary.skipped} already in the file, "
          f"{summary.failed} failed, {summary.partial} partial (some envelope points did not "
          f"converge), {summary.warnings} with a rating not determined (status 'warning'); "
          f"{summary.wall_time:.1f} s -> {summary.path}")
    from sbtv.store.hdf5 import open_results

    # the summary counts failed points: the tables' success columns, not the whole tables
    print_summary(open_results(out, tables=("success",)), [c.case_id for c in study.cases])
    return summary.exit_code


def print_summary(res: Any, order: list[str]) -> None:
    """The cases in study order with aligned, unit-labelled columns; then every sensitivity
    analysis sorted by |elasticity| and every optimisation's result."""
    import json
    import math

    from sbtv.ratings import bound_note, steering_word

    cases = res.cases
    rank = {cid: k for k, cid in enumerate(order)}
    recs = sorted(cases.values(), key=lambda r: rank.get(r.case_id, len(rank)))
    width = max([4, *(len(r.label) for r in recs)])
    print(f"{'case':<{width}} {'PI':>8} {'PI_acc':>8} {'ay_max':>8} {'SI':>10} "
          f"{'SI word':<14} {'v_crit':>8} {'failed':>13}  status")
    print(f"{'':<{width}} {'(m/s²)²':>8} {'(m/s²)²':>8} {'m/s²':>8} {'rad/(m/s²)':>10} "
          f"{'':<14} {'km/h':>8} {'points':>13}")
    for rec in recs:
        a = rec.attrs
        vc = a.get("critical_speed", float("nan"))
        vc_s = "-" if not vc == vc else f"{vc * 3.6:.0f}"
        si = a.get("steering_index", float("nan"))
        word = steering_word(si) if rec.steering else "-"
        print(f"{rec.label:<{width}} {a.get('performance_index', float('nan')):8.2f} "
              f"{a.get('performance_index_acc', float('nan')):8.2f} "
              f"{a.get('ay_max', float('nan')):8.3f} {si:10.5f} {word:<14}"
              f" {vc_s:>8} {_failed_points(rec):>13}  {a.get('status')}")
    for name, rows in res.sensitivity.items():
        if not rows:
            continue
        rows = sorted(rows, key=lambda r: (not math.isfinite(r["elasticity"]),
                                           -abs(r["elasticity"]) if math.isfinite(
                                               r["elasticity"]) else 0.0))
        pw = max(len(r["parameter"]) for r in rows)
        print(f"\nsensitivity {name} (sorted by |elasticity|: % of the metric per % of the "
              "parameter)")
        print(f"{'parameter':<{pw}} {'unit':<8} {'mode':<10} {'km/h':>5} {'mu':>4} "
              f"{'metric':<7} {'base':>10} {'d metric/d p':>13} {'elasticity':>10}  note")
        for r in rows:
            print(f"{r['parameter']:<{pw}} {r['unit']:<8} {r['mode']:<10} "
                  f"{r['speed_kph']:5g} {r['mu']:4g} {r['metric']:<7} {r['base_value']:10.4g} "
                  f"{r['derivative']:13.4g} {r['elasticity']:10.4f}  {r.get('reason', '')}")
    for name, rec in res.optimisation.items():
        a = rec["attrs"]
        spec = json.loads(a.get("spec", "{}"))
        opt = json.loads(a.get("optimum", "{}") or "{}")
        n = len(rec.get("history", {}).get("value", []))
        print(f"\noptimisation {name}: {spec.get('method')} maximising "
              f"{spec.get('objective')} ({spec.get('mode')}, {spec.get('speed_kph'):g} km/h, "
              f"mu {spec.get('mu'):g}); {n} evaluations; "
              f"{'converged' if a.get('success') else 'not converged'}: {a.get('message')}")
        print(f"  objective {a.get('initial_value', float('nan')):.4f} -> "
              f"{a.get('value', float('nan')):.4f} (m/s²)²")
        for p, v in opt.items():
            lo, hi = spec.get("parameters", {}).get(p, [float("nan")] * 2)
            print(f"  {p} = {v:.6g} (bounds [{lo:g}, {hi:g}]){bound_note(v, lo, hi)}")


def _failed_points(rec: Any) -> str:
    """Failed envelope and steering points of a case, as the report's failures table counts
    them: ``0``, ``2``, ``1 + 1 steering``."""
    import numpy as np

    def failed(tab: Any) -> int:
        return int(np.sum(~np.asarray(tab["success"], bool))) if tab else 0

    env, st = failed(rec.envelope), failed(rec.steering)
    return f"{env} + {st} steering" if st else str(env)


MAX_WORKERS = 256
"""Most ``--workers`` (a process each; more than the cores only adds memory)."""


def _positive_int(text: str) -> int:
    """An integer in [1, MAX_WORKERS] (argparse type)."""
    try:
        n = int(text) if text.isascii() else 0  # no Unicode digits
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"expected an integer in [1, {MAX_WORKERS}], got "
                                         f"{text!r}")
    return n


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``run``."""
    run = sub.add_parser("run", help="compute a study (TOML) into one HDF5 results file")
    run.add_argument("study", help="study file, e.g. studies/quickstart.toml")
    run.add_argument("--out", help="results file (default results/<study name>.h5)")
    run.add_argument("--dry-run", action="store_true", help="validate and list the cases")
    run.add_argument("--resume", action="store_true", help="compute only missing cases")
    run.add_argument("--overwrite", action="store_true", help="replace an existing file")
    run.add_argument("--executor", default="processes", choices=list(EXECUTORS))
    run.add_argument("--workers", type=_positive_int,
                     help="worker processes (default: one per core)")
    run.add_argument("--scheduler", help="Dask scheduler address tcp://host:port (executor "
                     "dask; default a LocalCluster)")
    run.add_argument("--yes", action="store_true", help="confirm a large study")
    run.add_argument("--quiet", action="store_true", help="log lines instead of a progress bar")
    run.set_defaults(func=cmd_run)
