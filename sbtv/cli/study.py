"""``sbtv run``: validate a study file, then compute it into one HDF5 file."""

from __future__ import annotations

import argparse

from sbtv.conventions import EXECUTORS


def cmd_run(args: argparse.Namespace) -> int:
    """Validate a study, then compute it into one HDF5 file."""
    from pathlib import Path

    from sbtv.study.schema import MAX_CASES_WITHOUT_CONFIRM, count_cases, expand, load_spec

    spec = load_spec(args.study)
    bound = count_cases(spec)  # before expanding: a huge grid is refused at once
    if bound > MAX_CASES_WITHOUT_CONFIRM and not (args.yes or args.dry_run):
        print(f"sbtv: up to {bound} cases is more than {MAX_CASES_WITHOUT_CONFIRM}; check with "
              "--dry-run and confirm with --yes")
        return 2
    study = expand(spec)
    n = len(study.cases)
    out = Path(args.out) if args.out else Path("results") / f"{study.name}.h5"
    print(f"study {study.name}: {n} cases "
          f"({sum(c.kind == 'grid' for c in study.cases)} grid, "
          f"{sum(c.kind == 'sensitivity' for c in study.cases)} sensitivity) -> {out}")
    if args.dry_run:
        for c in study.cases:
            print(f"  {c.case_id}  {c.kind:<11} {c.label}")
        return 0
    from sbtv.study.runner import run_study

    summary = run_study(study, out, executor=args.executor, workers=args.workers,
                        scheduler=args.scheduler, resume=args.resume, overwrite=args.overwrite,
                        quiet=args.quiet)
    print(f"{summary.computed} cases computed, {summary.skipped} already in the file, "
          f"{summary.failed} failed, {summary.partial} partial (some envelope points did not "
          f"converge), {summary.warnings} with a rating not determined (status 'warning'); "
          f"{summary.wall_time:.1f} s -> {summary.path}")
    from sbtv.ratings import steering_word
    from sbtv.store.hdf5 import open_results

    res = open_results(out)
    print(f"{'case':<40} {'PI':>8} {'PI_acc':>8} {'ay_max':>7} {'SI':>10} {'':<14} "
          f"{'v_crit':>8}  status")
    for rec in res.cases.values():
        a = rec.attrs
        vc = a.get("critical_speed", float("nan"))
        vc_s = "-" if not vc == vc else f"{vc * 3.6:.0f}km/h"
        si = a.get("steering_index", float("nan"))
        word = steering_word(si) if rec.steering else "-"
        print(f"{rec.label:<40} {a.get('performance_index', float('nan')):8.2f} "
              f"{a.get('performance_index_acc', float('nan')):8.2f} "
              f"{a.get('ay_max', float('nan')):7.3f} {si:10.5f} {word:<14}"
              f" {vc_s:>8}  {a.get('status')}")
    return summary.exit_code


def _positive_int(text: str) -> int:
    """An integer >= 1 (argparse type)."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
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
