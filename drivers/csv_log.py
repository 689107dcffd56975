"""Read and write the CSV time-series formats (drive logs, HPPC logs; docs/architecture.md).

A table is a dict of column name -> float numpy array. Reading checks what a user's file
can get wrong and says where: missing columns, non-numeric or NaN cells (file, row,
column), time not strictly increasing. Empty cells read as NaN only in columns the caller
allows to be empty (e.g. an unmapped CAN input).
"""

from __future__ import annotations

import csv
import gzip
import math
from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from packtherm.models.protocols.hppc_log import HPPC_COLUMNS
from packtherm.models.vehicle_inputs import OPTIONAL_INPUTS, VEHICLE_INPUTS

# time, the speed and the acceleration worked out from it, then the other vehicle inputs
DRIVE_COLUMNS = (
    "time_s",
    "speed_kmh",
    "accel_mps2",
    *(name for name in VEHICLE_INPUTS if name != "speed_kmh" and name not in OPTIONAL_INPUTS),
)

# Optional text columns a drive log may carry after DRIVE_COLUMNS (`packtherm simulate`
# writes each second's route district: A, B, C, or empty on the NEDC).
DRIVE_TEXT_COLUMNS = ("district",)

Table = dict[str, NDArray[np.float64]]


class LogFormatError(ValueError):
    """A CSV log is malformed; the message names the file, and the row and column if any."""


# What each CSV time-series format is and which commands read it (for a file handed to a
# command that takes another format)
CSV_FORMATS = {
    "drive log": (
        DRIVE_COLUMNS,
        "packtherm validate, estimate, evaluate, styles and reference drive",
    ),
    "HPPC log": (HPPC_COLUMNS, "packtherm identify"),
}


def csv_format_of(path: str | Path) -> tuple[str, str] | None:
    """(format, the commands that read it) if the file's header is a drive or HPPC log's."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", newline="") as f:
            header = {h.strip() for h in next(csv.reader(f), [])}
    except (OSError, EOFError, UnicodeDecodeError, csv.Error):
        return None
    for name, (columns, readers) in CSV_FORMATS.items():
        if set(columns) <= header:
            return name, readers
    return None


def read_csv_rows(path: str | Path) -> tuple[list[str], list[tuple[int, list[str]]]]:
    """Header (stripped names) and the non-empty data rows with their row numbers.

    Row numbers count the header as row 1, as a spreadsheet shows them. A name ending in
    .gz is read through gzip (long test logs compress ~10x). Unreadable, binary or empty
    files and rows with the wrong number of fields -> `LogFormatError`.
    """
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if not header:
                raise LogFormatError(f"{path}: empty file (no header row)")
            header = [h.strip() for h in header]
            rows = []
            for rowno, row in enumerate(reader, start=2):
                if not row:
                    continue
                if len(row) != len(header):
                    raise LogFormatError(
                        f"{path}: row {rowno} has {len(row)} fields, header has {len(header)}"
                    )
                rows.append((rowno, row))
    except (gzip.BadGzipFile, EOFError):
        raise LogFormatError(f"{path}: not a gzip file, or a truncated one") from None
    except OSError as exc:
        raise LogFormatError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise LogFormatError(f"{path}: not a text CSV file") from None
    return header, rows


def read_table(
    path: str | Path,
    required: Iterable[str],
    optional_empty: Iterable[str] = (),
    check_time: bool = True,
    text_columns: Iterable[str] = (),
) -> Table:
    """Read a CSV with a header row into arrays (required columns checked).

    Required and `optional_empty` columns are numbers (errors name file, row and column);
    `text_columns` (e.g. a district label) are kept as arrays of stripped strings. Any other
    column is extra data the caller does not use: numbers if every cell is one (empty
    cells NaN), otherwise text, and never an error.
    """
    path = Path(path)
    required = list(required)
    may_be_empty = set(optional_empty)
    text = set(text_columns)
    header, rows = read_csv_rows(path)
    missing = [c for c in (*required, *text) if c not in header]
    if missing:
        raise LogFormatError(
            f"{path}: missing column(s) {', '.join(missing)} (columns: {', '.join(header)})"
        )
    checked = set(required) | may_be_empty
    kinds = ["text" if h in text else "number" if h in checked else "extra" for h in header]
    cols: list[list] = [[] for _ in header]
    for rowno, row in rows:
        for k, cell in enumerate(row):
            kind = kinds[k]
            if kind == "number":
                name = header[k]
                cols[k].append(_parse(path, rowno, name, cell, name in may_be_empty))
            else:
                cols[k].append(cell.strip())
    if not rows:
        raise LogFormatError(f"{path}: no data rows")
    table = {}
    for h, kind, c in zip(header, kinds, cols, strict=True):
        if kind == "number":
            table[h] = np.asarray(c, dtype=float)
        elif kind == "text":
            table[h] = np.asarray(c, dtype=str)
        else:
            table[h] = _extra_column(c)
    if check_time and "time_s" in table:
        t = table["time_s"]
        bad = np.nonzero(np.diff(t) <= 0)[0]
        if bad.size:
            r = rows[int(bad[0]) + 1][0]
            raise LogFormatError(
                f"{path}: row {r}, column time_s: time not strictly increasing "
                f"({t[bad[0] + 1]!r} after {t[bad[0]]!r})"
            )
    return table


def _extra_column(cells: list[str]) -> NDArray:
    """A column nobody asked for: floats if every cell is a number or empty, else text."""
    try:
        return np.asarray([float(c) if c else math.nan for c in cells], dtype=float)
    except ValueError:
        return np.asarray(cells, dtype=str)


def _parse(path: Path, rowno: int, column: str, cell: str, may_be_empty: bool) -> float:
    text = cell.strip()
    if not text:
        if may_be_empty:
            return math.nan
        raise LogFormatError(f"{path}: row {rowno}, column {column}: empty value")
    try:
        v = float(text)
    except ValueError:
        raise LogFormatError(
            f"{path}: row {rowno}, column {column}: not a number ({text!r})"
        ) from None
    if not math.isfinite(v):
        raise LogFormatError(f"{path}: row {rowno}, column {column}: {text!r} is not finite")
    return v


def write_table(
    path: str | Path,
    table: Mapping[str, NDArray[np.float64]],
    columns: Iterable[str],
    digits: Mapping[str, int] | None = None,
    default_digits: int = 6,
) -> None:
    """Write `columns` of `table` as CSV, fixed decimals per column (byte-stable output).

    NaN is written as an empty cell (an input that was not available); a column of strings
    is written as text (quoted where CSV needs it).
    """
    columns = list(columns)
    digits = dict(digits or {})
    n = len(next(iter(table[c] for c in columns)))
    cells = []
    for c in columns:
        a = np.asarray(table[c])
        if a.dtype.kind in "USO":
            cells.append([_text_cell(str(x)) for x in a])
        else:
            fmt = f"{{:.{digits.get(c, default_digits)}f}}"
            cells.append(["" if math.isnan(x) else fmt.format(x) for x in a.astype(float)])
    with Path(path).open("w", newline="") as f:
        f.write(",".join(columns) + "\n")
        for r in range(n):
            f.write(",".join(col[r] for col in cells) + "\n")


def _text_cell(text: str) -> str:
    if any(ch in text for ch in ',"\r\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def read_drive_log(path: str | Path, optional_empty: Iterable[str] = ()) -> Table:
    """A drive log (`DRIVE_COLUMNS`); all nine columns required, extra columns kept."""
    return read_table(path, DRIVE_COLUMNS, optional_empty)


def write_drive_log(path: str | Path, table: Mapping[str, NDArray[np.float64]]) -> None:
    """`DRIVE_COLUMNS`, then those of `DRIVE_TEXT_COLUMNS` the table has."""
    write_table(
        path,
        table,
        [*DRIVE_COLUMNS, *(c for c in DRIVE_TEXT_COLUMNS if c in table)],
        digits={"time_s": 3, "speed_kmh": 3, "accel_mps2": 4, "accel_pedal_pct": 2,
                "current_a": 3, "voltage_v": 3, "soc_pct": 4, "temp_c": 4, "ambient_c": 3},
    )  # fmt: skip


def read_hppc_log(path: str | Path) -> Table:
    """An HPPC log (`HPPC_COLUMNS`); all six columns required."""
    return read_table(path, HPPC_COLUMNS)


def write_hppc_log(path: str | Path, table: Mapping[str, NDArray[np.float64]]) -> None:
    write_table(
        path,
        table,
        HPPC_COLUMNS,
        digits={"time_s": 3, "current_a": 4, "voltage_v": 6, "temp_c": 4, "ambient_c": 3,
                "soc_pct": 4},
    )  # fmt: skip
