"""The lumped thermal step the heat-form NARX and the heat-average scenario integrate.

T(t) = T_amb + (T(t-1) - T_amb) e^{-x} + q dt / (m c) (1 - e^{-x}) / x,  x = hA dt / (m c)

exact for a constant heat rate q over the step, as `packtherm.models.cell.tecm` does it (one
cell's mass m c, hA per cell towards the ambient). `heat_from_temperature` inverts it:
the mean heat rate that moved a logged temperature from one sample to the next, which is
what the heat-form NARX learns to predict.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import affine_scan


def thermal_factors(
    cooling_w_per_k: float, thermal_mass_j_per_k: float, dt_s: float = 1.0
) -> tuple[float, float]:
    """(decay, k_per_w): T1 = T_amb + (T0 - T_amb) decay + q k_per_w."""
    x = cooling_w_per_k * dt_s / thermal_mass_j_per_k
    if x < 1e-8:
        decay, g = 1.0 - x, 1.0 - 0.5 * x
    else:
        decay, g = math.exp(-x), -math.expm1(-x) / x
    return decay, dt_s / thermal_mass_j_per_k * g


def heat_from_temperature(
    temp_c: NDArray[np.float64],
    ambient_c: NDArray[np.float64],
    cooling_w_per_k: float,
    thermal_mass_j_per_k: float,
    dt_s: float = 1.0,
) -> NDArray[np.float64]:
    """Mean heat rate (W) over each step of a 1 Hz temperature series; index 0 is NaN.

    The ambient of step n -> n+1 is the one at its end (as `Tecm.simulate` uses it).
    """
    t = np.asarray(temp_c, dtype=float)
    a = np.asarray(ambient_c, dtype=float)
    decay, k = thermal_factors(cooling_w_per_k, thermal_mass_j_per_k, dt_s)
    q = np.full(len(t), np.nan)
    q[1:] = (t[1:] - a[1:] - (t[:-1] - a[1:]) * decay) / k
    return q


def integrate_heat(
    temp_now_c: float,
    heat_w: NDArray[np.float64],
    ambient_c: NDArray[np.float64],
    cooling_w_per_k: float,
    thermal_mass_j_per_k: float,
    dt_s: float = 1.0,
    heat_gain: float = 1.0,
) -> NDArray[np.float64]:
    """Temperatures after each step of a heat-rate sequence (length of `heat_w`), the heat
    multiplied by `heat_gain`."""
    decay, k = thermal_factors(cooling_w_per_k, thermal_mass_j_per_k, dt_s)
    k *= heat_gain
    heat = np.asarray(heat_w, dtype=float)
    amb = np.asarray(ambient_c, dtype=float)
    if amb.shape != heat.shape:  # broadcast_to costs as much as the arithmetic; rarely needed
        amb = np.broadcast_to(amb, heat.shape)
    n = len(heat)
    return affine_scan(np.full(n, decay), amb * (1.0 - decay) + heat * k, float(temp_now_c))[1:]
