"""Study benchmark: a 16-case grid study serial vs 2 local processes vs a 2-worker Dask
LocalCluster, with speed-up ratios and peak memory (8 vs 16 cases, to show that memory does
not grow with the number of cases). Each case is an SbTV envelope and steering characteristic
with the shipped studies' settings (``n_initial = 21``, as in studies/quickstart.toml).

Run:  python benchmarks/study.py [--cases 16]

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


def run(study: Path, out: Path, executor: str, workers: int) -> dict:
    res = subprocess.run([sys.executable, "-c", CHILD, str(study), str(out), executor,
                          str(workers)], capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--cases", type=int, default=16, choices=[8, 16])
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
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
