"""A simulated day of a city bus as a CAN log, for the soak bench (bench/bench_soak.py).

Bus routes one after the other, drivers A, B, C, D in turn, the ambient following the day
from 15 degC at midnight to 45 degC at noon, and a charge at each terminus: 300 s, or
600 s when the SOC is under 50 % (so the SOC stays within the cell's grid). Each route
starts where the one before ended (SOC, RC voltages and the pack temperature carried on),
so the day is one continuous drive. The pack is cooled towards ambient (hA per cell), as
the service is told. Cached by its parameters: building a day takes a few minutes.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np

from packtherm.deploy import DEFAULT_CELL, DEFAULT_DBC, bundled
from packtherm.drivers.can_log import write_can_log
from packtherm.drivers.cell_file import load_cell_parameters
from packtherm.drivers.vehicle_file import load_vehicle
from packtherm.models.cell.tecm import PackLayout, Tecm, TecmState
from packtherm.models.drive.driver import PROFILES
from packtherm.models.drive.simulation import run_drive
from packtherm.models.units import KELVIN

DRIVERS = "ABCD"
COOLING_W_PER_K = 1.0  # per cell, towards ambient (the service's pack.cooling_w_per_k)


def ambient_c(t_s: float) -> float:
    """15 degC at midnight, 45 degC at noon."""
    return 30.0 - 15.0 * math.cos(2.0 * math.pi * t_s / 86400.0)


class _Continued(Tecm):
    """A TECM whose rested start is the state the previous route ended in."""

    start: TecmState | None = None

    def rest_state(self, soc: float, temp_c: float) -> TecmState:
        return self.start if self.start is not None else super().rest_state(soc, temp_c)


def day_table(hours: float = 24.0, seed: int = 1) -> dict[str, np.ndarray]:
    """The day's drive table (1 Hz), routes end to end."""
    vehicle = load_vehicle(bundled("vehicles/city-bus.yaml"))
    cell = load_cell_parameters(bundled(DEFAULT_CELL))
    tecm = _Continued(cell, PackLayout(vehicle.pack_series, vehicle.pack_parallel), COOLING_W_PER_K)
    parts: list[dict[str, np.ndarray]] = []
    t, soc, leg = 0.0, 0.8, 0
    while t < hours * 3600.0:
        charge = 600.0 if soc < 0.5 else 300.0
        amb = ambient_c(t)
        result, _ = run_drive("bus-route", PROFILES[DRIVERS[leg % 4]], vehicle, tecm, soc, amb,
                              seed + leg, charging_s=charge)  # fmt: skip
        table = dict(result.table)
        start = tecm.start
        if start is not None:  # electrify writes the start's SOC and the ambient as sample 0
            table["temp_c"] = table["temp_c"].copy()
            table["temp_c"][0] = start.temp_k - KELVIN
        first = 0 if not parts else 1  # sample 0 of a route is the previous one's last
        part = {k: np.asarray(v, dtype=float)[first:] for k, v in table.items()}
        part["time_s"] = part["time_s"] + t
        parts.append(part)
        t = float(part["time_s"][-1])
        soc = float(table["soc_pct"][-1]) / 100.0
        tecm.start = TecmState(soc, 0.0, 0.0, float(table["temp_c"][-1]) + KELVIN, 0.0)
        leg += 1
    keys = [k for k in parts[0] if all(k in p for p in parts)]
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def day_log(cache: Path, hours: float = 24.0, seed: int = 1) -> tuple[Path, dict]:
    """The day as a candump log under `cache` (made once), and what it holds."""
    key = hashlib.sha256(json.dumps([hours, seed, COOLING_W_PER_K, 1]).encode()).hexdigest()[:12]
    log, info = cache / f"day-{key}.log", cache / f"day-{key}.json"
    if log.is_file() and info.is_file():
        return log, json.loads(info.read_text())
    cache.mkdir(parents=True, exist_ok=True)
    table = day_table(hours, seed)
    frames = write_can_log(table, bundled(DEFAULT_DBC), log)
    summary = {
        "seconds": float(table["time_s"][-1]),
        "frames": frames,
        "temp_c": [float(table["temp_c"].min()), float(table["temp_c"].max())],
        "ambient_c": [float(table["ambient_c"].min()), float(table["ambient_c"].max())],
        "soc_pct": [float(table["soc_pct"].min()), float(table["soc_pct"].max())],
        "charging_s": float(np.sum(table["current_a"] < -1.0)),
        "drivers": DRIVERS,
    }
    info.write_text(json.dumps(summary, indent=1) + "\n")
    return log, summary
