"""`packtherm reference drive`: a drive log's pack current through the physics cell; the
written drive log's voltage, SOC and temperature are the physics cell's."""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.drivers.csv_log import LogFormatError, read_drive_log, write_drive_log
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.reference import dfn
from packtherm.models.reference import parameters as ref
from packtherm.service.commands.reference.common import (
    AMBIENT_RANGE_C,
    add_common_options,
    check_cooling,
    excursions,
    out_path,
    require_pybamm,
    solve_cached,
)
from packtherm.service.errors import UserError


def register(rsub: argparse._SubParsersAction) -> None:
    d = rsub.add_parser("drive", help="run a drive log's pack current through the physics cell")
    d.add_argument(
        "--from", dest="source", required=True, metavar="DRIVE.csv", help="drive log to replay"
    )
    d.add_argument("--pack", required=True, metavar="160S20P", help="series x parallel cells")
    d.add_argument("--out", required=True, metavar="FILE.csv", help="drive log to write")
    add_common_options(d)
    d.set_defaults(func=run)


def _read_source(source: Path) -> dict[str, np.ndarray]:
    """The drive log, checked for what the physics cell needs (start SOC, temperatures)."""
    try:
        log = read_drive_log(source)
    except LogFormatError as exc:
        raise UserError(str(exc)) from None
    if len(log["time_s"]) < 2:
        raise UserError(f"{source}: a drive log needs at least 2 rows")
    soc0 = float(log["soc_pct"][0]) / 100.0
    if not 0.0 <= soc0 <= 1.0:
        raise UserError(f"{source}: row 2, column soc_pct: {100 * soc0!r} is not in 0..100")
    lo, hi = AMBIENT_RANGE_C
    for col in ("temp_c", "ambient_c"):
        bad = np.nonzero((log[col] < lo) | (log[col] > hi))[0]
        if bad.size:
            raise UserError(
                f"{source}: row {bad[0] + 2}, column {col}: {log[col][bad[0]]!r} is outside "
                f"{lo:g}..{hi:g} degC"
            )
    return log


def run(args: argparse.Namespace) -> int:
    require_pybamm()
    check_cooling(args.cooling)
    try:
        pack = PackLayout.parse(args.pack)
    except ValueError as exc:
        raise UserError(f"--pack: {exc}") from None
    source = Path(args.source)
    log = _read_source(source)
    soc0 = float(log["soc_pct"][0]) / 100.0
    out = out_path(args.out)

    def drive_table(run: dfn.ReferenceRun) -> tuple[Any, dict[str, np.ndarray]]:
        table = dict(log)
        table["voltage_v"] = pack.series * run.voltage_v
        table["soc_pct"] = 100.0 * run.soc
        table["temp_c"] = run.temp_c
        return write_drive_log, table

    solved = solve_cached(
        args,
        out,
        {"what": "drive", "source_sha256": hashlib.sha256(source.read_bytes()).hexdigest(),
         "pack": [pack.series, pack.parallel], "cooling_w_per_k": args.cooling},
        lambda: dfn.run_profile(
            log["time_s"], log["current_a"] / pack.parallel, log["ambient_c"], args.cooling,
            initial_soc=soc0, initial_temp_c=float(log["temp_c"][0]), kind=args.model,
            physics=args.physics,
        ),
        str(source),
        drive_table,
    )  # fmt: skip
    if solved is None:
        return 0
    run, seconds = solved
    print(
        f"{out}: {run.model} cell ({args.physics}) in {pack.series}S{pack.parallel}P, hA {args.cooling:g} W/K, "
        f"{run.time_s[-1] - run.time_s[0]:.0f} s of drive in {seconds:.1f} s; "
        f"cell {run.voltage_v.min():.3f}-{run.voltage_v.max():.3f} V "
        f"({excursions(run.voltage_v)} samples outside {ref.VOLTAGE_MIN_V}-{ref.VOLTAGE_MAX_V} V), "
        f"temperature {run.temp_c[0]:.2f} -> {run.temp_c[-1]:.2f} °C "
        f"(max {run.temp_c.max():.2f}), SOC {soc0:.3f} -> {run.soc[-1]:.3f}"
    )
    return 0
