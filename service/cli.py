"""The `packtherm` command line: a thin dispatcher over one module per subcommand."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

from packtherm.models.cell_params import CellParameterError

from .errors import UserError

# Subcommand modules under packtherm.service.commands, each with register(subparsers).
COMMANDS = (
    "cell",
    "drivers",
    "simulate",
    "decode",
    "replay",
    "reference",
    "identify",
    "validate",
    "train",
    "evaluate",
)


def package_version() -> str:
    try:
        return version("packtherm")
    except PackageNotFoundError:  # running from a tree that is not installed
        return "0+unknown"


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="packtherm",
        description="Onboard battery-thermal service: TECM + Kalman estimate, NARX forecast, "
        "pre-cooling advice over Zenoh; offline simulation, identification and analysis.",
    )
    parser.add_argument("--version", action="version", version=f"packtherm {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"packtherm.service.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (UserError, CellParameterError) as exc:
        print(f"packtherm {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
