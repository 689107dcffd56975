"""What `packtherm train` and `packtherm evaluate` share: reading drives and checking options.

Drives come from `--manifest FILE` (each drive's csv, split, pack and cooling from the
reference-drive manifest) and/or drive logs named on the command line, which all take
`--pack` and `--cooling`. Every problem is a `UserError` naming the option and value.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from packtherm.deploy import DEFAULT_CELL, DEFAULT_MODEL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.drive_sets import load_manifest, read_drive
from packtherm.drivers.model_file import load_model
from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.forecast.dataset import DatasetError, Drive
from packtherm.models.forecast.model_arrays import ModelFileError
from packtherm.models.forecast.network import NarxModel
from packtherm.service.errors import UserError


def add_drive_options(p: argparse.ArgumentParser, splits_help: str | None = None) -> None:
    """DRIVE.csv, --manifest, --pack, --cooling, --cell, and --split if `splits_help`."""
    p.add_argument(
        "drives", nargs="*", metavar="DRIVE.csv", help="drive logs (1 Hz, the drive-log CSV format)"
    )
    p.add_argument(
        "--manifest",
        metavar="FILE",
        help="reference-drive manifest.json (drives, splits, packs, cooling)",
    )
    if splits_help:
        p.add_argument("--split", nargs="+", metavar="SPLIT", help=splits_help)
    p.add_argument(
        "--pack", default="160S20P", help="pack layout of the DRIVE.csv logs (default 160S20P)"
    )
    p.add_argument("--cooling", type=float, default=0.0, metavar="W_PER_K",
                   help="hA per cell of the DRIVE.csv logs (default 0: insulated)")  # fmt: skip
    p.add_argument("--cell", help=f"cell YAML (default: bundled {DEFAULT_CELL})")


def pack_of(text: str) -> PackLayout:
    try:
        return PackLayout.parse(text)
    except ValueError as exc:
        raise UserError(f"--pack {text!r}: {exc}") from None


def check_cooling(value: float) -> float:
    if not value >= 0:  # also NaN
        raise UserError(f"--cooling {value!r}: hA per cell must be >= 0 W/K")
    return value


def positive_int(option: str, value: int) -> int:
    if value < 1:
        raise UserError(f"{option} {value!r}: must be >= 1")
    return value


def int_list(option: str, text: str, low: int = 0) -> tuple[int, ...]:
    """'0,1,2' -> (0, 1, 2), increasing integers >= low."""
    try:
        vals = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise UserError(f"{option} {text!r}: need comma-separated integers, e.g. 1,2") from None
    if list(vals) != sorted(set(vals)) or vals[0] < low:
        raise UserError(f"{option} {text!r}: need increasing integers >= {low}")
    return vals


def read_drives(
    args: argparse.Namespace, default_split: str, splits: Sequence[str]
) -> tuple[list[Drive], list[Drive]]:
    """(the manifest's drives of `splits`, the DRIVE.csv logs as `default_split`)."""
    listed: list[Drive] = []
    logs: list[Drive] = []
    try:
        if args.manifest:
            if not Path(args.manifest).is_file():
                raise UserError(f"--manifest {args.manifest!r}: no such file")
            listed = load_manifest(args.manifest, splits)
        if args.drives:
            pack = pack_of(args.pack)
            cooling = check_cooling(args.cooling)
            logs = [read_drive(p, pack, cooling, default_split) for p in args.drives]
    except DatasetError as exc:
        raise UserError(str(exc)) from None
    if not listed and not logs:
        raise UserError(
            "no drives: name DRIVE.csv logs or a --manifest with drives of split "
            + ", ".join(splits)
        )
    return listed, logs


def cell_of(args: argparse.Namespace) -> CellParameters:
    return load_cell_parameters(args.cell or bundled(DEFAULT_CELL))


def model_of(path: str | None, option: str = "--model") -> NarxModel:
    try:
        return load_model(path or bundled(DEFAULT_MODEL))
    except ModelFileError as exc:
        raise UserError(f"{option}: {exc}") from None
