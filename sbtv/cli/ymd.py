"""``sbtv ymd``: one yaw-moment diagram, printed (a quick look; a study's ``[ymd]`` table
and its report draw them, docs/ymd.md)."""

from __future__ import annotations

import argparse
import math

from sbtv.cli.args import (
    add_operating_options,
    add_set_option,
    check_writable,
    parse_set,
    point_mode,
)


def _grid(text: str) -> tuple[float, ...]:
    """``START:STOP:NUM`` (inclusive) or ``A,B,C`` as floats (argparse reports a ValueError
    as an invalid value)."""
    if ":" in text:
        a, b, num = text.split(":")
        start, stop, n = float(a), float(b), int(num)
        if n < 2:
            raise ValueError("at least 2 values")
        return tuple(start + (stop - start) * k / (n - 1) for k in range(n))
    return tuple(float(v) for v in text.split(","))


def cmd_ymd(args: argparse.Namespace) -> int:
    """Compute one yaw-moment diagram and print its grid, trims, limit and derivatives."""
    import numpy as np

    from sbtv.api import resolve_vehicle, yaw_moment_diagram
    from sbtv.model.architecture import resolve
    from sbtv.problem.ymd import YMDSettings

    if args.out:  # a new file, refused before any work (never over a results file)
        from pathlib import Path

        from sbtv.errors import ConfigError

        if Path(args.out).exists():
            raise ConfigError("--out", args.out, "a new file (it exists; sbtv ymd never "
                              "replaces a file)")
        check_writable(args.out, "--out")
    veh = resolve_vehicle(args.vehicle, parse_set(args.set))
    mode = point_mode(args)
    arch = resolve(mode, veh)
    tv = arch.steering("front") == "sbtv"
    steers = args.steer if args.steer is not None else (
        _grid("-1500:1500:7") if tv else _grid("-4:4:9"))
    st = YMDSettings(kind=args.kind, betas=tuple(math.radians(b) for b in args.beta),
                     steers=tuple(steers) if tv else tuple(math.radians(s) for s in steers),
                     steer_input="torque_difference" if tv else "road_wheel_angle",
                     radius=args.radius, slip_limits=args.slip_limits,
                     authority=not args.no_authority, solver=args.solver)
    st.steer_input_of(arch)  # refused before any work where the front has no such input
    d = yaw_moment_diagram(veh, mode, speed_kph=args.speed, mu=args.mu, settings=st)
    unit = "N m" if tv else "deg"
    head = (f"{veh.name}  architecture={arch.name}  {args.kind.replace('_', ' ')}  "
            + (f"R={args.radius:g} m" if args.kind == "constant_radius"
               else f"v={args.speed:g} km/h") + f"  mu={args.mu:g}  solver={args.solver}")
    print(head)
    print(f"N / (m g l) (m g l = {d.normaliser / 1e3:.1f} kN m); rows: beta [deg], columns: "
          f"{'torque difference' if tv else 'road-wheel angle'} [{unit}]; - : not converged")
    n = d.matrix() / d.normaliser
    cols = [s if tv else math.degrees(s) for s in d.steers]
    print(f"{'beta':>7} " + " ".join(f"{c:>8.4g}" for c in cols))
    for i, b in enumerate(d.betas):
        print(f"{math.degrees(b):7.2f} " + " ".join(
            f"{v:8.4f}" if np.isfinite(v) else f"{'-':>8}" for v in n[i]))
    trims = [t for t in d.trims if t.success]
    print("trim (N = 0): " + (", ".join(
        f"{(t.steer if tv else math.degrees(t.steer)):.4g} {unit} -> a_y {t.ay:.2f} m/s^2, "
        f"beta {math.degrees(t.beta):.2f} deg" for t in trims) or "none converged"))
    print(f"limit a_y = {d.limit_ay:.3f} m/s^2 (the trim point of largest a_y)")
    su = "N m/N m" if tv else "N m/rad"
    dv = d.derivatives
    print(f"dN/dbeta = {dv['dN_dbeta_straight']:.4g} N m/rad straight, "
          f"{dv['dN_dbeta_limit']:.4g} at the limit; dN/dsteer = "
          f"{dv['dN_dsteer_straight']:.4g} {su} straight, {dv['dN_dsteer_limit']:.4g} at "
          "the limit (along the grid lines)")
    lin = d.linear
    print(f"Milliken's derivatives at straight running: N_beta {lin['N_beta']:.4g} N m/rad, "
          f"N_r {lin['N_r']:.4g} N m s/rad, N_steer {lin['N_steer']:.4g} {su}")
    if d.authority:
        by_beta: dict[float, list[float]] = {}
        for p in d.authority:
            by_beta.setdefault(round(math.degrees(p.beta), 6), []).append(
                p.yaw_moment / d.normaliser)
        print("control authority (N / (m g l) over the torque differences): " + ", ".join(
            f"beta {b:g}: {min(v):.3f}..{max(v):.3f}" for b, v in by_beta.items()))
    print(f"{len(d.grid)} grid points, {d.n_failed} not converged; wall time "
          f"{d.wall_time:.2f} s" + ("; " + "; ".join(d.reasons) if d.reasons else ""))
    if args.out:
        import csv
        from pathlib import Path

        from sbtv.report.export import _replace_with
        from sbtv.study.compute import ymd_table

        tab = ymd_table([d], list(d.grid[0].state), list(d.grid[0].inputs))
        keys = [k for k, v in tab.items() if np.ndim(v) == 1]

        def write(tmp: Path) -> None:  # under a temporary name, renamed when whole
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(keys)
                for r in range(len(tab["point"])):
                    w.writerow([tab[k][r] for k in keys])

        _replace_with(Path(args.out), write)
        print(f"points written to {args.out}")
    return 0 if d.n_failed < len(d.grid) else 1


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``ymd``."""
    p = sub.add_parser("ymd", help="compute one yaw-moment diagram (Milliken moment method; "
                       "quick look)")
    add_operating_options(p, mode="sbw")
    p.add_argument("--solver", default="ipopt", help="NLP solver (see `sbtv solvers list`)")
    p.add_argument("--kind", default="constant_speed",
                   choices=["constant_speed", "constant_radius"])
    p.add_argument("--radius", type=float, default=50.0,
                   help="path radius of --kind constant_radius (m)")
    p.add_argument("--beta", type=_grid, default=_grid("-8:8:9"), metavar="START:STOP:NUM",
                   help="body slip angles (deg; or A,B,C; a leading minus needs the = form: "
                   "--beta=-6:6:5); default -8:8:9")
    p.add_argument("--steer", type=_grid, metavar="START:STOP:NUM",
                   help="road-wheel angles (deg), or for SbTV front torque differences (N "
                   "m); default -4:4:9 deg or -1500:1500:7 N m")
    p.add_argument("--slip-limits", default="none",
                   choices=["none", "drivable", "tight", "off"],
                   help="slip limits of the points (default none: the tyres' whole range)")
    p.add_argument("--no-authority", action="store_true",
                   help="skip the control-authority points")
    add_set_option(p)
    p.add_argument("--out", metavar="CSV", help="write every point to this CSV file")
    p.set_defaults(func=cmd_ymd)
