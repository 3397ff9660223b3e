"""The ``sbtv`` command line."""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Sequence

from sbtv import __version__
from sbtv.errors import ConfigError, SbtvError


def _parse_set(items: Sequence[str]) -> dict[str, float | str]:
    out: dict[str, float | str] = {}
    for item in items:
        if "=" not in item:
            raise ConfigError("<command line>", item, "KEY=VALUE (e.g. front.spacer_width=0.035)")
        key, val = item.split("=", 1)
        try:
            out[key.strip()] = float(val)
        except ValueError:
            out[key.strip()] = val.strip()
    return out


def cmd_vehicle_show(args: argparse.Namespace) -> int:
    """Print the resolved parameters of a vehicle with units and sources."""
    from sbtv.model.params import leaf_spec, load_vehicle
    from sbtv.units import display

    veh = load_vehicle(args.vehicle, _parse_set(args.set or []))
    print(f"vehicle {veh.name}  (values in SI; display unit in brackets where it differs)")
    groups: dict[str, list[str]] = {}
    for path in ["name", *veh.numeric_paths(), "powertrain.driven_axle"]:
        groups.setdefault(path.rsplit(".", 1)[0] if "." in path else "", []).append(path)
    for group, paths in groups.items():
        print(f"\n[{group or 'vehicle'}]")
        for path in paths:
            value = veh.get(path)
            spec = leaf_spec(path).metadata
            unit = spec["unit"]
            if isinstance(value, str):
                shown = value
            else:
                dv, du = display(value, unit)
                shown = f"{value:.6g} {unit}" + (f"  [{dv:.4g} {du}]" if du != unit else "")
            src = "" if path == "name" else veh.sources.get(path, "(no source given)")
            line = f"  {path.rsplit('.', 1)[-1]:<28} {shown:<30}"
            print(line + "  " + src if not args.brief else line)
    print("\n[derived]")
    for name, (value, unit, how) in veh.derived().items():
        dv, du = display(value, unit)
        shown = f"{value:.6g} {unit}" + (f"  [{dv:.4g} {du}]" if du != unit else "")
        print(f"  {name:<36} {shown:<32} {how}")
    return 0


def cmd_vehicle_list(args: argparse.Namespace) -> int:
    """List the bundled vehicles."""
    from sbtv.model.params import bundled_vehicles

    for name in bundled_vehicles():
        print(name)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``sbtv`` command."""
    parser = argparse.ArgumentParser(
        prog="sbtv",
        description="Performance envelopes and steering-system ratings from QSS vehicle NLPs.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=textwrap.dedent("""\
            examples:
              sbtv vehicle show                       # the default vehicle, with sources
              sbtv vehicle show x5_e70_sbtv --set front.spacer_width=0.035
            """),
    )
    parser.add_argument("--version", action="version", version=f"sbtv {__version__}")
    sub = parser.add_subparsers(dest="command")

    veh = sub.add_parser("vehicle", help="inspect vehicle parameter sets")
    vsub = veh.add_subparsers(dest="vehicle_command")
    show = vsub.add_parser("show", help="print resolved parameters with units and sources")
    show.add_argument("vehicle", nargs="?", default="x5_e70_sbtv",
                      help="bundled vehicle name or path to a vehicle TOML file")
    show.add_argument("--set", action="append", metavar="KEY=VALUE",
                      help="override a parameter (SI units), repeatable")
    show.add_argument("--brief", action="store_true", help="omit the sources")
    show.set_defaults(func=cmd_vehicle_show)
    lst = vsub.add_parser("list", help="list bundled vehicles")
    lst.set_defaults(func=cmd_vehicle_list)

    from sbtv import cli_commands

    cli_commands.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sbtv`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "func"):
        parser.print_help()
        return 0 if args.command is None else 2
    try:
        return int(args.func(args) or 0)
    except SbtvError as exc:
        print(f"sbtv: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `sbtv vehicle show | head`
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
