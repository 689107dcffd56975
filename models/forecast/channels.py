"""The raw input channels of a forecast and the named features a NARX model may use.

Raw channels are what the 1 Hz loop has each tick, at pack level and in the units of the
drive log (discharge current positive, SOC as a fraction): `CHANNELS`, the column order of
every raw block in this package. A model names its inputs from `FEATURES`, each a
function of a raw block and the vehicle (`FeatureContext`: pack layout and cooling), so
the same model file runs on a 160S5P and a 160S20P pack: per-cell current is pack current
/ parallel, per-cell voltage is pack voltage / series.

The paper's six inputs (eq. 23: I, U, V, a, SOC, AP) are `PAPER_INPUTS`. The products
(`current_cell_sq_a2`, `power_cell_w`, `current_soc_a`) are there because a cell's heat is
close to linear in them (Bernardi: I (U_H(SOC) - U), with R0 I^2 inside), which a network
of seven ReLU units cannot build from I and U alone.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import PackLayout

CHANNELS = (
    "current_a",  # pack current, A, discharge positive
    "voltage_v",  # pack terminal voltage, V
    "speed_kmh",
    "accel_mps2",
    "soc",  # state of charge, 0-1
    "pedal_pct",  # accelerator pedal, %
    "ambient_c",  # ambient / coolant temperature, degC
)
I_CURRENT, I_VOLTAGE, I_SPEED, I_ACCEL, I_SOC, I_PEDAL, I_AMBIENT = range(len(CHANNELS))

PAPER_INPUTS = ("current_pack_a", "voltage_pack_v", "speed_kmh", "accel_mps2", "soc", "pedal_pct")


@dataclass(frozen=True)
class FeatureContext:
    """What turns pack channels into cell features: the pack layout and hA per cell (W/K)."""

    pack: PackLayout
    cooling_w_per_k: float = 0.0


Feature = Callable[[NDArray[np.float64], FeatureContext], NDArray[np.float64]]


def _cell_i(raw: NDArray[np.float64], ctx: FeatureContext) -> NDArray[np.float64]:
    return raw[:, I_CURRENT] / ctx.pack.parallel


def _cell_u(raw: NDArray[np.float64], ctx: FeatureContext) -> NDArray[np.float64]:
    return raw[:, I_VOLTAGE] / ctx.pack.series


FEATURES: dict[str, Feature] = {
    "current_pack_a": lambda r, c: r[:, I_CURRENT],
    "voltage_pack_v": lambda r, c: r[:, I_VOLTAGE],
    "current_cell_a": _cell_i,
    "voltage_cell_v": _cell_u,
    "current_cell_abs_a": lambda r, c: np.abs(_cell_i(r, c)),
    "current_cell_sq_a2": lambda r, c: _cell_i(r, c) ** 2,
    "power_cell_w": lambda r, c: _cell_i(r, c) * _cell_u(r, c),
    "current_soc_a": lambda r, c: _cell_i(r, c) * r[:, I_SOC],
    "speed_kmh": lambda r, c: r[:, I_SPEED],
    "accel_mps2": lambda r, c: r[:, I_ACCEL],
    "soc": lambda r, c: r[:, I_SOC],
    "pedal_pct": lambda r, c: r[:, I_PEDAL],
    "ambient_c": lambda r, c: r[:, I_AMBIENT],
    "cooling_w_per_k": lambda r, c: np.full(len(r), float(c.cooling_w_per_k)),
}


def feature_matrix(
    names: Sequence[str], raw: NDArray[np.float64], ctx: FeatureContext
) -> NDArray[np.float64]:
    """(n, len(names)) features of an (n, len(CHANNELS)) raw block."""
    raw = np.asarray(raw, dtype=float)
    if raw.ndim != 2 or raw.shape[1] != len(CHANNELS):
        raise ValueError(f"raw block must be (n, {len(CHANNELS)}), got {raw.shape}")
    out = np.empty((len(raw), len(names)))
    for j, name in enumerate(names):
        out[:, j] = FEATURES[name](raw, ctx)
    return out
