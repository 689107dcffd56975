"""The behaviour-variable table CSV: one row per driver x district (paper Tables 4-7).

Header ``driver,district,`` + the seven `FEATURE_NAMES`; labels are text, the rest
numbers. `packtherm styles --table` reads it and `packtherm styles DRIVE.csv ...`
writes it (``features.csv``), so a drive analysis can be re-run or edited as a table.
The paper's values ship as ``deploy/examples/paper-driver-table.csv``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from packtherm.drivers.csv_log import LogFormatError, read_csv_rows
from packtherm.models.style.features import FEATURE_NAMES
from packtherm.service.errors import UserError

LABEL_COLUMNS = ("driver", "district")
# Decimals written per variable: beyond the paper's (1, 2, 3) so a re-read loses nothing
# that matters for the PCA.
_DIGITS = {"mean_speed_kmh": 4, "max_speed_kmh": 4, "idle_ratio": 6}


@dataclass(frozen=True)
class FeatureTable:
    drivers: tuple[str, ...]
    districts: tuple[str, ...]
    values: NDArray[np.float64]  # rows x FEATURE_NAMES


def read_feature_table(path: str | Path) -> FeatureTable:
    """Read and check a feature table; errors name the file, row (header = 1) and column."""
    path = Path(path)
    try:
        header, rows = read_csv_rows(path)
    except LogFormatError as exc:
        raise UserError(str(exc)) from None
    missing = [c for c in (*LABEL_COLUMNS, *FEATURE_NAMES) if c not in header]
    if missing:
        raise UserError(f"{path}: missing column(s) {', '.join(missing)}")
    index = {c: header.index(c) for c in (*LABEL_COLUMNS, *FEATURE_NAMES)}
    drivers, districts, values = [], [], []
    for rowno, row in rows:
        labels = [row[index[c]].strip() for c in LABEL_COLUMNS]
        for c, text in zip(LABEL_COLUMNS, labels, strict=True):
            if not text:
                raise UserError(f"{path}: row {rowno}, column {c}: empty label")
        drivers.append(labels[0])
        districts.append(labels[1])
        values.append([_number(path, rowno, c, row[index[c]]) for c in FEATURE_NAMES])
    if not values:
        raise UserError(f"{path}: no data rows")
    return FeatureTable(tuple(drivers), tuple(districts), np.asarray(values, dtype=float))


def write_feature_table(path: str | Path, table: FeatureTable) -> None:
    with Path(path).open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow((*LABEL_COLUMNS, *FEATURE_NAMES))
        for driver, district, row in zip(table.drivers, table.districts, table.values, strict=True):
            cells = [f"{x:.{_DIGITS.get(c, 5)}f}" for c, x in zip(FEATURE_NAMES, row, strict=True)]
            w.writerow((driver, district, *cells))


def _number(path: Path, rowno: int, column: str, cell: str) -> float:
    text = cell.strip()
    try:
        value = float(text)
    except ValueError:
        raise UserError(f"{path}: row {rowno}, column {column}: not a number ({text!r})") from None
    if not math.isfinite(value):
        raise UserError(f"{path}: row {rowno}, column {column}: {text!r} is not finite")
    return value
