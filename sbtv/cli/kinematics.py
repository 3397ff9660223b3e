"""``sbtv kinematics``: the kinematics-and-compliance (K&C) table of a vehicle's axles, as a
K&C rig prints it (:mod:`sbtv.model.kc`), and its plots."""

from __future__ import annotations

import argparse
import logging
import math
from pathlib import Path
from typing import Any

from sbtv.cli.args import add_set_option, check_writable, parse_set
from sbtv.conventions import DEFAULT_VEHICLE

log = logging.getLogger(__name__)

_DEG = 180.0 / math.pi
COLUMNS: dict[str, list[tuple[str, str, float, str]]] = {
    "alignment": [
        ("wheel_travel", "travel", 1e3, "{:7.1f}"), ("rack_travel", "rack", 1e3, "{:7.1f}"),
        ("steer", "steer", _DEG, "{:7.2f}"), ("camber", "camber", _DEG, "{:7.2f}"),
        ("toe", "toe", _DEG, "{:7.3f}"), ("caster", "caster", _DEG, "{:7.2f}"),
        ("kpi", "KPI", _DEG, "{:7.2f}"), ("kingpin_offset", "k.off", 1e3, "{:7.1f}"),
        ("scrub_radius", "scrub", 1e3, "{:7.1f}"), ("trail", "trail", 1e3, "{:7.1f}"),
    ],
    "forces and ratios": [
        ("wheel_travel", "travel", 1e3, "{:7.1f}"), ("rack_travel", "rack", 1e3, "{:7.1f}"),
        ("roll_centre", "RC", 1e3, "{:7.1f}"), ("anti_brake", "a.brk", 100.0, "{:7.1f}"),
        ("anti_drive", "a.drv", 100.0, "{:7.1f}"), ("mr_spring", "MR spr", 1.0, "{:7.3f}"),
        ("mr_damper", "MR dmp", 1.0, "{:7.3f}"), ("mr_arb", "MR arb", 1.0, "{:7.3f}"),
        ("wheel_rate", "k_w", 1e-3, "{:7.1f}"),
        ("steering_ratio", "gain", _DEG / 1e3, "{:7.3f}"),
        ("ackermann", "Acker", 100.0, "{:7.1f}"),
    ],
}
"""The printed tables: (quantity, header, display factor, format)."""
UNITS = {"travel": "mm", "rack": "mm", "steer": "deg", "camber": "deg", "toe": "deg",
         "caster": "deg", "KPI": "deg", "k.off": "mm", "scrub": "mm", "trail": "mm",
         "RC": "mm", "a.brk": "%", "a.drv": "%", "MR spr": "-", "MR dmp": "-",
         "MR arb": "-", "k_w": "N/mm", "gain": "deg/mm", "Acker": "%"}
LEGEND = ("travel: wheel-centre travel (bump > 0); rack: rack travel (> 0 steers left); "
          "camber > 0 top out; toe > 0 toe-in; k.off: kingpin offset at wheel-centre height; "
          "scrub: scrub radius; trail: mechanical trail; RC: roll-centre height; a.brk: "
          "anti-dive (front) / anti-lift (rear) braking; a.drv: anti-lift (front) / "
          "anti-squat (rear) driving through inboard motors; MR: motion ratio per wheel "
          "travel; k_w: spring wheel rate; gain: left-wheel steer per rack travel; Acker: "
          "Ackermann share. Left corner; definitions in sbtv/model/kc.py.")


def _format(table: Any, columns: list[tuple[str, str, float, str]]) -> list[str]:
    head = " ".join(f"{h:>7}" for _, h, _, _ in columns)
    units = " ".join(f"{'[' + UNITS[h] + ']':>7}" for _, h, _, _ in columns)
    rows = [head, units]
    n = len(table.values["wheel_travel"])
    for i in range(n):
        cells = []
        for name, _, factor, fmt in columns:
            v = float(table.values[name][i]) * factor
            cells.append(f"{'-':>7}" if not math.isfinite(v) else fmt.format(v))
        rows.append(" ".join(cells))
    return rows


def _axles(veh: Any, which: str) -> list[str]:
    return ["front", "rear"] if which == "both" else [which]


def cmd_kinematics(args: argparse.Namespace) -> int:
    """Print (and with ``--plot`` draw) the K&C tables of a vehicle."""
    from sbtv.errors import ConfigError
    from sbtv.model.kc import kc_table
    from sbtv.model.params import load_vehicle

    if args.plot:
        check_writable(Path(args.plot) / "kc.png", "--plot")
    if not 0 < args.travel <= 0.2:
        raise ConfigError("sbtv kinematics", "--travel", "a wheel travel in (0, 0.2] m",
                          args.travel)
    if not 3 <= args.rows <= 201:
        raise ConfigError("sbtv kinematics", "--rows", "a row count in [3, 201]", args.rows)
    overrides = parse_set(args.set)
    if args.kinematics != "vehicle":
        overrides.update({f"{a}.kinematics": args.kinematics for a in ("front", "rear")})
    veh = load_vehicle(args.vehicle, overrides)
    tables = []
    for axle in _axles(veh, args.axle):
        ax = getattr(veh, axle)
        kind = ax.linkage if ax.kinematics == "hardpoints" else "kingpin axis"
        sweeps = ["travel"] + (["rack"] if axle == "front" or
                               veh.architecture.rear_steering != "fixed" else [])
        for sweep in sweeps:
            t = kc_table(veh, axle, sweep, n=args.rows, travel=args.travel)
            tables.append(t)
            what = ("against wheel travel, rack at centre" if sweep == "travel" else
                    "against rack travel, at design height")
            print(f"\n{veh.name} {axle} axle ({ax.kinematics}: {kind}), {what}")
            for title, cols in COLUMNS.items():
                print(f"  {title}")
                for line in _format(t, cols):
                    print("  " + line)
    print("\n" + LEGEND)
    if args.plot:
        from sbtv.problem.plotting import plot_kc

        paths = plot_kc(veh, tables, Path(args.plot))
        for p in paths:
            print(f"plot written to {p}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``kinematics``."""
    kin = sub.add_parser("kinematics", help="kinematics-and-compliance (K&C) table of the "
                         "axles, against wheel travel and rack travel")
    kin.add_argument("--vehicle", default=DEFAULT_VEHICLE,
                     help="bundled vehicle name or path to a vehicle TOML file")
    add_set_option(kin)
    kin.add_argument("--kinematics", choices=("vehicle", "hardpoints", "kingpin"),
                     default="vehicle", help="the vehicle file's own kinematics, or both "
                     "axles' set to this")
    kin.add_argument("--axle", choices=("front", "rear", "both"), default="both")
    kin.add_argument("--travel", type=float, default=0.08,
                     help="wheel travel either side of design (m)")
    kin.add_argument("--rows", type=int, default=9, help="rows per table")
    kin.add_argument("--plot", metavar="DIR", help="write kc_<axle>_<sweep>.png there")
    kin.set_defaults(func=cmd_kinematics)
