"""``sbtv vehicle show|list``: inspect vehicle parameter sets."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from sbtv.cli.args import add_set_option, parse_set
from sbtv.conventions import DEFAULT_VEHICLE


def cmd_vehicle_show(args: argparse.Namespace) -> int:
    """Print the resolved parameters of a vehicle with units and sources."""
    from sbtv.model.derived import derived_quantities
    from sbtv.model.params import all_leaf_paths, leaf_spec, load_vehicle
    from sbtv.units import display

    veh = load_vehicle(args.vehicle, parse_set(args.set))
    print(f"vehicle {veh.name}  (values in SI; display unit in brackets where it differs; "
          "the admissible range in SI; the source)")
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
            src = "" if path == "name" else _printable(
                veh.sources.get(path, "(no source given)"))
            if isinstance(value, str):
                shown = _printable(shown)
            line = f"  {path.rsplit('.', 1)[-1]:<28} {shown:<30}"
            if not isinstance(value, str) and "lo" in spec:
                line += f" {_range_text(spec):<22}"
            law = veh.uncertainties.get(path)
            if law is not None:
                line += f" {_law_text(law)}"
            print(line + "  " + src if not args.brief else line)
    print("\n[derived]")
    for name, (value, unit, how) in derived_quantities(veh).items():
        dv, du = display(value, unit)
        shown = f"{value:.6g} {unit}" + (f"  [{dv:.4g} {du}]" if du != unit else "")
        print(f"  {name:<36} {shown:<32} {how}")
    return 0


def _printable(text: str) -> str:
    """``text`` with control characters shown as escapes (a source string from a vehicle
    file must not move the cursor or colour the terminal: ANSI escapes were printed raw)."""
    import re

    return re.sub(r"[\x00-\x1f\x7f-\x9f]", lambda m: f"\\x{ord(m.group()):02x}", text)


def _law_text(law: Any) -> str:
    """A declared law, e.g. ``uncertain: uniform [0.026, 0.056]`` (SI)."""
    extra = "".join(f", {k} {v:.4g}" for k, v in (("mean", law.mean), ("sd", law.sd),
                                                   ("mode", law.mode)) if v is not None)
    return f"uncertain: {law.dist} [{law.low:.4g}, {law.high:.4g}]{extra}"


def _range_text(spec: Mapping[str, Any]) -> str:
    """A parameter's admissible range as an interval, e.g. ``(0, inf)``, ``[0, 1]``."""
    def num(v: float) -> str:
        return "inf" if v == float("inf") else "-inf" if v == float("-inf") else f"{v:g}"

    lo, hi = spec.get("lo", float("-inf")), spec.get("hi", float("inf"))
    left = "(" if spec.get("lo_open") or lo == float("-inf") else "["
    right = ")" if spec.get("hi_open") or hi == float("inf") else "]"
    return f"range {left}{num(lo)}, {num(hi)}{right}"


def cmd_vehicle_init(args: argparse.Namespace) -> int:
    """Write a commented vehicle file to start from: the bundled default's every value with
    its unit and source, renamed; validated by loading it back."""
    from importlib import resources
    from pathlib import Path

    from sbtv.conventions import NAME_RULE, is_name
    from sbtv.errors import ConfigError
    from sbtv.model.params import load_vehicle

    if not is_name(args.name):
        raise ConfigError("sbtv vehicle init", "NAME", NAME_RULE, args.name)
    out = Path(args.out) if args.out else Path(f"{args.name}.toml")
    if out.exists() and not args.overwrite:
        raise ConfigError(str(out), "<file>", "a new file (it exists: --overwrite replaces it)")
    text = resources.files("sbtv.model").joinpath(f"data/{DEFAULT_VEHICLE}.toml").read_text()
    lines = text.splitlines()
    body = [f'name = "{args.name}"' if ln.startswith("name = ") else ln for ln in lines]
    head = [
        f"# {args.name}: a vehicle for sbtv, started from the bundled {DEFAULT_VEHICLE}.",
        "# Edit the values (SI units; { value = 7.0, unit = \"deg\" } and \"mm\" are read too)",
        "# and replace each source with yours; `sbtv vehicle show " + str(out) + "` checks the",
        "# file and lists every parameter with its unit, range and source. Every key is",
        "# described by `sbtv vehicle show` and in sbtv/model/params.py.",
        "#",
    ]
    out.write_text("\n".join(head + body) + "\n")
    load_vehicle(out)  # the file must load as written
    print(f"vehicle file written to {out} (a copy of {DEFAULT_VEHICLE} named {args.name})")
    return 0


def cmd_vehicle_list(args: argparse.Namespace) -> int:
    """List the bundled vehicles."""
    from sbtv.model.params import bundled_vehicles

    for name in bundled_vehicles():
        print(name)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``vehicle show``, ``vehicle list`` and ``vehicle init``."""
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
    ini = vsub.add_parser("init", help="write a commented vehicle file to start from")
    ini.add_argument("name", help="the vehicle's name (letters, digits, _ and -)")
    ini.add_argument("--out", help="file to write (default NAME.toml)")
    ini.add_argument("--overwrite", action="store_true", help="replace an existing file")
    ini.set_defaults(func=cmd_vehicle_init)
