"""`packtherm styles`: driving-style analysis (paper section 3) of drive logs or a table.

    packtherm styles DRIVE.csv [...] [--segments COLUMN] --out DIR
    packtherm styles --table FEATURES.csv --out DIR

`packtherm drivers` is the same command under its former name, kept as an alias for one
release.

Each drive log is one driver (named by the file's stem, or by its folder's name when the
stems repeat, as in out/A/drive.csv, out/B/drive.csv); with ``--segments`` it is split
into districts by a column of labels (numbers or text, e.g. ``A``/``B``/``C``; each row
holds the label of its segment). Every (driver, district) gives one row of the seven
behaviour variables, and the rows go through PCA with KMO and Bartlett's test.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from packtherm.drivers.csv_log import LogFormatError, Table, read_table
from packtherm.models.style.features import (
    BUS,
    CAR,
    FEATURE_NAMES,
    FeatureError,
    FeatureSettings,
    StyleThresholds,
    aggressive_mask,
    behaviour_features,
    segment_features,
)
from packtherm.models.style.pca import PcaError, PcaResult, principal_components
from packtherm.service.cli import ALIASES
from packtherm.service.errors import UserError
from packtherm.service.offline.style_report import DriveTrace, StyleSetup, write_report
from packtherm.service.offline.style_table import (
    FeatureTable,
    read_feature_table,
    write_feature_table,
)

COMMAND = "styles"
OLD_NAME = next(old for old, new in ALIASES.items() if new == COMMAND)  # an alias for a release
REQUIRED = ("time_s", "speed_kmh", "accel_mps2")
WHOLE_DRIVE = "all"


def configure(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Classify driving style (paper Table 3), extract the seven behaviour "
        "variables per driver x district (Tables 4-7) and run PCA with KMO and Bartlett's "
        "test (Tables 8-10). Writes report.json, report.md and PNG plots into --out."
    )
    p.add_argument("drives", nargs="*", metavar="DRIVE.csv", help="drive logs, one per driver")
    p.add_argument("--table", metavar="FEATURES.csv", help="a ready table of the seven variables")
    p.add_argument("--segments", metavar="COLUMN", help="drive-log column with district labels")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (created)")
    p.add_argument(
        "--vehicle", choices=("bus", "car"), default="bus",
        help="style threshold: bus +/-1 m/s^2 (paper Table 3), car +/-2 m/s^2",
    )  # fmt: skip
    p.add_argument(
        "--threshold", type=float, metavar="M_S2", help="style threshold (overrides --vehicle)"
    )
    p.add_argument(
        "--dead-band", type=float, default=FeatureSettings.dead_band_mps2, metavar="M_S2",
        help="|a| above which a sample counts as accelerating/decelerating (default %(default)s)",
    )  # fmt: skip
    p.add_argument(
        "--idle-speed", type=float, default=FeatureSettings.idle_speed_kmh, metavar="KMH",
        help="speed below which a sample is idle (default %(default)s)",
    )  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.command == OLD_NAME:
        print(f"note: 'packtherm {OLD_NAME}' is now 'packtherm {COMMAND}'", file=sys.stderr)
    if bool(args.drives) == bool(args.table):
        raise UserError("give drive logs (DRIVE.csv ...) or --table FEATURES.csv, exactly one")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    if args.table:
        if args.segments:
            raise UserError("--segments applies to drive logs, not to --table")
        table = read_feature_table(args.table)
        result = _pca(table, hint="add rows to the table")
        paths = write_report(out, args.table, table, result)
    else:
        setup = _setup(args)
        logs = [Path(p) for p in args.drives]
        drives = [
            (name, *_read_drive(path, args.segments))
            for name, path in zip(_driver_names(logs), logs, strict=True)
        ]
        traces = [
            DriveTrace(
                name,
                log["time_s"],
                log["speed_kmh"],
                aggressive_mask(log["accel_mps2"], setup.thresholds),
                labels,
            )
            for name, log, labels in drives
        ]
        table = _feature_rows(drives, setup.settings)
        out.mkdir(parents=True, exist_ok=True)
        write_feature_table(out / "features.csv", table)
        hint = "give more drive logs" + ("" if args.segments else " or split them with --segments")
        result = _pca(table, hint=hint)
        paths = [
            out / "features.csv",
            *write_report(out, ", ".join(args.drives), table, result, traces, setup),
        ]
    print(
        f"{result.n_samples} rows: KMO {result.kmo:.3f}, Bartlett chi2 {result.bartlett_chi2:.3f} "
        f"(df {result.bartlett_df}, p {result.bartlett_p:.3g}), "
        f"{result.n_components_kaiser} component(s) with eigenvalue > 1"
    )
    for p in paths:
        print(f"  wrote {p}")
    return 0


def _setup(args: argparse.Namespace) -> StyleSetup:
    try:
        if args.threshold is not None:
            thresholds = StyleThresholds.symmetric(args.threshold)
        else:
            thresholds = BUS if args.vehicle == "bus" else CAR
        return StyleSetup(thresholds, FeatureSettings(args.dead_band, args.idle_speed))
    except FeatureError as exc:
        raise UserError(str(exc)) from None


def _read_drive(path: Path, segments: str | None) -> tuple[Table, list[str] | None]:
    """The log's columns and, with --segments, its per-row segment labels."""
    if segments is None:
        try:
            log, labels = read_table(path, REQUIRED), None
        except LogFormatError as exc:
            raise UserError(str(exc)) from None
    else:
        log, labels = _read_with_labels(path, segments)
    negative = np.flatnonzero(log["speed_kmh"] < 0)
    if negative.size:
        k = int(negative[0])
        raise UserError(
            f"{path}: row {k + 2}, column speed_kmh: negative speed ({log['speed_kmh'][k]!r})"
        )
    return log, labels


def _read_with_labels(path: Path, column: str) -> tuple[Table, list[str]]:
    """Read a log whose `column` holds segment labels (numbers or text such as A/B/C)."""
    try:
        table = read_table(path, REQUIRED, text_columns=(column,))
    except LogFormatError as exc:
        raise UserError(str(exc)) from None
    return table, table[column].tolist()


def _driver_names(paths: list[Path]) -> list[str]:
    """Each log's file stem; if those repeat (out/A/drive.csv, out/B/drive.csv, as
    `packtherm simulate` writes them), its folder's name; else its path without suffix."""
    for names in ([p.stem for p in paths], [p.resolve().parent.name for p in paths]):
        if len(set(names)) == len(names) and all(names):
            return names
    return [str(p.with_suffix("")) for p in paths]


def _feature_rows(
    drives: list[tuple[str, Table, list[str] | None]], settings: FeatureSettings
) -> FeatureTable:
    """One row per (driver, district); a log without --segments is one district, "all"."""
    drivers, districts, values = [], [], []
    for name, log, labels in drives:
        speed, accel = log["speed_kmh"], log["accel_mps2"]
        try:
            if labels is None:
                per = {WHOLE_DRIVE: behaviour_features(speed, accel, settings)}
            else:
                by_label = segment_features(speed, accel, np.asarray(labels), settings)
                per = {str(label): feats for label, feats in by_label.items()}
        except FeatureError as exc:
            raise UserError(f"driver {name}: {exc}") from None
        for district, feats in per.items():
            drivers.append(name)
            districts.append(str(district))
            values.append([feats[n] for n in FEATURE_NAMES])
    return FeatureTable(tuple(drivers), tuple(districts), np.asarray(values, dtype=float))


def _pca(table: FeatureTable, hint: str) -> PcaResult:
    try:
        return principal_components(table.values, FEATURE_NAMES)
    except PcaError as exc:
        raise UserError(f"PCA: {exc} ({hint})") from None
