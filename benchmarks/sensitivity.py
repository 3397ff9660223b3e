"""Sensitivity benchmark: exact 5-parameter sensitivity of PI, PI_acc, a_y,max (envelope
theorem, from one solved envelope) against central finite differences (10 extra
envelopes), as a time ratio measured in the same process.

Run:  python benchmarks/sensitivity.py [--mode sbtv]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import sbtv  # noqa: E402
from sbtv.api import get_problem  # noqa: E402
from sbtv.problem.sensitivity import envelope_gradients  # noqa: E402

PARAMS = {"front.kingpin.caster_trail": 1e-3, "front.kingpin.kingpin_offset": 1e-3,
          "front.spacer_width": 1e-3, "front.anti_roll_bar_rate": 500.0,
          "rear.anti_roll_bar_rate": 500.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--mode", default="sbtv")
    args = ap.parse_args()
    veh = sbtv.default_vehicle()
    prob = get_problem(veh)
    sbtv.envelope(veh, mode=args.mode)  # warm-up: IPOPT instance creation
    t0 = time.perf_counter()
    env = sbtv.envelope(veh, mode=args.mode)
    t_env = time.perf_counter() - t0
    t0 = time.perf_counter()
    ex = envelope_gradients(prob, env, list(PARAMS))
    t_exact = time.perf_counter() - t0
    t0 = time.perf_counter()
    fd = {}
    for name, h in PARAMS.items():
        p0 = veh.get(name)
        lo = max(p0 - h, 0.0)
        ep = sbtv.envelope(veh, mode=args.mode, overrides={name: p0 + h})
        em = sbtv.envelope(veh, mode=args.mode, overrides={name: lo})
        fd[name] = (ep.pi - em.pi) / (p0 + h - lo)
    t_fd = time.perf_counter() - t0
    print(f"mode {args.mode}: base envelope {t_env:.3f} s ({len(env.points)} points)")
    print(f"exact, 5 parameters: {1e3 * t_exact:.1f} ms after the base envelope")
    print(f"finite differences, 10 extra envelopes: {t_fd:.2f} s")
    print(f"ratio FD / exact: {t_fd / t_exact:.0f}x; incl. the base envelope: "
          f"{(t_env + t_fd) / (t_env + t_exact):.1f}x")
    print(f"{'parameter':<32} {'dPI/dp exact':>14} {'dPI/dp FD':>12}")
    for name in PARAMS:
        print(f"{name:<32} {ex[name]['pi']:14.5g} {fd[name]:12.5g}")


if __name__ == "__main__":
    main()
