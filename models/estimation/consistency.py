"""How much a quantised temperature sensor can tell about the cooling: a limit for any estimator.

A 1 degC reading that stays on one value for twenty minutes says only that the cell stayed
inside that band. Every cooling factor whose TECM trajectory also stays inside the bands
the sensor reported (within a margin for the model's own error) explains the readings
equally well, so nothing that sees only those readings can tell them apart. For any two
such trajectories T_a and T_b and any estimate e, RMS(e - T_a) + RMS(e - T_b) >=
RMS(T_a - T_b) (triangle inequality), so whatever an estimator does, it is at least
RMS(T_a - T_b) / 2 off for one of them: `minimax_rmse_k`, the largest such half-distance
over the consistent pairs. The benchmark reports it where the cooling is mis-set, to show
which misses are the sensor's and which are the filter's.

Every hypothesis gets the resistance and capacity it is told (give it the true ones: a
bound for an estimator that already knows them is a bound for one that must learn them),
the same start and the same inputs; only hA differs.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN


@dataclass(frozen=True)
class CoolingConsistency:
    """Which hA factors explain the readings, and what their disagreement costs."""

    factors: NDArray[np.float64]  # tried, as multiples of the given hA
    consistent: NDArray[np.bool_]  # per factor: every reading explained within the margin
    temp_c: NDArray[np.float64]  # (factors, ticks) trajectories
    worst_excess_k: NDArray[np.float64]  # per factor: largest distance outside a band
    minimax_rmse_k: float  # half the largest RMS distance between two consistent trajectories
    pair: tuple[float, float]  # the two factors that set it

    @property
    def consistent_range(self) -> tuple[float, float]:
        """Smallest and largest consistent factor (NaN, NaN when none is)."""
        ok = self.factors[self.consistent]
        return (float(ok.min()), float(ok.max())) if ok.size else (np.nan, np.nan)


def cooling_consistency(
    cell: CellParameters,
    pack: PackLayout,
    cooling_w_per_k: float,
    time_s: NDArray[np.float64],
    pack_current_a: NDArray[np.float64],
    ambient_c: NDArray[np.float64],
    readings_c: NDArray[np.float64],
    start_soc: float,
    start_temp_c: float,
    step_k: float,
    margin_k: float = 0.05,
    factors: NDArray[np.float64] | None = None,
) -> CoolingConsistency:
    """Run the TECM for each hA factor and test it against every reading's band.

    `readings_c` are the quantised sensor values (NaN: no reading that tick); a trajectory
    is consistent when it never lies more than `margin_k` outside the band [r - q/2,
    r + q/2] of a reading. Default factors: 2^(-2 ... 3) in 1/8 octaves.
    """
    if step_k <= 0:
        raise ValueError(f"step_k must be > 0 (a quantised sensor), got {step_k}")
    grid = 2.0 ** np.arange(-2.0, 3.0001, 0.125) if factors is None else np.asarray(factors)
    cell_current = np.asarray(pack_current_a, dtype=float) / pack.parallel
    amb_k = np.asarray(ambient_c, dtype=float) + KELVIN
    reading = np.asarray(readings_c, dtype=float)
    seen = np.isfinite(reading)
    temps = np.empty((len(grid), len(time_s)))
    excess = np.empty(len(grid))
    for k, f in enumerate(grid):
        tecm = Tecm(cell, pack, cooling_w_per_k * float(f))
        traj = tecm.simulate(time_s, cell_current, tecm.rest_state(start_soc, start_temp_c), amb_k)
        temps[k] = traj.temp_k - KELVIN
        outside = np.abs(temps[k][seen] - reading[seen]) - 0.5 * step_k
        excess[k] = max(float(np.max(outside, initial=0.0)), 0.0)
    ok = excess <= margin_k
    best, pair = 0.0, (np.nan, np.nan)
    idx = np.flatnonzero(ok)
    for a, b in combinations(idx, 2):
        half = 0.5 * float(np.sqrt(np.mean((temps[a] - temps[b]) ** 2)))
        if half > best:
            best, pair = half, (float(grid[a]), float(grid[b]))
    return CoolingConsistency(grid, ok, temps, excess, best, pair)
