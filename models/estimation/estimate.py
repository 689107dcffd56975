"""What one tick of the estimator gives the 1 Hz loop and the forecaster: `Estimate`.

With the state and its 1-sigma come the consistency figure (the mean NIS of the recent
temperature updates, about 1 when the model is as good as the filter believes) and
whether the filter distrusts its model (`trust.ModelTrust`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from packtherm.models.units import KELVIN

from .layout import StatePositions

NAN = math.nan
INNOVATIONS = ("voltage_v", "temp_k", "soc")


@dataclass(frozen=True, slots=True)
class Estimate:
    """What one tick gives the 1 Hz loop (and the forecaster)."""

    initialised: bool
    temp_c: float  # cell (= pack) temperature
    temp_sigma_k: float
    soc: float  # fraction
    soc_sigma: float
    u_rc1_v: float
    u_rc2_v: float
    r_scale: float  # learned resistance factor (1: the cell file's resistance)
    r_scale_sigma: float
    cooling_scale: float  # learned factor on hA (1 where not learned)
    cooling_scale_sigma: float
    capacity_scale: float  # learned factor on the capacity (1 where not learned)
    capacity_scale_sigma: float
    sensor_offset_k: float
    innovations: dict[str, float]  # this tick's, NaN when the measurement was not used
    ages_s: dict[str, float]  # since each input was last valid (inf: never)
    resets: int
    nis: float  # this tick's normalised innovation squared, summed over measurements
    heat_scale: float  # learned factor on the heat that warms the cell (1 where not learned)
    heat_scale_sigma: float
    consistency_nis: float  # mean NIS of the recent temperature updates (NaN: none yet)
    model_distrusted: bool  # the temperature readings lately said the model was worse


def not_initialised(ages_s: dict[str, float], resets: int) -> Estimate:
    """The estimate before the filter has started: every number NaN."""
    n = NAN
    return Estimate(
        False, n, n, n, n, n, n, n, n, n, n, n, n, n, {}, dict(ages_s), resets, 0.0, n, n, n,
        False,
    )  # fmt: skip


def build_estimate(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    at: StatePositions,
    known_offset_k: float,
    innov: dict[str, float],
    nis: float,
    ages_s: dict[str, float],
    resets: int,
    consistency: tuple[float, bool],
) -> Estimate:
    """The estimate of a running filter's state x, P; `consistency` (mean NIS, distrusted)."""
    r, r_sd = factor(x, p, at.ln_r_scale)
    c, c_sd = factor(x, p, at.ln_cooling_scale)
    q, q_sd = factor(x, p, at.ln_capacity_scale)
    h, h_sd = factor(x, p, at.ln_heat_scale)
    off = float(x[at.sensor_offset_k]) if at.sensor_offset_k is not None else known_offset_k
    return Estimate(
        True,
        float(x[at.temp_k]) - KELVIN,
        math.sqrt(p[at.temp_k, at.temp_k]),
        float(x[at.soc]),
        math.sqrt(p[at.soc, at.soc]),
        float(x[at.u_rc1_v]),
        float(x[at.u_rc2_v]),
        r,
        r_sd,
        c,
        c_sd,
        q,
        q_sd,
        off,
        {k: float(innov.get(k, NAN)) for k in INNOVATIONS},
        dict(ages_s),
        resets,
        float(nis),
        h,
        h_sd,
        consistency[0],
        consistency[1],
    )


def factor(x, p, i: int | None) -> tuple[float, float]:
    """A factor held as its logarithm, ln f ~ N(m, v): exp(m), the value the estimate runs
    on (`process.central_transform`; the median of f), and its 1-sigma; 1 where not learned."""
    if i is None:
        return 1.0, 0.0
    v = p[i, i]
    f = math.exp(x[i])
    return f, f * math.exp(0.5 * v) * math.sqrt(math.expm1(v))
