"""Argument helpers shared by every command group: ``--set`` overrides and the options of
one operating point, with the choices built from :mod:`sbtv.conventions`."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sbtv.conventions import DEFAULT_VEHICLE, MODES
from sbtv.errors import ConfigError

SLIP_PRESET_NAMES = ("drivable", "tight", "off")
"""The slip-limit presets offered on the command line (sbtv.problem.qss.SLIP_PRESETS; a test
checks that the two agree, so the CLI need not import CasADi to build its parser)."""


def parse_set(items: Sequence[str] | None) -> dict[str, float | str]:
    """``KEY=VALUE`` overrides from ``--set`` options: a number in SI units or with a unit
    (``front.spacer_width=35mm``, ``front.kingpin.caster_angle=7deg``: the units the display
    uses, :data:`sbtv.units.INPUT_UNITS`), a string for a structural key."""
    from sbtv.model.params import all_leaf_paths, leaf_spec
    from sbtv.units import parse_quantity

    out: dict[str, float | str] = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigError("--set", item, "KEY=VALUE (e.g. front.spacer_width=35mm)")
        key, val = (s.strip() for s in item.split("=", 1))
        if key not in all_leaf_paths():
            import difflib

            near = difflib.get_close_matches(key, all_leaf_paths(), n=2, cutoff=0.6)
            hint = f"did you mean {', '.join(near)}" if near else "see `sbtv vehicle show`"
            raise ConfigError("--set", key, f"a vehicle parameter ({hint})")
        meta = leaf_spec(key).metadata
        if "options" in meta:
            out[key] = val
            continue
        try:
            out[key] = parse_quantity(val, meta["unit"])
        except ValueError as exc:
            raise ConfigError("--set", key, str(exc), val) from None
    return out


def point_mode(args: argparse.Namespace) -> Any:
    """The mode name, or the Architecture of ``--architecture`` (validated: which key, what
    was expected)."""
    if not getattr(args, "architecture", None):
        return args.mode
    from sbtv.errors import ConfigError
    from sbtv.model.architecture import from_table

    table: dict[str, str] = {"name": "cli"}
    for item in str(args.architecture).split(","):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--architecture", item, "KEY=VALUE pairs separated by commas")
        table[key.strip()] = value.strip()
    return from_table(table, "--architecture", "architecture")


def add_set_option(p: argparse.ArgumentParser, what: str = "a vehicle parameter") -> None:
    """The repeatable ``--set KEY=VALUE`` option."""
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help=f"override {what}: SI, or with a unit (35mm, 7deg, 12kN, 84kW, "
                   "30kN/m), repeatable")


def _speed(text: str) -> float:
    """``--speed`` in km/h (argparse reports a ValueError as an invalid value)."""
    from sbtv.units import speed_kph

    try:
        return speed_kph(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: a speed in km/h, or with a unit (50kph, 50km/h, 13.9m/s)") from None


def add_point_options(p: argparse.ArgumentParser) -> None:
    """Vehicle, mode, speed, friction, slip limits, solver, overrides and a plot file."""
    add_operating_options(p)
    p.add_argument("--slip-limits", default="drivable", choices=list(SLIP_PRESET_NAMES),
                   help="drivability slip-limit preset")
    p.add_argument("--solver", default="ipopt", help="NLP solver (see `sbtv solvers list`)")
    add_set_option(p)
    p.add_argument("--plot", metavar="PNG", help="write a plot to this file (its folder must "
                   "exist)")


def add_operating_options(p: argparse.ArgumentParser, mode: str = "sbtv") -> None:
    """Vehicle, mode or architecture (default ``mode``), speed and friction."""
    p.add_argument("--vehicle", default=DEFAULT_VEHICLE, help="bundled name or TOML path")
    p.add_argument("--mode", default=mode, choices=[*MODES, "vehicle"],
                   help="a thesis mode, or the vehicle file's own [architecture] (default: "
                   "%(default)s)")
    p.add_argument("--architecture", metavar="KEY=VALUE,...",
                   help="any actuator architecture instead of --mode, e.g. "
                   "front_steering=sbw,front_drive=individual,rear_drive=individual (keys: "
                   "front_steering, rear_steering, front_drive, rear_drive, brakes; "
                   "docs/architectures.md)")
    p.add_argument("--speed", type=_speed, default=50.0,
                   help="speed: km/h, or with a unit (50kph, 50km/h, 13.9m/s)")
    p.add_argument("--mu", type=float, default=1.0, help="road friction coefficient")


def check_writable(target: str | Path, key: str) -> None:
    """Refuse, before any work, an output ``target`` (a file or a folder to be made) whose
    nearest existing folder sbtv cannot write: a file is made there and removed again
    (permission bits say nothing to root, nor about a read-only mount or /proc)."""
    import os
    import tempfile

    p = Path(target).expanduser().absolute()
    folder = p if p.is_dir() else p.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    try:
        fd, probe = tempfile.mkstemp(prefix=".sbtv-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ConfigError(key, str(target), f"a path in a folder sbtv can write ({folder}: "
                          f"{exc.strerror or exc})") from None


def check_plot_path(path: str | None) -> None:
    """Refuse, before any work, a ``--plot`` file whose folder does not exist, that is a
    folder, or whose extension matplotlib cannot write (``x.xyz`` failed after the envelope
    was computed; a folder ``DIR`` was written as ``DIR.png`` and reported as ``DIR``)."""
    if path:
        from pathlib import Path

        from matplotlib.figure import Figure

        p = Path(path).expanduser()
        parent = p.resolve().parent
        if not parent.is_dir():
            raise ConfigError("--plot", path, f"a file in an existing folder ({parent} does "
                              "not exist)")
        if p.is_dir():
            raise ConfigError("--plot", path, "a file name (this is a folder)")
        check_writable(p, "--plot")
        kinds = sorted(Figure().canvas.get_supported_filetypes())
        if p.suffix.lstrip(".").lower() not in kinds:
            raise ConfigError("--plot", path, f"a file ending in one of "
                              f"{', '.join('.' + k for k in kinds)}")
