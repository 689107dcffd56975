"""Regenerate the small committed reference data set (tests/data/reference/README.md).

    .venv/bin/python tools/make_test_reference_data.py

Writes `drive_input_160s5p.csv` (a synthetic 600 s stop-and-go drive log of a 160S5P
pack, cells up to ~4C; only its current, ambient and first SOC/temperature matter), then
runs `packtherm reference hppc` at 25 degC and `packtherm reference drive` on it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from packtherm.drivers.csv_log import write_drive_log
from packtherm.service.cli import main

OUT = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference"
PACK_SERIES, PACK_PARALLEL = 160, 5


def synthetic_drive(duration_s: int = 600, ambient_c: float = 25.0) -> dict[str, np.ndarray]:
    """Stop-and-go bus-like drive: 60 s cycles of accelerate / cruise / brake / idle."""
    t = np.arange(0.0, duration_s + 1.0)
    phase = t % 60.0
    accel = np.select([phase < 15, phase < 35, phase < 47], [1.0, 0.0, -1.25], default=0.0)  # m/s^2
    speed_mps = np.clip(np.cumsum(accel), 0.0, None)
    cell_c_rate = np.select(
        [phase < 15, phase < 35, phase < 47],
        [1.0 + 3.0 * phase / 15.0, 0.8, -2.5],
        default=0.05,
    )
    current_a = cell_c_rate * 20.0 * PACK_PARALLEL
    return {
        "time_s": t,
        "speed_kmh": 3.6 * speed_mps,
        "accel_mps2": accel,
        "accel_pedal_pct": np.where(accel > 0, 60.0, np.where(phase < 35, 15.0, 0.0)),
        "current_a": current_a,
        "voltage_v": np.full(t.shape, PACK_SERIES * 3.3),
        "soc_pct": np.full(t.shape, 80.0),
        "temp_c": np.full(t.shape, ambient_c),
        "ambient_c": np.full(t.shape, ambient_c),
    }


def main_() -> None:
    drive_in = OUT / "drive_input_160s5p.csv"
    write_drive_log(drive_in, synthetic_drive())
    main(["reference", "hppc", "--ambient", "25", "--out", str(OUT / "hppc_25c.csv")])
    main(
        [
            "reference", "drive", "--from", str(drive_in), "--pack", "160S5P",
            "--out", str(OUT / "drive_ref_160s5p.csv"),
        ]
    )  # fmt: skip


if __name__ == "__main__":
    main_()
