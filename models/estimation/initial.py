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

from packtherm.models.cell.params import CellParameters

_SOC_GRID = np.linspace(0.0, 1.0, 1001)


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
