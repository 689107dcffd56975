"""The `packtherm` command line: a thin dispatcher over one module per subcommand."""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version

from packtherm.models.cell.params import CellParameterError

from .errors import EX_CONFIG, EX_USAGE_ERROR, ServiceConfigError, UserError

# Subcommand modules under packtherm.service.commands, each with register(subparsers).
COMMANDS = (
    "cell", "styles", "simulate", "decode", "replay", "reference", "identify", "validate",
    "estimate", "train", "evaluate", "run", "listen", "router", "demo",
)  # fmt: skip


def package_version() -> str:
    try:
        return version("packtherm")
    except PackageNotFoundError:  # running from a tree that is not installed
        return "0+unknown"


ALIASES = {"drivers": "styles"}  # former names, kept for one release


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The parser with every subcommand, or with `only` that one (each command's module
    is imported to register it: the service should not load what plotting needs)."""
    parser = argparse.ArgumentParser(
        prog="packtherm",
        description="Onboard battery-thermal service for electric vehicles: CAN in, the "
        "Kalman-corrected thermal equivalent circuit model (TECM), a closed-loop NARX "
        "forecast two minutes ahead, pre-cooling advice over Zenoh; offline, drive "
        "simulation, cell identification from HPPC tests, validation, forecaster training "
        "and evaluation, and driving-style analysis.",
    )
    parser.add_argument("--version", action="version", version=f"packtherm {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS if only is None else (only,):
        importlib.import_module(f"packtherm.service.commands.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    first = argv[0] if argv else None
    only = ALIASES.get(first, first) if first in COMMANDS or first in ALIASES else None
    parser = build_parser(only)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except ServiceConfigError as exc:
        print(f"packtherm {args.command}: config error: {exc}", file=sys.stderr)
        return EX_CONFIG
    except (UserError, CellParameterError) as exc:
        print(f"packtherm {args.command}: error: {exc}", file=sys.stderr)
        return EX_USAGE_ERROR
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
