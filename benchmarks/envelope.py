"""Envelope benchmark: wall time and discretisation error per mode, NLP build time, and
the gain of compiling once.

Run:  python benchmarks/envelope.py [--rebuild-mode sbtv] [--no-accuracy]
      python benchmarks/envelope.py --per-point [--rounds 3]
      python benchmarks/envelope.py --solvers ipopt,sqp-proxqp,sqp-osqp,sqp-daqp [--rounds 3]

``--solvers``: whole envelopes, the product's unit of work (``sqp-daqp:python``: sqp-daqp
with its compiled lean path off, the Python SQP alone; the last column counts the solves the
lean path finished and handed to the Python SQP, summed over the rounds). The default SbW, SbTV and
combined envelopes at 50 and 100 km/h, mu = 1, with slip limits ``drivable`` and ``off``
(12 envelopes), computed by every solver interleaved (each envelope by each solver in turn,
``--rounds`` times, the best round kept per envelope and solver), reporting per solver the
summed time, the p90 envelope, the ratio of the summed time against IPOPT's (goal <= 0.6
for the SQP's best back-end), the failed points, and the largest PI difference against
IPOPT's (goal 1e-6 relative). ``--random N --seeds A,B``: the same on the first N
random configurations of each seed's stress set (``sbtv.study.compare.stress_configurations``:
random mode, speed 20-180 km/h, mu 0.2-1.2, slip preset, +-20 % on six vehicle parameters),
envelopes nobody tuned on, listing every envelope where a solver fails points or differs
from IPOPT's PI by more than 1e-6.

1. For each mode, one envelope of the default vehicle at 50 km/h, mu = 1, at the default
   settings, with the NLP compiled once per vehicle structure (as sbtv does), then the
   same envelope with the NLP and the IPOPT instance rebuilt for every point, reported
   as a ratio measured in the same process.
``--per-point``: the issue #28 goal of <= 2 ms a point (CPU): the default drivable SbW, SbTV
and combined envelopes at 50 and 100 km/h by ``sqp-daqp`` (fallback off), with and without
the stability analysis (one eigen-decomposition per loop; SbTV and combined analyse two),
best of ``--rounds``, CPU time over the points, and the solves handed to the Python SQP.

``--architectures``: per-point time of every architecture of studies/architectures.toml
(the largest: all_in, 27 variables against 19, with a rear rack, four motors and
brake-by-wire) against SbTV's, on the study's chassis at 50 and 100 km/h, mu 1 and 0.5,
interleaved, ``--rounds`` times (the best kept per envelope); the goal is <= 1.5x SbTV's
per point (wall time of whole envelopes over their points, stability included).

``--kinematics hardpoints [--front-linkage K --rear-linkage K]``: per-point time of
envelopes with the hardpoint linkages against the kingpin model (:func:`kinematics`; goal
<= 1.5x per point, issue #26).

2. Accuracy: PI and PI_acc at the default settings against a 300-point adaptive
   reference (100 initial points, refine_tol 1e-7, min_spacing 0.002) for the three
   modes at 50 and 100 km/h, mu 1 and 0.33; the goal is 0.2 %.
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


REFERENCE = EnvelopeSettings(n_initial=100, max_points=300, min_spacing=0.002,
                             refine_tol=1e-7)
GOAL = 0.2  # per cent


def run(cls: type, prob, veh, mode: str, st: EnvelopeSettings, speed: float = SPEED,
        mu: float = 1.0) -> tuple[Envelope, float]:
    t0 = time.perf_counter()
    comp = cls(prob, veh, mode, speed, mu, "drivable", st)
    pts = comp.run()
    wall = time.perf_counter() - t0
    return Envelope(mode, speed, mu, "drivable", st, pts, 0.0, wall, veh.name, veh,
                    comp.arch), wall


def accuracy(prob, veh) -> None:
    """PI and PI_acc error of the default settings against the reference."""
    print(f"\naccuracy against a {REFERENCE.max_points}-point adaptive reference "
          f"(goal {GOAL} %):")
    print(f"{'mode':<9} {'km/h':>5} {'mu':>5} {'points':>6} {'wall [s]':>8} {'PI':>8} "
          f"{'err [%]':>8} {'PI_acc':>8} {'err [%]':>8} {'ref pts':>7}")
    worst = 0.0
    for mode in ("sbw", "sbtv", "combined"):
        for kph in (50, 100):
            for mu in (1.0, 0.33):
                env, wall = run(EnvelopeComputer, prob, veh, mode, EnvelopeSettings(),
                                kph / 3.6, mu)
                ref, _ = run(EnvelopeComputer, prob, veh, mode, REFERENCE, kph / 3.6, mu)
                e1 = 100 * (env.pi - ref.pi) / ref.pi
                e2 = 100 * (env.pi_acc - ref.pi_acc) / ref.pi_acc
                worst = max(worst, abs(e1), abs(e2))
                print(f"{mode:<9} {kph:5d} {mu:5.2f} {len(env.points):6d} {wall:8.3f} "
                      f"{env.pi:8.3f} {e1:+8.3f} {env.pi_acc:8.3f} {e2:+8.3f} "
                      f"{len(ref.points):7d}")
    print(f"worst error {worst:.3f} % ({'meets' if worst <= GOAL else 'misses'} the "
          f"{GOAL} % goal)")


def _run_as(solver: str) -> tuple[str, str]:
    """(solver name, SBTV_SQP_LEAN value): ``sqp-daqp:python`` is sqp-daqp with its compiled
    lean path switched off, the Python SQP alone."""
    name, _, variant = solver.partition(":")
    return name, "0" if variant == "python" else "1"


def whole_envelopes(solvers: list[str], rounds: int,
                    random: tuple[int, list[int]] | None = None) -> None:
    """The whole-envelope speed benchmark (module docstring); ``random`` (N, seeds): the
    first N stress configurations of each seed instead of the 12 default envelopes."""
    import resource

    import numpy as np

    import sbtv
    from sbtv.solvers.sqp import lean

    def cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    veh = default_vehicle()
    # a case: (label, vehicle, mode, speed km/h, mu, slip limits)
    cases = [(f"{m} {v} km/h {s}", veh, m, v, 1.0, s) for s in ("drivable", "off")
             for v in (50, 100) for m in ("sbw", "sbtv", "combined")]
    title = "sbw/sbtv/combined x 50/100 km/h x drivable/off, mu 1"
    if random is not None:
        from itertools import islice

        from sbtv.study.compare import stress_configurations

        n, seeds = random
        cases = [(f"s{seed}_{k:03d} {c['mode']} {c['speed_kph']:.0f} km/h mu "
                  f"{c['mu']:.2f} {c['slip_limits']}", veh.with_overrides(c["overrides"]),
                  c["mode"], c["speed_kph"], c["mu"], c["slip_limits"])
                 for seed in seeds
                 for k, c in enumerate(islice(stress_configurations(seed, veh), n))]
        title = (f"the first {n} stress configurations of seeds {seeds}: random mode, "
                 "speed, mu, slip preset and +-20 % on six parameters")
    for solver in solvers:  # set-up (compilation, solver objects) outside the timing
        name, _ = _run_as(solver)
        sbtv.envelope(veh, mode="sbtv", speed_kph=50, solver=name,
                      settings=EnvelopeSettings(n_initial=1, max_points=6, solver=name,
                                                fallback_solver="none"))
    best: dict[tuple[str, tuple], float] = {}
    cpus: dict[tuple[str, tuple], float] = {}
    envs: dict[tuple[str, tuple], Envelope] = {}
    handed: dict[str, list[int]] = {s: [0, 0] for s in solvers}
    for _ in range(rounds):
        for case in cases:
            for solver in solvers:
                _, car, m, v, mu, sl = case
                name, flag = _run_as(solver)
                os.environ["SBTV_SQP_LEAN"] = flag
                lean.reset_stats()
                t0, c0 = time.perf_counter(), cpu()
                # no fallback solver: each solver's own failures are what is compared
                env = sbtv.envelope(car, mode=m, speed_kph=v, mu=mu, slip_limits=sl,
                                    solver=name,
                                    settings=EnvelopeSettings(solver=name,
                                                              fallback_solver="none"))
                wall, used = time.perf_counter() - t0, cpu() - c0
                handed[solver][0] += lean.STATS["lean"]
                handed[solver][1] += lean.STATS["fallback"]
                key = (solver, case[0])
                if wall < best.get(key, np.inf):
                    best[key], envs[key], cpus[key] = wall, env, used
    os.environ.pop("SBTV_SQP_LEAN", None)
    ref = sum(best[("ipopt", c[0])] for c in cases) if "ipopt" in solvers else np.nan
    print(f"{len(cases)} envelopes ({title}), best of {rounds} interleaved rounds")
    print(f"{'solver':<16} {'sum [s]':>8} {'p90 env [s]':>11} {'vs ipopt':>9} "
          f"{'ms/point':>9} {'cpu ms/pt':>9} {'failed pts':>10} {'max |dPI|/PI':>13} "
          f"{'(both complete)':>16} {'lean/handed':>12}")
    for solver in solvers:
        walls = np.array([best[(solver, c[0])] for c in cases])
        npts = sum(len(envs[(solver, c[0])].points) for c in cases)
        failed = sum(len(envs[(solver, c[0])].failed) for c in cases)
        dpi = max((abs(envs[(solver, c[0])].pi - envs[("ipopt", c[0])].pi)
                   / abs(envs[("ipopt", c[0])].pi) for c in cases), default=np.nan) \
            if "ipopt" in solvers else np.nan
        both = [c for c in cases if "ipopt" in solvers and envs[(solver, c[0])].complete
                and envs[("ipopt", c[0])].complete]
        dpi_ok = max((abs(envs[(solver, c[0])].pi - envs[("ipopt", c[0])].pi)
                      / abs(envs[("ipopt", c[0])].pi) for c in both), default=np.nan)
        used = sum(cpus[(solver, c[0])] for c in cases)
        print(f"{solver:<16} {walls.sum():8.3f} {np.percentile(walls, 90):11.3f} "
              f"{walls.sum() / ref:9.2f} {1e3 * walls.sum() / npts:9.2f} "
              f"{1e3 * used / npts:9.2f} {failed:10d} {dpi:13.1e} {dpi_ok:9.1e} "
              f"({len(both)}) {handed[solver][0]:>6d}/{handed[solver][1]:<5d}")
    if "ipopt" in solvers:  # every envelope where a solver fails points or differs
        for case in cases:
            ref_env = envs[("ipopt", case[0])]
            for solver in solvers:
                env = envs[(solver, case[0])]
                dpi = abs(env.pi - ref_env.pi) / abs(ref_env.pi)
                if env.failed or (solver != "ipopt" and not dpi <= 1e-6):
                    print(f"  {case[0]}: {solver} {len(env.failed)} failed point(s), PI "
                          f"{env.pi:.6g} against IPOPT's {ref_env.pi:.6g} ({dpi:.1e})")


def architectures(rounds: int) -> None:
    """Per-point time of the study's architectures against SbTV (module docstring)."""
    from pathlib import Path

    import numpy as np

    import sbtv
    from sbtv.model.architecture import from_table
    from sbtv.study.schema import load_spec

    spec = load_spec(Path(__file__).resolve().parent.parent / "studies" / "architectures.toml")
    veh = default_vehicle().with_overrides(spec.overrides)
    archs = {m: (from_table(spec.architectures[m], "<study>", m) if m in spec.architectures
                 else m) for m in spec.cases.modes}
    ops = [(v, mu) for v in (50, 100) for mu in (1.0, 0.5)]
    for a in archs.values():  # compile every structure outside the timing
        sbtv.envelope(veh, mode=a, settings=EnvelopeSettings(n_initial=1, max_points=6))
    best: dict[tuple[str, tuple], tuple[float, int, float, int]] = {}
    for _ in range(rounds):
        for op in ops:
            for name, a in archs.items():
                t0 = time.perf_counter()
                env = sbtv.envelope(veh, mode=a, speed_kph=op[0], mu=op[1])
                wall = time.perf_counter() - t0
                solve = sum(p.solve_time for p in env.points)
                if wall < best.get((name, op), (np.inf,))[0]:
                    best[(name, op)] = (wall, len(env.points), solve, len(env.failed))
    ref_wall = sum(best[("sbtv", op)][0] for op in ops)
    ref_pts = sum(best[("sbtv", op)][1] for op in ops)
    ref_solve = sum(best[("sbtv", op)][2] for op in ops)
    print(f"{len(ops)} envelopes per architecture (50/100 km/h x mu 1/0.5), best of {rounds} "
          "interleaved rounds; per point: wall time (stability included) and NLP solve time")
    print(f"{'architecture':<22} {'vars':>4} {'points':>6} {'failed':>6} {'ms/pt':>7} "
          f"{'vs sbtv':>7} {'solve ms/pt':>11} {'vs sbtv':>7}")
    for name, a in archs.items():
        wall = sum(best[(name, op)][0] for op in ops)
        pts = sum(best[(name, op)][1] for op in ops)
        solve = sum(best[(name, op)][2] for op in ops)
        failed = sum(best[(name, op)][3] for op in ops)
        nvar = len(sbtv.api.get_problem(veh, architecture=a).full.x_labels)
        r_wall = (wall / pts) / (ref_wall / ref_pts)
        r_solve = (solve / pts) / (ref_solve / ref_pts)
        print(f"{name:<22} {nvar:4d} {pts:6d} {failed:6d} {1e3 * wall / pts:7.2f} "
              f"{r_wall:7.2f} {1e3 * solve / pts:11.2f} {r_solve:7.2f}")
    print("goal: the largest architecture within 1.5x SbTV per point")


def kinematics(rounds: int, front: str, rear: str) -> None:
    """Per-point time of ``kinematics = "hardpoints"`` envelopes against the kingpin model's
    (issue #26: goal <= 1.5x per point): SbW, SbTV and combined at 50 and 100 km/h, mu 1,
    interleaved, ``--rounds`` times (the best kept per envelope), each structure compiled
    outside the timing (its build time printed), with the failed points and the ratings
    of both (the kinematics differ, so the ratings do: informational)."""
    import numpy as np

    import sbtv
    from sbtv.api import get_problem
    from sbtv.problem.qss import ProblemCache

    base = default_vehicle()
    variants = {"kingpin": base,
                "hardpoints": base.with_overrides({
                    "front.kinematics": "hardpoints", "rear.kinematics": "hardpoints",
                    "front.linkage": front, "rear.linkage": rear})}
    cache = ProblemCache()
    for name, veh in variants.items():
        t0 = time.perf_counter()
        prob = get_problem(veh, cache)
        print(f"{name:<11} structure built in {time.perf_counter() - t0:6.1f} s "
              f"(model {prob.model.function.n_nodes()} nodes; compile cached under "
              "$SBTV_CACHE)")
    cases = [(m, v) for m in ("sbw", "sbtv", "combined") for v in (50, 100)]
    best: dict[tuple[str, tuple], tuple[float, Envelope]] = {}
    for _ in range(rounds):
        for case in cases:
            for name, veh in variants.items():
                t0 = time.perf_counter()
                env = sbtv.envelope(veh, mode=case[0], speed_kph=case[1], problems=cache)
                wall = time.perf_counter() - t0
                if wall < best.get((name, case), (np.inf,))[0]:
                    best[(name, case)] = (wall, env)
    print(f"{len(cases)} envelopes per kinematics (sbw/sbtv/combined x 50/100 km/h, mu 1), "
          f"best of {rounds} interleaved rounds; front {front}, rear {rear}")
    print(f"{'case':<14} {'kingpin ms/pt':>13} {'hardpts ms/pt':>13} {'ratio':>6} "
          f"{'failed':>7} {'PI kingpin':>10} {'PI hardpts':>10}")
    tot = {n: [0.0, 0] for n in variants}
    for case in cases:
        row = []
        for name in variants:
            wall, env = best[(name, case)]
            tot[name][0] += wall
            tot[name][1] += len(env.points)
            row.append((1e3 * wall / len(env.points), len(env.failed), env.pi))
        print(f"{case[0] + ' ' + str(case[1]):<14} {row[0][0]:13.2f} {row[1][0]:13.2f} "
              f"{row[1][0] / row[0][0]:6.2f} {row[0][1]:3d}/{row[1][1]:<3d} "
              f"{row[0][2]:10.2f} {row[1][2]:10.2f}")
    per = {n: t[0] / t[1] for n, t in tot.items()}
    print(f"{'all':<14} {1e3 * per['kingpin']:13.2f} {1e3 * per['hardpoints']:13.2f} "
          f"{per['hardpoints'] / per['kingpin']:6.2f}   goal <= 1.50")


def per_point(rounds: int) -> None:
    """CPU time a point of the default drivable envelopes by sqp-daqp (module docstring)."""
    import sbtv
    from sbtv.solvers.sqp import lean

    veh = default_vehicle()
    print(f"default drivable envelopes, sqp-daqp, fallback off, best of {rounds} rounds "
          f"(CPU time over the points of the 50 and 100 km/h envelopes; goal <= 2 ms)")
    print(f"{'mode':<9} {'stability':>9} {'points':>6} {'ms/pt cpu':>10} {'handed':>7}")
    for stability in (True, False):
        for mode in ("sbw", "sbtv", "combined"):
            st = EnvelopeSettings(solver="sqp-daqp", fallback_solver="none",
                                  stability=stability)
            sbtv.envelope(veh, mode=mode, speed_kph=50, settings=st)  # set-up untimed
            best, n, handed = float("inf"), 0, 0
            for _ in range(rounds):
                lean.reset_stats()
                t0, n = time.process_time(), 0
                for kph in (50, 100):
                    n += len(sbtv.envelope(veh, mode=mode, speed_kph=kph, settings=st).points)
                best = min(best, (time.process_time() - t0) / n)
                handed = lean.STATS["fallback"]
            print(f"{mode:<9} {str(stability):>9} {n:6d} {1e3 * best:10.2f} {handed:7d}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rebuild-mode", default="sbtv")
    ap.add_argument("--no-accuracy", action="store_true", help="skip the reference runs")
    ap.add_argument("--solvers", help="comma-separated: the whole-envelope benchmark")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--random", type=int, metavar="N",
                    help="with --solvers: the first N stress configurations of each seed")
    ap.add_argument("--seeds", default="1", help="with --random: comma-separated seeds")
    ap.add_argument("--architectures", action="store_true",
                    help="per-point time of the architectures against SbTV")
    ap.add_argument("--per-point", action="store_true",
                    help="CPU time a point of the default envelopes by sqp-daqp")
    ap.add_argument("--kinematics", choices=("hardpoints",),
                    help="per-point time of the hardpoint linkages against the kingpin model")
    ap.add_argument("--front-linkage", default="split_lower")
    ap.add_argument("--rear-linkage", default="double_wishbone")
    args = ap.parse_args()
    if args.per_point:
        per_point(args.rounds)
        return
    if args.kinematics:
        kinematics(args.rounds, args.front_linkage, args.rear_linkage)
        return
    if args.architectures:
        architectures(args.rounds)
        return
    if args.solvers:
        random = ((args.random, [int(v) for v in args.seeds.split(",")])
                  if args.random else None)
        whole_envelopes(args.solvers.split(","), args.rounds, random)
        return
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
    st = EnvelopeSettings()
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
    if not args.no_accuracy:
        accuracy(prob, veh)


if __name__ == "__main__":
    main()
