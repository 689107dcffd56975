"""CAN signals made from physics truth for the bench and `packtherm estimate`: the sensor
the estimator is given, and a BMS's own SOC.

The temperature sensor is `sensor.py`'s model run forwards (lag, offset, noise, then the
quantisation, and NaN for dropouts). The BMS SOC is the truth plus a slowly wandering
error (first-order Gauss-Markov: a real BMS's SOC is itself an estimate that drifts and is
corrected, not white noise), rounded to the signal's resolution.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from .sensor import first_order_lag, quantise


def simulate_temp_sensor(
    time_s: NDArray[np.float64],
    temp_c: NDArray[np.float64],
    step_k: float = 1.0,
    noise_k: float = 0.0,
    lag_s: float = 0.0,
    offset_k: float = 0.0,
    dropouts_s: Sequence[tuple[float, float]] = (),
    rng: np.random.Generator | None = None,
) -> NDArray[np.float64]:
    """Reading of a sensor on the cell: lagged truth + offset + noise, quantised; NaN where
    a dropout window (start, end) in seconds covers the sample."""
    t = np.asarray(time_s, dtype=float)
    x = first_order_lag(t, np.asarray(temp_c, dtype=float), lag_s) + offset_k
    if noise_k > 0.0:
        x = x + (rng or np.random.default_rng(0)).normal(0.0, noise_k, len(x))
    reading = np.asarray(quantise(x, step_k), dtype=float)
    for a, b in dropouts_s:
        reading[(t >= a) & (t <= b)] = np.nan
    return reading


def simulate_bms_soc(
    time_s: NDArray[np.float64],
    soc_pct: NDArray[np.float64],
    error_sigma_pct: float = 0.5,
    error_tau_s: float = 600.0,
    resolution_pct: float = 0.5,
    rng: np.random.Generator | None = None,
) -> NDArray[np.float64]:
    """BMS SOC (%): truth + Gauss-Markov error (stationary sigma, correlation time tau),
    quantised to the signal's resolution, clipped to [0, 100]."""
    t = np.asarray(time_s, dtype=float)
    rng = rng or np.random.default_rng(1)
    err = np.empty(len(t))
    err[0] = rng.normal(0.0, error_sigma_pct) if error_sigma_pct > 0 else 0.0
    for k in range(1, len(t)):
        phi = math.exp(-(t[k] - t[k - 1]) / error_tau_s)
        err[k] = phi * err[k - 1] + rng.normal(0.0, error_sigma_pct * math.sqrt(1 - phi * phi))
    return np.clip(np.asarray(quantise(soc_pct + err, resolution_pct)), 0.0, 100.0)
