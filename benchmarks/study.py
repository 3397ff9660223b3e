"""Study benchmark: a 16-case grid study serial vs 2 local processes vs a 2-worker Dask
LocalCluster, with speed-up ratios and peak memory (8 vs 16 cases, to show that memory does
not grow with the number of cases). Each case is an SbTV envelope and steering characteristic
with the shipped studies' settings (``n_initial = 21``, as in studies/quickstart.toml).

Run:  python benchmarks/study.py [--cases 16]
      python benchmarks/study.py --scale 2000

``--scale N``: the store at scale. A grid study of N cases is committed case by case with a
real case result (one SbTV envelope and steering characteristic, computed once and written
under every case id), so the figures are the results store's own cost per case: the mean
commit time of the first and the last 200 cases and their ratio (goal <= 1.2), the resident
memory at 25/50/75/100 % (flat), the time-to-finish estimate made at every 10 % of progress
against the actual total (goal within 20 % from 10 % on), the final merge, and reading the
file back. Computing the cases adds a cost per case that does not depend on N.

``--coarse N``: scale-out. A coarse grid study of N real envelopes (SbW, 50 km/h, 3 initial
points and at most 8, no steering characteristic: the kind of case a g-g-v grid has 10^4-10^5
of) computed serial, on 2 local processes and on a 2-worker Dask LocalCluster (chunked
tasks, see ``sbtv.study.runner.chunk_size``), each in a fresh subprocess: wall time, the
per-case wall cost of the first and the last tenth of the cases (commit times included, goal:
constant, ratio <= 1.2), peak memory of the main process (bounded) and the speed-up against
serial. ``--executors`` picks a subset (e.g. ``processes,dask`` for a 10^4 study, whose
serial run takes about 15 minutes here).

Peak memory is the main process's peak resident set (getrusage ru_maxrss) measured in a fresh
subprocess per run, so runs do not inherit each other's peak; worker memory is reported for the
process pool (RUSAGE_CHILDREN, the largest child).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

STUDY = """
[study]
name = "bench_{n}"
description = "benchmark grid"
[cases]
modes = ["sbtv"]
speeds_kph = [50.0]
steering = true
steering_points = 10
[envelope]
n_initial = 21
max_points = 35
[grid.parameters]
"front.spacer_width" = {{ start = 0.0, stop = 0.06, num = {a} }}
"front.wheel_x_offset" = {{ start = -0.02, stop = 0.02, num = {b} }}
"""

CHILD = """
import json, resource, sys, time
from sbtv.study import load_study
from sbtv.study.runner import run_study
study = load_study(sys.argv[1])
t0 = time.perf_counter()
s = run_study(study, sys.argv[2], executor=sys.argv[3], workers=int(sys.argv[4]), quiet=True)
wall = time.perf_counter() - t0
me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
print(json.dumps({"wall": wall, "failed": s.failed, "computed": s.computed,
                  "peak_main_mb": me, "peak_child_mb": kids}))
"""


SCALE_CHILD = """
import dataclasses, json, os, resource, sys, time
from sbtv.store.hdf5 import ResultsWriter, open_results
from sbtv.study import load_study
from sbtv.study.compute import run_case
study = load_study(sys.argv[1])
res = run_case(study.cases[0].inputs)
assert res.status == "ok", res.error
page = os.sysconf("SC_PAGE_SIZE")
def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * page / 2**20
n = len(study.cases)
times, marks, rss = [], {}, {}
t0 = time.perf_counter()
with ResultsWriter(sys.argv[2], study) as w:
    for k, case in enumerate(study.cases, 1):
        t = time.perf_counter()
        w.write_case(case, dataclasses.replace(res, case_id=case.case_id))
        times.append(time.perf_counter() - t)
        if k % (n // 10) == 0:
            marks[k / n] = time.perf_counter() - t0
        if k % (n // 4) == 0:
            rss[k / n] = rss_mb()
    before_merge = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tf = time.perf_counter()
    w.finalize()
    merge = time.perf_counter() - tf
total = time.perf_counter() - t0
after_merge = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
tr = time.perf_counter()
back = open_results(sys.argv[2])
read = time.perf_counter() - tr
tr = time.perf_counter()
assert len(open_results(sys.argv[2], tables=False).cases) == n
read_attrs = time.perf_counter() - tr
assert len(back.cases) == n
print(json.dumps({"n": n, "first": sum(times[:200]) / 200, "last": sum(times[-200:]) / 200,
                  "marks": marks, "rss": rss, "merge": merge, "total": total, "read": read,
                  "read_attrs": read_attrs, "peak_commits_mb": before_merge,
                  "peak_merge_mb": after_merge,
                  "size_mb": os.path.getsize(sys.argv[2]) / 2**20}))
"""


def scale(n: int, tmp: Path) -> None:
    """The store benchmark (module docstring)."""
    p = tmp / "scale.toml"
    p.write_text(textwrap.dedent(f"""
        [study]
        name = "scale"
        [cases]
        modes = ["sbtv"]
        speeds_kph = [50.0]
        [grid.parameters]
        "front.spacer_width" = {{ start = 0.0, stop = 0.06, num = {n} }}
        """))
    r = child(SCALE_CHILD, p, tmp / "scale.h5")
    print(f"{r['n']} cases committed one by one (real case payload):")
    print(f"  commit, first 200: {1e3 * r['first']:.2f} ms/case; last 200: "
          f"{1e3 * r['last']:.2f} ms/case; ratio {r['last'] / r['first']:.2f} (goal <= 1.2)")
    print("  resident memory: " + ", ".join(f"{100 * float(k):.0f} % {v:.0f} MB"
                                            for k, v in r["rss"].items())
          + f"; peak {r['peak_commits_mb']:.0f} MB through the commits, "
          f"{r['peak_merge_mb']:.0f} MB with the final merge")
    errs = []
    for frac, el in sorted((float(k), v) for k, v in r["marks"].items()):
        eta_total = el / frac
        errs.append(abs(eta_total - r["total"]) / r["total"])
        print(f"  at {100 * frac:3.0f} %: estimated total {eta_total:6.2f} s, actual "
              f"{r['total']:6.2f} s ({100 * errs[-1]:4.1f} % off)")
    print(f"  largest estimate error from 10 % on: {100 * max(errs):.1f} % (goal 20 %)")
    print(f"  final merge {r['merge']:.2f} s ({100 * r['merge'] / r['total']:.1f} % of the run); "
          f"file {r['size_mb']:.0f} MB, read back in {r['read']:.2f} s "
          f"({r['read_attrs']:.2f} s without the point tables)")


COARSE_CHILD = """
import json, logging, resource, sys, time
from sbtv.study import load_study
from sbtv.study.runner import run_study
study = load_study(sys.argv[1])
stamps = []
class Stamp(logging.Handler):
    def emit(self, record):
        if record.getMessage().startswith("[coarse] "):
            stamps.append(time.perf_counter())
log = logging.getLogger("sbtv")
log.addHandler(Stamp())
log.setLevel(logging.INFO)
t0 = time.perf_counter()
s = run_study(study, sys.argv[2], executor=sys.argv[3], workers=int(sys.argv[4]), quiet=True)
wall = time.perf_counter() - t0
case_stamps = stamps[:s.computed]
tenth = max(1, len(case_stamps) // 10)
first = (case_stamps[tenth] - case_stamps[0]) / tenth
last = (case_stamps[-1] - case_stamps[-1 - tenth]) / tenth
print(json.dumps({"wall": wall, "computed": s.computed, "failed": s.failed,
                  "first": first, "last": last,
                  "peak_main_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def coarse(n: int, executors: list[str], tmp: Path) -> None:
    """The scale-out benchmark (module docstring)."""
    p = tmp / "coarse.toml"
    p.write_text(textwrap.dedent(f"""
        [study]
        name = "coarse"
        [cases]
        modes = ["sbw"]
        speeds_kph = [50.0]
        steering = false
        [envelope]
        n_initial = 3
        max_points = 8
        [grid.parameters]
        "front.spacer_width" = {{ start = 0.0, stop = 0.06, num = {n} }}
        """))
    print(f"{n}-envelope coarse grid study (SbW 50 km/h, 3-8 points an envelope), 2 workers")
    print(f"{'executor':<16} {'wall [s]':>9} {'ms/case':>8} {'first 10 %':>11} "
          f"{'last 10 %':>10} {'last/first':>10} {'speed-up':>9} {'peak main [MB]':>15}")
    ref = None
    for ex in executors:
        w = 1 if ex == "serial" else 2
        r = child(COARSE_CHILD, p, tmp / f"coarse_{ex}.h5", ex, w)
        assert r["computed"] == n, r
        if ex == "serial":
            ref = r["wall"]
        up = f"{ref / r['wall']:9.2f}" if ref else f"{'-':>9}"
        print(f"{ex:<16} {r['wall']:9.1f} {1e3 * r['wall'] / n:8.1f} "
              f"{1e3 * r['first']:9.1f}ms {1e3 * r['last']:8.1f}ms "
              f"{r['last'] / r['first']:10.2f} {up} {r['peak_main_mb']:15.0f}")


def child(code: str, *args: object) -> dict:
    """Run a benchmark child (``python -c code args``) in a fresh process and return the
    JSON its last line prints; a failed child ends the benchmark with its stderr."""
    res = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                         text=True)
    if res.returncode != 0:
        raise SystemExit(f"benchmark child {' '.join(map(str, args))} failed:\n"
                         f"{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def run(study: Path, out: Path, executor: str, workers: int) -> dict:
    return child(CHILD, study, out, executor, workers)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=16, choices=[8, 16])
    ap.add_argument("--scale", type=int, metavar="N",
                    help="the store benchmark with N >= 400 cases instead (e.g. 2000)")
    ap.add_argument("--coarse", type=int, metavar="N",
                    help="the scale-out benchmark: N coarse envelopes (e.g. 10000)")
    ap.add_argument("--executors", default="serial,processes,dask",
                    help="with --coarse: which executors, in order")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    if args.coarse:
        coarse(args.coarse, args.executors.split(","), tmp)
        return
    if args.scale:
        if args.scale < 400:
            ap.error("--scale needs at least 400 cases (two windows of 200)")
        scale(args.scale, tmp)
        return
    studies = {}
    for n, (a, b) in {8: (4, 2), 16: (4, 4)}.items():
        p = tmp / f"bench_{n}.toml"
        p.write_text(textwrap.dedent(STUDY.format(n=n, a=a, b=b)))
        studies[n] = p
    n = args.cases
    rows = {}
    for label, ex, w in (("serial", "serial", 1), ("2 processes", "processes", 2),
                         ("dask 2 workers", "dask", 2)):
        rows[label] = run(studies[n], tmp / f"{ex}.h5", ex, w)
        assert rows[label]["failed"] == 0 and rows[label]["computed"] == n
    ref = rows["serial"]["wall"]
    print(f"{n}-case grid study (SbTV envelope + steering characteristic per case)")
    print(f"{'executor':<16} {'wall [s]':>9} {'speed-up':>9} {'peak main [MB]':>15} "
          f"{'peak child [MB]':>16}")
    for label, r in rows.items():
        print(f"{label:<16} {r['wall']:9.2f} {ref / r['wall']:9.2f} {r['peak_main_mb']:15.0f} "
              f"{r['peak_child_mb']:16.0f}")
    small = run(studies[8], tmp / "serial8.h5", "serial", 1)
    print(f"peak memory, serial: 8 cases {small['peak_main_mb']:.0f} MB, {n} cases "
          f"{rows['serial']['peak_main_mb']:.0f} MB "
          f"(ratio {rows['serial']['peak_main_mb'] / small['peak_main_mb']:.2f})")


if __name__ == "__main__":
    main()
