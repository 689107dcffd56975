"""How well a TECM describes a measured drive: error metrics and the accuracy targets.

`compare` runs the TECM on a drive log's measured pack current and ambient from its first
SOC and temperature (rested), and compares cell voltage (pack / series) and temperature.
The targets are what packtherm asks of an identified cell on drives it was not fitted on:
cell voltage MAE <= 2 mV, RMSE <= 3 mV, max <= 15 mV; temperature max error <= 0.3 K or
5 % of the temperature rise, whichever is larger.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..units import KELVIN
from .excursions import GridExcursions
from .tecm import Tecm

VOLTAGE_TARGETS_V = {"voltage_mae_v": 2e-3, "voltage_rmse_v": 3e-3, "voltage_max_abs_v": 15e-3}
# tighter, what identification must reach on every HPPC protocol variant and drive
PROTOCOL_TARGETS_V = {"voltage_mae_v": 1.5e-3, "voltage_rmse_v": 2e-3, "voltage_max_abs_v": 10e-3}
TEMP_TARGET_K = 0.3  # or TEMP_TARGET_RISE_FRACTION of the rise, whichever is larger
TEMP_TARGET_RISE_FRACTION = 0.05


def error_metrics(v_err: NDArray, t_err: NDArray, temp_rise_k: float) -> dict[str, Any]:
    """MAE, RMSE and max |error| of cell voltage (V) and temperature (K)."""
    return {
        "samples": len(v_err),
        "voltage_mae_v": float(np.mean(np.abs(v_err))),
        "voltage_rmse_v": float(np.sqrt(np.mean(v_err**2))),
        "voltage_max_abs_v": float(np.max(np.abs(v_err))),
        "temp_mae_k": float(np.mean(np.abs(t_err))),
        "temp_rmse_k": float(np.sqrt(np.mean(t_err**2))),
        "temp_max_abs_k": float(np.max(np.abs(t_err))),
        "temp_rise_k": temp_rise_k,
    }


def missed_targets(
    metrics: Mapping[str, float], voltage_targets: Mapping[str, float] = VOLTAGE_TARGETS_V
) -> list[str]:
    """Names of the metrics that miss their target (empty: all met); `voltage_targets`
    replaces the voltage ones (e.g. `PROTOCOL_TARGETS_V`), the temperature rule stays."""
    missed = [k for k, limit in voltage_targets.items() if not metrics[k] <= limit]
    temp_limit = max(TEMP_TARGET_K, TEMP_TARGET_RISE_FRACTION * abs(metrics["temp_rise_k"]))
    if not metrics["temp_max_abs_k"] <= temp_limit:
        missed.append("temp_max_abs_k")
    return missed


def compare(
    tecm: Tecm,
    log: Mapping[str, NDArray[np.float64]],
    excursions: GridExcursions | None = None,
) -> tuple[dict[str, Any], NDArray[np.float64], NDArray[np.float64]]:
    """Metrics of one drive log, and the model's cell voltage and temperature (degC).

    `excursions`, if given, is fed the model's trajectory (where it left the cell's grid).
    """
    pack = tecm.pack
    start = tecm.rest_state(float(log["soc_pct"][0]) / 100.0, float(log["temp_c"][0]))
    traj = tecm.simulate(
        log["time_s"], log["current_a"] / pack.parallel, start, log["ambient_c"] + KELVIN
    )
    if excursions is not None:
        excursions.add_trajectory(traj)
    v_err = traj.voltage_v - log["voltage_v"] / pack.series
    t_model = traj.temp_k - KELVIN
    t_err = t_model - log["temp_c"]
    metrics = error_metrics(v_err, t_err, float(np.max(log["temp_c"]) - log["temp_c"][0]))
    return metrics, traj.voltage_v, t_model
