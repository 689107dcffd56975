"""Drive sets at the edge: drive-log CSVs and reference-drive manifests as `Drive`s.

A manifest (`manifest.json` of `tools/reference_drives.py`) lists per drive its csv
(relative to the manifest), split, pack and cooling hA per cell, and the csv's sha256;
a csv that changed since is refused. Drive logs named on a command line take one pack
and cooling for all.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from packtherm.models.cell.tecm import PackLayout
from packtherm.models.forecast.dataset import SPLITS, DatasetError, Drive, drive_from_table

from .csv_log import LogFormatError, read_drive_log


def read_drive(
    path: str | Path,
    pack: PackLayout,
    cooling_w_per_k: float,
    split: str = "test",
    name: str | None = None,
    info: dict[str, Any] | None = None,
) -> Drive:
    """Read a drive log (the drive-log CSV format, 1 Hz) as a `Drive`."""
    path = Path(path)
    try:
        log = read_drive_log(path)
    except LogFormatError as exc:
        raise DatasetError(str(exc)) from None
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    name = name or path.name.split(".")[0]
    return drive_from_table(log, pack, cooling_w_per_k, split, name, str(path), digest, info)


def load_manifest(path: str | Path, splits: Iterable[str] | None = None) -> list[Drive]:
    """The drives of a reference-drive manifest (all, or those of `splits`), in its order."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: cannot read the manifest ({exc})") from None
    entries = doc.get("drives") if isinstance(doc, dict) else None
    if not isinstance(entries, list):
        raise DatasetError(f"{path}: no 'drives' list")
    wanted = set(splits or SPLITS)
    drives = []
    for k, e in enumerate(entries):
        try:
            split = str(e["split"])
            if split not in SPLITS:
                raise DatasetError(f"{path}: drive {k}: split {split!r} is not one of {SPLITS}")
            if split not in wanted:
                continue
            csv = path.parent / str(e.get("csv", f"{e['name']}.csv"))
            pack = PackLayout.parse(str(e["pack"]))
            cooling = float(e["cooling_w_per_k"])
        except (KeyError, TypeError, ValueError) as exc:
            if isinstance(exc, DatasetError):
                raise
            raise DatasetError(f"{path}: drive {k}: bad or missing field ({exc})") from None
        drive = read_drive(csv, pack, cooling, split, str(e.get("name", csv.stem)), e)
        if e.get("sha256") and e["sha256"] != drive.sha256:
            raise DatasetError(f"{csv}: sha256 differs from the manifest's (rebuilt since?)")
        drives.append(drive)
    return drives
