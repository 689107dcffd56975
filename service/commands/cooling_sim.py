"""`packtherm cooling-sim`: the pack's cooling in closed loop, thermostat vs precool vs oracle.

Each drive log's current runs through the plant (a TECM of another physics than the
service's cell file, `deploy/cells/lfp-20ah-fast-kinetics.yaml`, with its passive hA to
ambient), cooled by a chiller (`models.cooling.chiller`) that each controller commands
(docs/cooling.md). Writes DIR/cooling.json and DIR/cooling-<drive>.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.deploy import PLANT_CELL, bundled
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.csv_log import LogFormatError, read_drive_log
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.cooling.chiller import ChillerSpec
from packtherm.models.cooling.loop import VEHICLE_SENSOR, CoolingCase, DriveLoad
from packtherm.service.errors import UserError
from packtherm.service.offline.cooling_precool import precool_config
from packtherm.service.offline.cooling_report import (
    CONTROLLERS,
    CoolingSetup,
    run_drive_controllers,
)
from packtherm.service.offline.plot_cooling import plot_cooling

SCHEMA = "packtherm.cooling/1"
PASSIVE_W_PER_K = 0.1  # per cell: a closed pack box, ~8 m2 at ~10 W/m2K for 800 cells


def configure(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Run a thermostat, the service's own pre-cooling (estimate + forecast + advice, as "
        "`packtherm run` computes it) and a perfect-foresight oracle on a chiller cooling a "
        "plant of another physics than the service's cell file, over each drive's current; "
        "write DIR/cooling.json (kelvin-minutes above the limit, peak, chiller energy, "
        "switches, lead times, false starts) and DIR/cooling-<drive>.png."
    )
    p.add_argument("drives", nargs="+", metavar="DRIVE.csv", help="drive logs (drive-log CSV)")
    p.add_argument("--pack", default="160S5P", help="pack layout (default 160S5P)")
    p.add_argument("--ambient-c", type=float,
                   help="ambient, degC (default: each drive log's first ambient_c)")  # fmt: skip
    p.add_argument("--start-c", type=float, default=30.0, help="pack start, degC (default 30)")
    p.add_argument("--limit-c", type=float, default=35.0, help="upper limit, degC (default 35)")
    p.add_argument("--chiller-kw", type=float, default=ChillerSpec.max_cooling_w / 1000.0,
                   help="the chiller's maximum cooling (not electric) power, kW (default "
                   f"{ChillerSpec.max_cooling_w / 1000:g}; COP {ChillerSpec.cop:g})")  # fmt: skip
    p.add_argument("--controllers", default=",".join(CONTROLLERS),
                   help=f"comma-separated, of {', '.join(CONTROLLERS)} (default all)")  # fmt: skip
    p.add_argument("--plant-cell", help=f"the plant's cell file (default: bundled {PLANT_CELL})")
    p.add_argument("--passive-w-per-k", type=float, default=PASSIVE_W_PER_K,
                   help=f"passive hA per cell to ambient, W/K (default {PASSIVE_W_PER_K:g})")  # fmt: skip
    p.add_argument("--sensor-lag-s", type=float, default=VEHICLE_SENSOR.lag_s,
                   help="the CAN temperature sensor's first-order lag behind the cells, s "
                   f"(default {VEHICLE_SENSOR.lag_s:g}; 1 degC steps, "
                   f"{VEHICLE_SENSOR.noise_k:g} K noise)")  # fmt: skip
    p.add_argument("--sensor-noise-k", type=float, default=VEHICLE_SENSOR.noise_k,
                   help=f"its noise before the quantisation, K (default {VEHICLE_SENSOR.noise_k:g})")  # fmt: skip
    p.add_argument("--charge-notice-s", type=float, default=0.0,
                   help="tell precool each charge of the drive (standing still, charging, "
                   ">= 60 s) this many seconds before it starts, as a timetable would "
                   "(a ChargePlan each tick; default 0: never)")  # fmt: skip
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a setting of the service's configuration for precool, dotted as in "
                   "its file (e.g. precool.sigma_margin=3, forecast.advice_scenario=aggressive); "
                   "repeatable")  # fmt: skip
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> tuple[PackLayout, tuple[str, ...]]:
    try:
        pack = PackLayout.parse(args.pack)
    except ValueError as exc:
        raise UserError(f"--pack: {exc}") from None
    names = tuple(n.strip() for n in args.controllers.split(",") if n.strip())
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown or not names:
        raise UserError(
            f"--controllers must name some of {', '.join(CONTROLLERS)}, got {args.controllers!r}"
        )
    for flag in ("ambient_c", "start_c", "limit_c"):
        v = getattr(args, flag)
        if v is not None and not (math.isfinite(v) and -40.0 <= v <= 80.0):
            raise UserError(f"--{flag.replace('_', '-')} must be within -40..80 degC, got {v:g}")
    if not (math.isfinite(args.chiller_kw) and 1.0 <= args.chiller_kw <= 100.0):
        raise UserError(f"--chiller-kw must be within 1..100 kW, got {args.chiller_kw:g}")
    if not (math.isfinite(args.passive_w_per_k) and 0.0 <= args.passive_w_per_k <= 100.0):
        raise UserError(
            f"--passive-w-per-k must be within 0..100 W/K, got {args.passive_w_per_k:g}"
        )
    for flag, top in (
        ("sensor_lag_s", 600.0),
        ("sensor_noise_k", 5.0),
        ("charge_notice_s", 3600.0),
    ):
        v = getattr(args, flag)
        if not (math.isfinite(v) and 0.0 <= v <= top):
            raise UserError(f"--{flag.replace('_', '-')} must be within 0..{top:g}, got {v:g}")
    for path in [*args.drives, args.plant_cell]:
        if path is not None and not Path(path).is_file():
            raise UserError(f"no such file: {path}")
    return pack, names


def _settings(items: list[str]) -> dict[str, Any]:
    """--set KEY=VALUE items as config overrides (a number, true/false, or the text)."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or "." not in key.strip(" ."):
            raise UserError(f"--set must look like section.key=value, got {item!r}")
        v: Any = value.strip()
        try:
            v = float(v)
        except ValueError:
            v = {"true": True, "false": False}.get(v.lower(), v)
        out[key.strip()] = v
    return out


def _load(path: str, ambient_c: float | None) -> tuple[DriveLoad, float]:
    try:
        table = read_drive_log(path)
    except LogFormatError as exc:
        raise UserError(str(exc)) from None
    amb = float(table["ambient_c"][0]) if ambient_c is None else ambient_c
    load = DriveLoad(
        np.asarray(table["time_s"], float), np.asarray(table["current_a"], float),
        np.asarray(table["speed_kmh"], float), np.asarray(table["accel_pedal_pct"], float),
        float(table["soc_pct"][0]) / 100.0,
    )  # fmt: skip
    if not np.all(np.diff(load.time_s) > 0):
        raise UserError(f"{path}: time_s must increase")
    return load, amb


def run(args: argparse.Namespace) -> int:
    pack, names = _check(args)
    cell = load_cell_parameters(args.plant_cell or bundled(PLANT_CELL))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out: cannot create {out} ({exc.strerror})") from None
    chiller = ChillerSpec(max_cooling_w=args.chiller_kw * 1000.0)
    sensor = dataclasses.replace(
        VEHICLE_SENSOR, lag_s=args.sensor_lag_s, noise_k=args.sensor_noise_k
    )
    settings = _settings(args.set)
    if "precool" in names:  # a setting the service refuses: said before any drive runs
        precool_config(pack, args.passive_w_per_k, args.limit_c, chiller, sensor, settings)
    setup = CoolingSetup(
        Tecm(cell, pack, args.passive_w_per_k),
        chiller,
        sensor,
        service_settings=settings,
        charge_notice_s=args.charge_notice_s,
    )
    drives: list[dict[str, Any]] = []
    for path in args.drives:
        load, amb = _load(path, args.ambient_c)
        case = CoolingCase(amb, args.start_c, args.limit_c)
        traces, entries = run_drive_controllers(setup, load, case, names)
        stem = _stem(path)
        plot = f"cooling-{stem}.png"
        title = f"{stem}: ambient {amb:g} °C, start {case.start_c:g} °C, {pack}"
        plot_cooling(traces, case.limit_c, out / plot, title)
        drives.append({"drive": str(path), "name": stem, "ambient_c": amb,
                       "duration_s": float(load.time_s[-1] - load.time_s[0]),
                       "plot": plot, "controllers": entries})  # fmt: skip
        line = ", ".join(
            f"{n} {e['kelvin_minutes_above_limit']:.3f} K min {e['chiller_energy_kwh']:.3f} kWh"
            for n, e in entries.items()
        )
        print(f"{stem}: {line}", file=sys.stdout)
    doc = {
        "schema": SCHEMA,
        "pack": str(pack),
        "plant": {
            "cell": cell.name,
            "passive_w_per_k_per_cell": args.passive_w_per_k,
            "pack_thermal_mass_j_per_k": pack.cells * cell.thermal_mass_j_per_k,
        },
        "chiller": dataclasses.asdict(chiller),
        "sensor": dataclasses.asdict(sensor),
        "start_c": args.start_c,
        "limit_c": args.limit_c,
        "service_settings": settings,
        "charge_notice_s": args.charge_notice_s,
        "drives": drives,
    }
    (out / "cooling.json").write_text(json.dumps(doc, indent=1) + "\n")
    print(f"-> {out / 'cooling.json'}")
    return 0


def _stem(path: str) -> str:
    """A drive's name: its file's, or its folder's for a `simulate` drive.csv."""
    p = Path(path)
    name = p.name.removesuffix(".gz").removesuffix(".csv")
    return p.parent.name if name == "drive" and p.parent.name else name
