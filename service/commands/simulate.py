"""`packtherm simulate`: drive a cycle with a driver model, write drive.csv, can.log, drive.png.

drive.csv is a drive log with one more column, `district` (A, B or C on the bus route,
empty on the NEDC), so `packtherm styles ... --segments district` splits it; summary.json
holds the printed figures at full precision and where the run left the cell's parameter
grid (also said once on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from packtherm.deploy import DEFAULT_CELL, DEFAULT_DBC, bundled
from packtherm.drivers.can_log import write_can_log
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import write_drive_log
from packtherm.drivers.vehicle_file import load_vehicle
from packtherm.models.cell.excursions import GridExcursions
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.drive.driver import PROFILES
from packtherm.models.drive.simulation import CYCLES, run_drive
from packtherm.models.drive.vehicle import VehicleParameterError
from packtherm.service.errors import UserError
from packtherm.service.offline.notes import warn_grid
from packtherm.service.offline.plot_drive import plot_drive

DEFAULT_VEHICLE = "vehicles/city-bus.yaml"
DEFAULT_CHARGE_S = 300.0


def configure(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Drive a cycle with a driver model, the vehicle's longitudinal dynamics and "
        "the TECM at 1 Hz; write DIR/drive.csv (drive-log format, with each second's district), "
        "DIR/can.log (candump -l at the DBC's cycle times), DIR/drive.png and DIR/summary.json."
    )
    p.add_argument("--cycle", default="bus-route", help=f"{' | '.join(CYCLES)} (default bus-route)")
    p.add_argument("--driver", default="A", help=f"{' | '.join(PROFILES)} (default A)")
    p.add_argument(
        "--ambient", type=float, default=25.0, help="ambient temperature, degC (default 25)"
    )
    p.add_argument(
        "--soc", type=float, default=0.9, help="initial state of charge, 0-1 (default 0.9)"
    )
    p.add_argument("--seed", type=int, default=1, help="route and driver random seed (default 1)")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--vehicle", help=f"vehicle YAML (default: bundled {DEFAULT_VEHICLE})")
    p.add_argument("--cell", help=f"cell-parameter YAML (default: bundled {DEFAULT_CELL})")
    p.add_argument("--dbc", help=f"DBC for can.log (default: bundled {DEFAULT_DBC})")
    p.add_argument("--cooling", type=float, default=0.0,
                   help="pack cooling hA per cell, W/K, towards ambient (default 0: insulated)")  # fmt: skip
    p.add_argument("--charging", type=float, nargs="?", const=DEFAULT_CHARGE_S, default=0.0,
                   metavar="SECONDS", help="opportunity charge at the terminus at --charge-rate "
                   f"(bus-route; default {DEFAULT_CHARGE_S:g} s if given without a value)")  # fmt: skip
    p.add_argument("--charge-rate", type=float, default=2.0, help="charging C-rate (default 2)")
    p.add_argument("--route-scale", type=float, default=1.0,
                   help="scale the route's district lengths (default 1: 7.5 km)")  # fmt: skip
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    if args.cycle not in CYCLES:
        raise UserError(f"--cycle must be one of {', '.join(CYCLES)}, got {args.cycle!r}")
    if args.driver not in PROFILES:
        raise UserError(f"--driver must be one of {', '.join(PROFILES)}, got {args.driver!r}")
    if not 0.0 <= args.soc <= 1.0:
        raise UserError(f"--soc must be between 0 and 1, got {args.soc:g}")
    if not -40.0 <= args.ambient <= 60.0:
        raise UserError(f"--ambient must be between -40 and 60 degC, got {args.ambient:g}")
    if not (math.isfinite(args.cooling) and args.cooling >= 0):
        raise UserError(f"--cooling must be >= 0 W/K and finite, got {args.cooling:g}")
    if args.charging < 0:
        raise UserError(f"--charging must be >= 0 s, got {args.charging:g}")
    if args.charging > 0 and args.cycle != "bus-route":
        raise UserError("--charging needs --cycle bus-route (it charges at the terminus)")
    if not 0 < args.charge_rate <= 5:
        raise UserError(f"--charge-rate must be in (0, 5], got {args.charge_rate:g}")
    if not 0.05 <= args.route_scale <= 10:
        raise UserError(f"--route-scale must be between 0.05 and 10, got {args.route_scale:g}")
    if args.seed < 0:
        raise UserError(f"--seed must be >= 0, got {args.seed}")
    for flag in ("vehicle", "cell", "dbc"):
        path = getattr(args, flag)
        if path is not None and not Path(path).is_file():
            raise UserError(f"--{flag}: no such file {path}")


def run(args: argparse.Namespace) -> int:
    _check(args)
    try:
        vehicle = load_vehicle(args.vehicle or bundled(DEFAULT_VEHICLE))
    except VehicleParameterError as exc:
        raise UserError(str(exc)) from None
    cell = load_cell_parameters(args.cell or bundled(DEFAULT_CELL))
    dbc = args.dbc or bundled(DEFAULT_DBC)
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out: cannot create {out} ({exc.strerror})") from None
    tecm = Tecm(cell, PackLayout(vehicle.pack_series, vehicle.pack_parallel), args.cooling)
    profile = PROFILES[args.driver]

    show = sys.stderr.isatty()
    total = 1180 if args.cycle == "nedc" else None  # a route ends when the bus arrives
    with tqdm(desc="simulate", unit=" s", total=total, disable=not show, leave=False) as bar:
        result, districts = run_drive(
            args.cycle, profile, vehicle, tecm, args.soc, args.ambient, args.seed,
            route_scale=args.route_scale, charging_s=args.charging,
            charge_c_rate=args.charge_rate, progress=lambda t: bar.update(1),
        )  # fmt: skip
    table: dict[str, Any] = dict(result.table, district=districts)  # "" on the NEDC
    write_drive_log(out / "drive.csv", table)
    frames = write_can_log(table, dbc, out / "can.log")
    title = (
        f"{args.cycle}, driver {args.driver}, {vehicle.name}, ambient {args.ambient:g} °C, "
        f"SOC {args.soc:g}, seed {args.seed}"
    )
    plot_drive(table, out / "drive.png", title, districts, result.charging)

    grid = GridExcursions(cell)
    grid.add_many(
        table["soc_pct"] / 100.0, table["temp_c"], table["current_a"] / tecm.pack.parallel
    )
    summary = _summary(args, vehicle.name, tecm, result, table, frames, grid)
    (out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    temp = table["temp_c"]
    limited = f", pack power-limited {result.power_limited_s} s" if result.power_limited_s else ""
    per_km = summary["energy_kwh_per_km"]
    print(
        f"{args.cycle}/{args.driver}: {table['time_s'][-1]:.0f} s, {result.distance_km:.2f} km, "
        + (f"{per_km:.3f} kWh/km, " if per_km is not None else "")
        + f"temperature {temp[0]:.2f} -> {temp[-1]:.2f} °C "
        f"(rise {temp[-1] - temp[0]:+.3f} K, peak {temp.max():.2f} °C), "
        f"SOC {table['soc_pct'][0]:.1f} -> {table['soc_pct'][-1]:.1f} %, {frames} CAN frames"
        f"{limited} -> {out}"
    )
    warn_grid(args.command, grid)
    return 0


def _summary(args, vehicle_name, tecm, result, table, frames, grid) -> dict:
    """summary.json: what the run was and what it gave (full precision)."""
    temp = table["temp_c"]
    per_km = result.drive_energy_kwh / result.distance_km if result.distance_km > 0 else None
    return {
        "schema": "packtherm.simulate-summary/1",
        "cycle": args.cycle,
        "driver": args.driver,
        "vehicle": vehicle_name,
        "cell": args.cell or DEFAULT_CELL,
        "pack": str(tecm.pack),
        "ambient_c": args.ambient,
        "soc_start": args.soc,
        "seed": args.seed,
        "cooling_w_per_k": args.cooling,
        "duration_s": float(table["time_s"][-1]),
        "distance_km": result.distance_km,
        "drive_energy_kwh": result.drive_energy_kwh,
        "energy_kwh_per_km": per_km,
        "temp_start_c": float(temp[0]),
        "temp_end_c": float(temp[-1]),
        "temp_peak_c": float(temp.max()),
        "soc_end_pct": float(table["soc_pct"][-1]),
        "power_limited_s": result.power_limited_s,
        "can_frames": frames,
        "grid_excursions": grid.to_dict(),
    }
