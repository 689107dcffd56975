"""Where the filter starts: SOC from the BMS or from the OCV, temperature from what a
soaked pack at rest and the first reading say.

- SOC: the BMS's own SOC when it has one (its noise is the start's sigma); otherwise the
  OCV curve at the start temperature inverted at the measured cell voltage, corrected for
  the ohmic drop under load. The sigma follows the OCV's slope there: on LFP's flat
  plateau a millivolt is several percent of SOC, so the start says how little it knows.
- Temperature: a pack at rest next to a known ambient is taken as soaked, N(ambient,
  soak_sigma^2), and the first reading's band is then applied to that prior like any
  reading (the estimator's band update); a reading whose band that prior cannot explain (more
  than four sigma away) means the pack is not soaked, and the band alone is the start:
  its centre with variance q^2/12 plus the noise.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.params import CellParameters
from packtherm.models.units import KELVIN

from .config import EstimatorConfig
from .layout import StatePositions

_SOC_GRID = np.linspace(0.0, 1.0, 1001)
# a soaked pack's sensor sits within ~1 mK of its cells, not exactly on them: a correlation
# of exactly 1 between the two leaves P singular until a reading arrives (found by the fuzz
# test: a soaked start with a lagging sensor and no reading yet)
SOAK_LEAD_VAR_K2 = 1e-6
LOAD_LEAD_VAR_K2 = 0.01  # under load a lagging sensor may trail the cell by ~0.1 K


def soc_from_ocv(
    cell: CellParameters,
    cell_voltage_v: float,
    temp_c: float,
    cell_current_a: float,
    voltage_sigma_v: float,
    max_sigma: float,
) -> tuple[float, float]:
    """(SOC, 1-sigma) whose OCV at `temp_c` best explains the voltage plus the ohmic drop.

    Under load the polarisation of the RC branches is unknown: its likely size (|I| R1 +
    |I| R2 at that point) is added to the voltage sigma. Sigma = voltage sigma / |dOCV/dSOC|
    averaged over +-2 % around the solution, within [0.005, max_sigma].
    """
    ocv = cell.ocv_at_one_temp(_SOC_GRID, temp_c)
    (_, r1, r2, _, _), r0_end, _ = cell.rc_step_at(
        0.5, temp_c, abs(cell_current_a), abs(cell_current_a)
    )
    target = cell_voltage_v + cell_current_a * r0_end
    k = int(np.argmin(np.abs(ocv - target)))
    soc = float(_SOC_GRID[k])
    lo, hi = max(k - 20, 0), min(k + 20, len(_SOC_GRID) - 1)
    slope = abs(float(ocv[hi] - ocv[lo])) / (_SOC_GRID[hi] - _SOC_GRID[lo])
    sv = math.hypot(voltage_sigma_v, abs(cell_current_a) * (r1 + r2))
    sigma = sv / slope if slope > 0 else max_sigma
    return soc, min(max(sigma, 0.005), max_sigma)


def is_at_rest(cell_current_a: float, capacity_ah: float, rest_current_c: float) -> bool:
    return abs(cell_current_a) <= rest_current_c * capacity_ah


def start_state(
    cell: CellParameters,
    cfg: EstimatorConfig,
    at: StatePositions,
    n: int,
    i_cell: float,
    cell_v: float,
    reading_k: float,
    bms: float,
    ambient_k: float,
    kept: NDArray[np.float64] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], bool] | None:
    """(x, P, soaked) from one tick's measurements (module docstring); None if they cannot
    start the filter. `kept`, a running state, restarts it keeping what was learned: the
    factors and the sensor offset (their prior variance restored; the voltage and BMS
    biases restart with the rest), and its SOC where nothing else gives one."""
    at_rest = i_cell == i_cell and is_at_rest(i_cell, cell.capacity_ah, cfg.rest_current_c)
    soaked = at_rest and ambient_k == ambient_k
    use_reading = cfg.use_temp_sensor and reading_k == reading_k
    if not (use_reading or soaked):
        return None
    t_guess_k = ambient_k if soaked else reading_k
    from_bms = cfg.init_soc_from_bms and bms == bms
    if from_bms:
        soc = min(max(bms, 0.0), 1.0)
        soc_var = cfg.soc_bms_noise**2 + cfg.soc_bms_bias_sigma**2
    elif cell_v == cell_v and i_cell == i_cell:
        soc, sd = soc_from_ocv(
            cell, cell_v, t_guess_k - KELVIN, i_cell, cfg.voltage_noise_v, cfg.soc_init_sigma
        )
        soc_var = sd * sd
    elif kept is not None:
        soc, soc_var = float(kept[at.soc]), cfg.soc_init_sigma**2
    else:
        return None
    x = np.zeros(n)
    p = np.zeros((n, n))
    x[at.soc], p[at.soc, at.soc] = soc, soc_var
    # relaxed at rest; under load anywhere between relaxed and settled (|I| R_k)
    i_abs = abs(i_cell) if i_cell == i_cell else 0.0
    (_, r1, r2, _, _), _ = cell.rc_at(soc, t_guess_k - KELVIN, i_abs)
    p[at.u_rc1_v, at.u_rc1_v] = cfg.u_rc_init_sigma_v**2 + (i_abs * r1) ** 2
    p[at.u_rc2_v, at.u_rc2_v] = cfg.u_rc_init_sigma_v**2 + (i_abs * r2) ** 2
    # (position, prior sigma, kept on a restart): the factors start with ln f = 0, at the
    # cell file's values (the estimate runs on the central point, `process.central_transform`)
    priors = (
        (at.ln_r_scale, cfg.r_scale_init_sigma, True),
        (at.ln_cooling_scale, cfg.cooling_scale_init_sigma, True),
        (at.ln_capacity_scale, cfg.capacity_scale_init_sigma, True),
        (at.ln_heat_scale, cfg.heat_scale_init_sigma, True),
        (at.sensor_offset_k, cfg.sensor_offset_sigma_k, True),
        (at.voltage_bias_v, cfg.voltage_bias_sigma_v, False),
        (at.soc_bms_bias, cfg.soc_bms_bias_sigma, False),
    )
    for i, sd, keep in priors:
        if i is not None:
            x[i] = kept[i] if kept is not None and keep else 0.0
            p[i, i] = sd * sd
    if from_bms and at.soc_bms_bias is not None:
        # SOC = reading - bias - noise: SOC and the BMS's bias are anticorrelated. Taken as
        # independent, the next reading (same bias) would count the first one again
        # (measured: SOC beyond 3 sigma on 1.2 % of ticks, median |error|/sigma 0.87)
        p[at.soc, at.soc_bms_bias] = p[at.soc_bms_bias, at.soc] = -(cfg.soc_bms_bias_sigma**2)
    if soaked:
        set_temperature(x, p, at, t_guess_k, cfg.soak_sigma_k**2, SOAK_LEAD_VAR_K2)
    else:
        set_temperature(x, p, at, t_guess_k, band_variance(cfg), LOAD_LEAD_VAR_K2)
    return x, p, soaked


def band_variance(cfg: EstimatorConfig) -> float:
    """A start from one reading alone: its band's variance plus the noise."""
    return cfg.sensor_step_k**2 / 12.0 + cfg.sensor_noise_k**2


def set_temperature(x, p, at: StatePositions, temp_k: float, var: float, lead_var: float) -> None:
    """Cell (and sensor) temperature start: the sensor sits where the cell is, the cell
    ahead of a lagging sensor by up to `lead_var` (about 1 mK for a soaked pack)."""
    x[at.temp_k], p[at.temp_k, at.temp_k] = temp_k, var
    its = at.sensor_temp_k
    if its is not None:
        x[its] = temp_k
        p[its, its] = var
        p[at.temp_k, its] = p[its, at.temp_k] = var
        p[at.temp_k, at.temp_k] = var + lead_var
