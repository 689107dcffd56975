"""The forecasters a NARX has to beat: persistence, trend, and the TECM run forward.

- persistence: the temperature stays as it is now.
- trend: the least-squares slope of the last `window_s` seconds of the temperature
  estimate, extended.
- TECM-forward: packtherm's physics model (`packtherm.models.cell.tecm`) run ahead from the
  estimator's state (SOC, U_RC1, U_RC2, with the forecast's start temperature) on a
  scenario's future pack current; with the true future current it is the physics floor.
  For `heat-average` it holds the mean heat the TECM computes for the history window's
  logged current (run from a rested cell at the window's first SOC and temperature; the
  RC branches' starting charge changes a five-minute mean heat little).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm, TecmState
from packtherm.models.units import KELVIN

from .channels import I_AMBIENT, I_CURRENT, I_SOC
from .thermal import integrate_heat


def persistence(temp_now_c: float, horizon_s: int) -> NDArray[np.float64]:
    return np.full(horizon_s, float(temp_now_c))


def trend(
    temps_c: NDArray[np.float64], temp_now_c: float, horizon_s: int, window_s: int = 60
) -> NDArray[np.float64]:
    """Extend the slope of the last `window_s` s (the last value replaced by `temp_now_c`)."""
    y = np.asarray(temps_c[-(window_s + 1) :], dtype=float).copy()
    if len(y) < 2:
        return persistence(temp_now_c, horizon_s)
    y[-1] = temp_now_c
    x = np.arange(len(y), dtype=float)
    x -= x.mean()
    slope = float(np.dot(x, y - y.mean()) / np.dot(x, x))
    return temp_now_c + slope * np.arange(1.0, horizon_s + 1.0)


class TecmForward:
    """The TECM run ahead on a scenario's pack current (one cell standing for the pack)."""

    name = "tecm-forward"

    def __init__(self, cell: CellParameters, pack: PackLayout, cooling_w_per_k: float) -> None:
        self.tecm = Tecm(cell, pack, cooling_w_per_k)
        self.pack = pack
        self.cooling_w_per_k = cooling_w_per_k

    def run(
        self, state: TecmState, current_now_a: float, future: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Temperatures (degC) at the H ticks of `future` (raw block) from `state` (cell)."""
        h = len(future)
        p = self.pack.parallel
        current = np.empty(h + 1)
        current[0] = current_now_a / p
        current[1:] = future[:, I_CURRENT] / p
        amb = np.empty(h + 1)
        amb[0] = future[0, I_AMBIENT]
        amb[1:] = future[:, I_AMBIENT]
        traj = self.tecm.simulate(np.arange(h + 1.0), current, state, amb + KELVIN)
        return traj.temp_k[1:] - KELVIN

    def window_heat_w(
        self,
        raw: NDArray[np.float64],
        temps_c: NDArray[np.float64],
        mask: NDArray[np.bool_] | None = None,
    ) -> float:
        """Mean cell heat rate (W) the TECM gives for a history block's logged current (over
        the steps `mask`, aligned to the block's end, selects)."""
        if len(raw) < 2:
            return 0.0
        start = self.tecm.rest_state(float(raw[0, I_SOC]), float(temps_c[0]))
        traj = self.tecm.simulate(
            np.arange(float(len(raw))),
            raw[:, I_CURRENT] / self.pack.parallel,
            start,
            raw[:, I_AMBIENT] + KELVIN,
        )
        heat = traj.heat_w[1:]
        if mask is not None and len(mask) >= len(heat) and mask[len(mask) - len(heat) :].any():
            heat = heat[mask[len(mask) - len(heat) :]]
        return float(np.mean(heat))

    def hold_heat(
        self, temp_now_c: float, heat_w: float, ambient_c: float, horizon_s: int
    ) -> NDArray[np.float64]:
        """Temperatures under a constant cell heat rate."""
        return integrate_heat(
            temp_now_c,
            np.full(horizon_s, heat_w),
            np.full(horizon_s, ambient_c),
            self.cooling_w_per_k,
            self.tecm.cell.thermal_mass_j_per_k,
        )
