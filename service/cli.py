"""The `packtherm` command line: a thin dispatcher over one module per subcommand.

The names and one-line helps are here, so `packtherm --help` and `--version` import
nothing heavy; a subcommand's module (under `packtherm.service.commands`, its name with `_` for `-`, with
`configure(parser)` and the function it sets as `func`) is imported only when that
subcommand runs or asks for its own help.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

from packtherm.service.errors import (
    EX_CONFIG,
    EX_TEMPFAIL,
    EX_USAGE_ERROR,
    ServiceConfigError,
    UnavailableError,
    UserError,
    one_line,
)

COMMANDS = {
    "cell": "validate a cell-parameter file and summarise it",
    "styles": "driving-style analysis: behaviour variables, PCA, KMO and Bartlett's test "
    "(alias: drivers)",
    "simulate": "simulate a drive (driver + vehicle + TECM) and write drive.csv, can.log, "
    "drive.png",
    "decode": "decode a CAN log or live bus into 1 Hz drive-log samples and print counters",
    "replay": "put a CAN log onto a bus at its recorded pace (like canplayer)",
    "reference": "generate reference data from the PyBaMM physics cell (needs the "
    "'reference' extra)",
    "identify": "identify TECM cell parameters from HPPC logs",
    "validate": "compare the TECM with measured drive logs",
    "estimate": "Kalman-corrected TECM on reference drive logs against their physics truth",
    "train": "train a NARX temperature forecaster on drive logs",
    "evaluate": "score NARX, TECM-forward and baseline forecasts on drives",
    "run": "the onboard service: CAN -> estimate -> forecast -> pre-cooling advice over Zenoh",
    "listen": "show the service's forecasts and pre-cooling advice as they arrive",
    "router": "a depot Zenoh router for the fleet (zenoh in router mode)",
    "dashboard": "the depot's live web page of the fleet's forecasts and pre-cool advice",
    "cooling-sim": "closed-loop pack cooling on drives: thermostat vs the service's pre-cooling "
    "vs a perfect-foresight oracle",
    "demo": "the whole onboard chain on the bundled CAN log (virtual bus, Zenoh on loopback)",
}
ALIASES = {"drivers": "styles"}  # former names, kept for one release
DESCRIPTION = (
    "Onboard battery-thermal service for electric vehicles: CAN in, the Kalman-corrected "
    "thermal equivalent circuit model (TECM), a closed-loop NARX forecast two minutes "
    "ahead, pre-cooling advice over Zenoh; offline, drive simulation, cell identification "
    "from HPPC tests, validation, forecaster training and evaluation, and driving-style "
    "analysis."
)
_ALL = object()


def package_version() -> str:
    try:
        return version("packtherm")
    except PackageNotFoundError:  # running from a tree that is not installed
        return "0+unknown"


def build_parser(only: object = _ALL) -> argparse.ArgumentParser:
    """The parser listing every subcommand; every one configured (the default), only
    `only`, or none (`only=None`: enough for `--help` and `--version`)."""
    parser = argparse.ArgumentParser(prog="packtherm", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"packtherm {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, help_text in COMMANDS.items():
        aliases = [a for a, target in ALIASES.items() if target == name]
        p = sub.add_parser(name, aliases=aliases, help=help_text)
        if only is _ALL or only == name:
            module = importlib.import_module(f"packtherm.service.commands.{name.replace('-', '_')}")
            module.configure(p)
    return parser


def _innermost(
    parser: argparse.ArgumentParser, args: argparse.Namespace
) -> argparse.ArgumentParser:
    """The (sub)parser of the deepest subcommand chosen (`reference hppc`'s, not `reference`'s)."""
    while True:
        action = next(
            (a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None
        )
        chosen = getattr(args, action.dest, None) if action is not None else None
        if action is None or chosen is None:
            return parser
        parser = action.choices[chosen]


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    first = argv[0] if argv else None
    only = ALIASES.get(first, first) if first in COMMANDS or first in ALIASES else None
    parser = build_parser(only)
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # the subcommand's usage, not the top level's
        _innermost(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    import logging

    from packtherm.models.cell.params import CellParameterError

    # warnings (a bus that went away, a state not resumed) as one line naming the command
    logging.basicConfig(level=logging.WARNING, format=f"packtherm {args.command}: %(message)s")

    from packtherm.service import extras

    needs = getattr(args, "needs", ())
    try:
        for name in needs:
            extras.require(name)
        with extras.api_guard(needs):
            return int(args.func(args) or 0)
    except ServiceConfigError as exc:
        print(f"packtherm {args.command}: config error: {one_line(exc)}", file=sys.stderr)
        return EX_CONFIG
    except (UserError, CellParameterError) as exc:
        print(f"packtherm {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return EX_USAGE_ERROR
    except UnavailableError as exc:
        print(f"packtherm {args.command}: unavailable: {one_line(exc)}", file=sys.stderr)
        return EX_TEMPFAIL
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
