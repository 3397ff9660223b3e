"""Envelope benchmark: wall time per mode, NLP build time, and the gain of compiling once.

Run:  python benchmarks/envelope.py [--points 25] [--rebuild-mode sbtv]

For each mode, one full envelope of the default vehicle at 50 km/h, mu = 1 (at least
``--points`` points) with the NLP compiled once per vehicle structure (as sbtv does),
then the same envelope with the NLP and the IPOPT instance rebuilt for every point,
reported as a ratio measured in the same process.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the goal states

from sbtv.model import default_vehicle  # noqa: E402
from sbtv.problem.envelope import Envelope, EnvelopeComputer, EnvelopeSettings  # noqa: E402
from sbtv.problem.qss import build_qss_problem  # noqa: E402

SPEED = 50 / 3.6


class RebuildEveryPoint(EnvelopeComputer):
    """The naive approach: a fresh NLP (model, compile, IPOPT instance) for every point."""

    def _fresh(self) -> None:
        self.prob = build_qss_problem(self.veh)
        self.full = self.prob.full

    def solve_full(self, *a, **k):  # type: ignore[override]
        self._fresh()
        return super().solve_full(*a, **k)

    def solve_straight(self, *a, **k):  # type: ignore[override]
        self._fresh()
        return super().solve_straight(*a, **k)


def settings_for(points: int) -> EnvelopeSettings:
    return EnvelopeSettings(n_initial=points - 4, max_points=points + 6)


def run(cls: type, prob, veh, mode: str, st: EnvelopeSettings) -> tuple[Envelope, float]:
    t0 = time.perf_counter()
    comp = cls(prob, veh, mode, SPEED, 1.0, "drivable", st)
    pts = comp.run()
    wall = time.perf_counter() - t0
    return Envelope(mode, SPEED, 1.0, "drivable", st, pts, 0.0, wall, veh.name), wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, default=25)
    ap.add_argument("--rebuild-mode", default="sbtv")
    args = ap.parse_args()
    veh = default_vehicle()
    t0 = time.perf_counter()
    prob = build_qss_problem(veh)
    build = time.perf_counter() - t0
    # the IPOPT instance is created on the first solve; time it separately
    t0 = time.perf_counter()
    run(EnvelopeComputer, prob, veh, "sbw", EnvelopeSettings(n_initial=1, max_points=6))
    first = time.perf_counter() - t0
    print(f"NLP build (model + compile): {build:.3f} s; first solves incl. IPOPT set-up: "
          f"{first:.3f} s")
    st = settings_for(args.points)
    print(f"{'mode':<9} {'points':>6} {'failed':>6} {'wall [s]':>9} {'per point [ms]':>15} "
          f"{'PI':>8} {'PI_acc':>8}")
    walls = {}
    for mode in ("sbw", "sbtv", "combined"):
        env, wall = run(EnvelopeComputer, prob, veh, mode, st)
        walls[mode] = (wall, len(env.points))
        print(f"{mode:<9} {len(env.points):6d} {len(env.failed):6d} {wall:9.3f} "
              f"{1e3 * wall / len(env.points):15.1f} {env.pi:8.3f} {env.pi_acc:8.3f}")
    mode = args.rebuild_mode
    env, wall = run(RebuildEveryPoint, prob, veh, mode, st)
    ref, n = walls[mode]
    print(f"{mode} with the NLP rebuilt for every point: {wall:.3f} s for {len(env.points)} "
          f"points -> {wall / ref:.1f}x the compile-once time ({ref:.3f} s, {n} points)")


if __name__ == "__main__":
    main()
