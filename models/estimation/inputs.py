"""What of a tick's inputs is a measurement: finite, physically possible, and how old.

`Estimator.step` takes five measured inputs, `ESTIMATOR_INPUTS` (named apart from the
CAN signal map's `drivers.signal_map.INPUTS`, which lists what the vehicle sends). A value
that is not a finite number, or one no cell could produce (`plausible_ranges`), is no
measurement: it becomes NaN, is counted, and its input's age grows by the tick.
"""

from __future__ import annotations

import math
from typing import Any

from packtherm.models.cell.tecm import Tecm

from .config import EstimatorConfig

ESTIMATOR_INPUTS = ("current_a", "voltage_v", "temp_sensor_c", "soc_bms_pct", "ambient_c")
NAN = math.nan


def finite(v: Any) -> float:
    """float(v) if it is a finite number, else NaN (never raises)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return NAN
    return f if math.isfinite(f) else NAN


def plausible_ranges(tecm: Tecm, config: EstimatorConfig) -> tuple[tuple[float, float], ...]:
    """Per input of `ESTIMATOR_INPUTS`, the values a measurement can take at all."""
    cell, pack = tecm.cell, tecm.pack
    i_max = config.max_current_c * cell.capacity_ah * pack.parallel
    return (
        (-i_max, i_max),  # pack current
        (0.0, 2.0 * cell.voltage_max_v * pack.series),  # pack voltage
        (-60.0, 150.0),  # a cell temperature reading, degC
        (-10.0, 110.0),  # BMS SOC, %
        (-60.0, 100.0),  # ambient, degC
    )


def screen(
    values: tuple[Any, ...],
    ranges: tuple[tuple[float, float], ...],
    dt_s: float,
    ages_s: dict[str, float],
    counters: dict[str, int],
) -> list[float]:
    """The tick's values as measurements (NaN where none), ages and counters updated."""
    vals = [finite(v) for v in values]
    for n, (lo, hi) in enumerate(ranges):
        v = vals[n]
        if v == v and not lo <= v <= hi:  # a physically impossible value is no measurement
            vals[n] = NAN
            counters["implausible"] += 1
    for name, v in zip(ESTIMATOR_INPUTS, vals, strict=True):
        if v == v:
            ages_s[name] = 0.0
        else:
            ages_s[name] += dt_s
            counters[f"{name}_missing"] += 1
    return vals
