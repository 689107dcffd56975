"""`packtherm estimate DRIVE.csv [...] --pack 160S5P --cooling W_PER_K --out DIR`.

Runs the Kalman-corrected TECM (`packtherm.models.estimation`) over reference drive logs
whose `temp_c` and `soc_pct` are the physics truth: the estimator gets the log's pack
current, pack voltage and ambient, a cell temperature sensor made from the truth (step,
noise, lag, offset, dropouts as given) and a BMS SOC made from the truth, and a TECM of the
cell as `--perturb` mis-sets it; the open-loop TECM runs the same mis-set cell from the
same start. Per drive, DIR/<drive>/ gets estimate.csv, report.json and estimate.png; DIR/
summary.json lists them all.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

from packtherm.deploy import DEFAULT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import LogFormatError, read_drive_log, write_table
from packtherm.drivers.yaml_file import read_yaml_mapping
from packtherm.models.cell.excursions import GridExcursions
from packtherm.models.cell.tecm import PackLayout
from packtherm.models.estimation import EstimatorConfig, EstimatorConfigError
from packtherm.models.estimation.replay import (
    COLUMNS,
    BmsSpec,
    Perturbation,
    SensorSpec,
    replay_drive,
)
from packtherm.service.errors import UserError
from packtherm.service.offline.notes import warn, warn_grid
from packtherm.service.offline.plot_estimate import plot_estimate

_DIGITS = {"time_s": 3, "temp_est_sigma_k": 5, "soc_est_sigma_pct": 4, "r_scale_est": 5,
           "cooling_scale_est": 5, "capacity_scale_est": 5, "sensor_offset_est_k": 4, "innovation_voltage_mv": 3,
           "resets": 0}  # fmt: skip


def configure(p: argparse.ArgumentParser) -> None:
    p.description = __doc__.splitlines()[0] if __doc__ else None
    p.add_argument("drives", nargs="+", metavar="DRIVE.csv", help="reference drive logs")
    p.add_argument("--cell", help=f"cell YAML (default: bundled {DEFAULT_CELL})")
    p.add_argument("--pack", default="160S20P", help="pack layout, e.g. 160S5P (default 160S20P)")
    p.add_argument("--cooling", type=float, default=0.0, metavar="W_PER_K",
                   help="hA per cell towards the ambient (default 0: insulated)")  # fmt: skip
    p.add_argument("--sensor-step", type=float, default=1.0, metavar="K",
                   help="temperature sensor quantisation step (default 1.0; 0: none)")  # fmt: skip
    p.add_argument("--sensor-noise-k", type=float, default=0.0, metavar="K",
                   help="sensor noise before the quantisation, 1-sigma (default 0)")  # fmt: skip
    p.add_argument("--sensor-lag-s", type=float, default=0.0, metavar="S",
                   help="sensor first-order lag time constant (default 0)")  # fmt: skip
    p.add_argument("--sensor-offset-k", type=float, default=0.0, metavar="K",
                   help="sensor offset, unknown to the estimator (default 0)")  # fmt: skip
    p.add_argument("--learn-offset-k", type=float, default=0.0, metavar="SIGMA",
                   help="let the estimator learn a sensor offset of this prior 1-sigma "
                   "(default 0: it trusts the sensor's calibration)")  # fmt: skip
    p.add_argument("--dropout-s", action="append", default=[], metavar="A:B",
                   help="sensor reads nothing from A to B seconds (repeatable)")  # fmt: skip
    p.add_argument("--perturb", default="", metavar="r=1.3,capacity=0.9,cooling=0.5",
                   help="mis-set the cell the estimator and the open loop get")  # fmt: skip
    p.add_argument("--soc-start-error", type=float, default=0.0, metavar="PCT",
                   help="start the estimator and open loop this many SOC %% off")  # fmt: skip
    p.add_argument("--bms-soc", choices=("on", "off"), default="on",
                   help="use the BMS SOC as a measurement (default on)")  # fmt: skip
    p.add_argument("--bms-soc-error-pct", type=float, default=0.5, metavar="PCT",
                   help="BMS SOC error, 1-sigma, slowly wandering (default 0.5)")  # fmt: skip
    p.add_argument("--bms-soc-resolution-pct", type=float, default=0.5, metavar="PCT",
                   help="BMS SOC signal resolution (default 0.5)")  # fmt: skip
    p.add_argument("--config", metavar="FILE.yaml",
                   help="estimator settings (EstimatorConfig fields) overriding the defaults")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="sensor and BMS noise seed (default 0)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs (faster)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=run)


def parse_perturb(text: str) -> Perturbation:
    """'r=1.3,capacity=0.9,cooling=0.5' -> Perturbation; UserError naming the bad part."""
    values: dict[str, float] = {}
    for part in filter(None, (s.strip() for s in text.split(","))):
        key, sep, val = part.partition("=")
        key = key.strip()
        if not sep or key not in ("r", "capacity", "cooling"):
            raise UserError(f"--perturb: expected r=, capacity= or cooling=, got {part!r}")
        try:
            f = float(val)
        except ValueError:
            raise UserError(f"--perturb: {key} must be a number, got {val.strip()!r}") from None
        if not (math.isfinite(f) and f > 0):
            raise UserError(f"--perturb: {key} must be > 0, got {val.strip()}")
        values[key] = f
    return Perturbation(**values)


def parse_dropouts(items: list[str]) -> tuple[tuple[float, float], ...]:
    out = []
    for item in items:
        a, sep, b = item.partition(":")
        try:
            lo, hi = float(a), float(b)
        except ValueError:
            raise UserError(f"--dropout-s: expected A:B in seconds, got {item!r}") from None
        if not sep or not (math.isfinite(lo) and math.isfinite(hi)) or hi < lo:
            raise UserError(f"--dropout-s: expected A:B with A <= B, got {item!r}")
        out.append((lo, hi))
    return tuple(out)


def _nonneg(name: str, value: float) -> float:
    if not (math.isfinite(value) and value >= 0):
        raise UserError(f"{name}: must be a finite number >= 0, got {value}")
    return value


def build_config(args: argparse.Namespace) -> EstimatorConfig:
    """The estimator's settings: what a data sheet tells it about the sensor, the BMS SOC
    on or off, and a settings file on top."""
    overrides: dict[str, Any] = {}
    if args.config:
        overrides = read_yaml_mapping(args.config, UserError)
    base = EstimatorConfig()
    noise = max(args.sensor_noise_k, base.sensor_noise_k)
    try:
        cfg = base.replace(
            sensor_step_k=args.sensor_step,
            sensor_noise_k=noise,
            sensor_lag_s=args.sensor_lag_s,
            sensor_offset_sigma_k=args.learn_offset_k,
            use_soc_bms=args.bms_soc == "on",
        )
        return cfg.replace(**overrides) if overrides else cfg
    except (EstimatorConfigError, TypeError) as exc:
        raise UserError(f"{args.config or 'estimator settings'}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    try:
        pack = PackLayout.parse(args.pack)
    except ValueError as exc:
        raise UserError(f"--pack: {exc}") from None
    _nonneg("--cooling", args.cooling)
    _nonneg("--sensor-step", args.sensor_step)
    _nonneg("--sensor-noise-k", args.sensor_noise_k)
    _nonneg("--sensor-lag-s", args.sensor_lag_s)
    _nonneg("--learn-offset-k", args.learn_offset_k)
    _nonneg("--bms-soc-error-pct", args.bms_soc_error_pct)
    _nonneg("--bms-soc-resolution-pct", args.bms_soc_resolution_pct)
    if not math.isfinite(args.sensor_offset_k):
        raise UserError(f"--sensor-offset-k: must be finite, got {args.sensor_offset_k}")
    if not (math.isfinite(args.soc_start_error) and abs(args.soc_start_error) <= 100):
        raise UserError(f"--soc-start-error: must be within +-100 %, got {args.soc_start_error}")
    perturb = parse_perturb(args.perturb)
    sensor = SensorSpec(
        args.sensor_step, args.sensor_noise_k, args.sensor_lag_s, args.sensor_offset_k,
        parse_dropouts(args.dropout_s),
    )  # fmt: skip
    bms = BmsSpec(args.bms_soc_error_pct, 600.0, args.bms_soc_resolution_pct)
    config = build_config(args)
    cell = load_cell_parameters(args.cell or bundled(DEFAULT_CELL))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    summary = []
    grid = GridExcursions(cell)
    for path in args.drives:
        try:
            log = read_drive_log(path)
        except LogFormatError as exc:
            raise UserError(str(exc)) from None
        res = replay_drive(log, cell, pack, args.cooling, config, sensor, bms, perturb,
                           args.soc_start_error, args.seed)  # fmt: skip
        drive_grid = GridExcursions(cell)  # where the estimate's state left the cell's grid
        drive_grid.add_many(
            res.table["soc_est_pct"] / 100.0,
            res.table["temp_est_c"],
            log["current_a"] / pack.parallel,
        )
        grid.merge(drive_grid)
        name = Path(path).name.removesuffix(".gz").removesuffix(".csv")
        d = out / name
        d.mkdir(parents=True, exist_ok=True)
        write_table(d / "estimate.csv", res.table, COLUMNS, _DIGITS, default_digits=4)
        report = {
            "schema": "packtherm.estimate-report/1",
            "drive": str(path),
            "cell": args.cell or DEFAULT_CELL,
            "pack": str(pack),
            "cooling_w_per_k": args.cooling,
            "config": config.to_dict(),
            **res.report,
            "grid_excursions": drive_grid.to_dict(),
        }
        (d / "report.json").write_text(json.dumps(report, indent=1) + "\n")
        if not args.no_plot:
            plot_estimate(
                res.table, d / "estimate.png", f"{name} ({pack}, {args.perturb or 'nominal'})"
            )
        t = res.report["temperature_k"]
        print(
            f"{name}: temperature RMSE sensor {t['sensor']['rmse']:.3f} K, open loop "
            f"{t['open_loop']['rmse']:.3f} K, estimate {t['estimate']['rmse']:.3f} K "
            f"(max {t['estimate']['max']:.3f} K); SOC RMSE {res.report['soc_pct']['estimate']['rmse']:.2f} %; "
            f"r_scale {res.report['end']['r_scale']:.3f}; {res.report['cost_per_tick_us']['median']:.0f} us/tick"
        )
        warn_factors(args.command, name, res.report["end"], str(pack), args.cooling)
        summary.append({"drive": str(path), "dir": name, **{k: res.report[k] for k in
                        ("temperature_k", "soc_pct", "end", "resets", "cost_per_tick_us")},
                        "grid_excursions": drive_grid.to_dict()})  # fmt: skip
    doc = {"drives": summary, "grid_excursions": grid.to_dict()}
    (out / "summary.json").write_text(json.dumps(doc, indent=1) + "\n")
    warn_grid(args.command, grid)
    return 0


# a learned factor this far from 1 is more than ageing or identification error (the
# benches' mis-set cells learn 1/1.3 and up to 2 on hA): the inputs likely do not match
FACTOR_BAND = (0.5, 2.0)
_FACTOR_HINTS = (
    ("r_scale", "resistance", "--cell and --pack ({pack})"),
    ("capacity_scale", "capacity", "--cell and --pack ({pack})"),
    ("cooling_scale", "cooling", "--cooling ({cooling:g} W/K per cell)"),
)


def warn_factors(command: str, drive: str, end: dict, pack: str, cooling: float) -> None:
    """One warning per learned factor outside `FACTOR_BAND`, naming what to check."""
    lo, hi = FACTOR_BAND
    for key, what, check in _FACTOR_HINTS:
        f = end.get(key, 1.0)
        if not lo < f < hi:
            hint = check.format(pack=pack, cooling=cooling)
            warn(command, f"{drive}: learned {what} factor {f:.2f}, outside {lo:g}-{hi:g}: "
                          f"check {hint} against this drive")  # fmt: skip
