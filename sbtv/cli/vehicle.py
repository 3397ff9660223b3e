"""``sbtv vehicle show|list``: inspect vehicle parameter sets."""

from __future__ import annotations

import argparse

from sbtv.cli.args import add_set_option, parse_set
from sbtv.conventions import DEFAULT_VEHICLE


def cmd_vehicle_show(args: argparse.Namespace) -> int:
    """Print the resolved parameters of a vehicle with units and sources."""
    from sbtv.model.derived import derived_quantities
    from sbtv.model.params import all_leaf_paths, leaf_spec, load_vehicle
    from sbtv.units import display

    veh = load_vehicle(args.vehicle, parse_set(args.set))
    print(f"vehicle {veh.name}  (values in SI; display unit in brackets where it differs)")
    groups: dict[str, list[str]] = {}
    numeric = veh.numeric_paths()
    structural = [p for p in all_leaf_paths() if p not in numeric and p != "name"]
    for path in ["name", *numeric, *structural]:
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
    for name, (value, unit, how) in derived_quantities(veh).items():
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


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``vehicle show`` and ``vehicle list``."""
    veh = sub.add_parser("vehicle", help="inspect vehicle parameter sets")
    vsub = veh.add_subparsers(dest="vehicle_command")
    show = vsub.add_parser("show", help="print resolved parameters with units and sources")
    show.add_argument("vehicle", nargs="?", default=DEFAULT_VEHICLE,
                      help="bundled vehicle name or path to a vehicle TOML file")
    add_set_option(show)
    show.add_argument("--brief", action="store_true", help="omit the sources")
    show.set_defaults(func=cmd_vehicle_show)
    lst = vsub.add_parser("list", help="list bundled vehicles")
    lst.set_defaults(func=cmd_vehicle_list)
