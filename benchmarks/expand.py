"""Study expansion time: a grid study of 10^3 / 10^4 / 10^5 cases read, validated and
expanded (``sbtv run --dry-run`` does this before anything else; issue #30, 13).

Run:  python benchmarks/expand.py [--max 100000]

Reference in the same process: the same 10^3-case study with each grid point validated
through the vehicle file's round trip (``from_dict(to_dict(...))``, the path every grid
point took before the numeric fast path), per case.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

from sbtv.model import params
from sbtv.study import load_study

STUDY = """[study]
name = "expand_bench"
[cases]
modes = ["sbw"]
steering = false
[grid]
parameters = {{ "front.spacer_width" = {{ start = 0.0, stop = 0.1, num = {n} }}, \
"front.wheel_x_offset" = {{ start = -0.03, stop = 0.03, num = {n} }} }}
"""


def _time(path: Path) -> tuple[int, float]:
    t0 = time.perf_counter()
    n = len(load_study(path).cases)
    return n, time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max", type=int, default=100_000, help="largest case count")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        def study(cases: int) -> Path:
            p = Path(d) / f"s{cases}.toml"
            p.write_text(STUDY.format(n=int(math.isqrt(cases))))
            return p

        fast, check = params.Vehicle.with_overrides, params.Vehicle.check_overrides

        def round_trip(self: params.Vehicle, overrides, source="<override>"):  # type: ignore[no-untyped-def]
            data = params.to_dict(self)
            for key, value in overrides.items():
                params._set_path(data, key, value, source)
            return params.from_dict(data, source)

        params.Vehicle.with_overrides = round_trip  # type: ignore[method-assign]
        params.Vehicle.check_overrides = round_trip  # type: ignore[method-assign]
        n_ref, t_ref = _time(study(1000))
        params.Vehicle.with_overrides = fast  # type: ignore[method-assign]
        params.Vehicle.check_overrides = check  # type: ignore[method-assign]
        per_ref = t_ref / n_ref
        print(f"reference (file round trip per grid point): {n_ref} cases in {t_ref:.2f} s, "
              f"{per_ref * 1e3:.3f} ms a case")
        size = 1000
        while size <= args.max:
            n, t = _time(study(size))
            print(f"{n:>7} cases: {t:6.2f} s, {t / n * 1e3:.3f} ms a case, "
                  f"{per_ref / (t / n):.1f}x faster per case than the reference")
            size *= 10
    return 0


if __name__ == "__main__":
    sys.exit(main())
