"""The voltage's and the BMS SOC's Kalman updates.

The cell voltage (pack / series) goes through the unscented transform of the predicted
sigma points. It is a Schmidt ("consider") update: it corrects the resistance factor and
the voltage bias, SOC only while the BMS SOC is stale, never the temperatures, the cooling
or capacity factors, the sensor states or the RC branch voltages (`voltage_frozen`). The
BMS SOC is linear: SOC plus its own slowly wandering bias (if modelled) plus white noise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .config import EstimatorConfig
from .layout import StateLayout, StatePositions
from .unscented import cross_covariance, scalar_update

# what the voltage never corrects: a temperature corrected by voltage takes the TECM's
# millivolt errors as heat; the cooling, heat, capacity and sensor states are the
# temperature sensor's and the BMS SOC's to teach (the capacity: the BMS SOC against the
# coulomb count)
_NOT_BY_VOLTAGE = (
    "temp_k", "ln_cooling_scale", "sensor_temp_k", "sensor_offset_k", "ln_capacity_scale",
    "ln_heat_scale", "soc_bms_bias",
)  # fmt: skip


def voltage_frozen(layout: StateLayout, config: EstimatorConfig) -> tuple[NDArray, NDArray]:
    """The states the voltage does not correct: (BMS SOC stale, BMS SOC fresh). RC branch
    voltages corrected by voltage absorb OCV error into a branch whose R is tens of
    microohms, and U^2/R is watts of invented heat, unless `voltage_corrects_rc`; SOC is
    left to a fresh BMS SOC (on LFP's plateau a millivolt of OCV error is percents)."""
    frozen = list(_NOT_BY_VOLTAGE)
    if not config.voltage_corrects_rc:
        frozen += ["u_rc1_v", "u_rc2_v"]
    stale = np.array([name in frozen for name in layout.names])
    fresh = stale.copy()
    fresh[layout.index("soc")] = True
    return stale, fresh


def update_voltage(
    x: NDArray[np.float64],
    p: NDArray[np.float64],
    sig: NDArray[np.float64],
    wm: NDArray[np.float64],
    wc: NDArray[np.float64],
    volt_sig: NDArray[np.float64],
    cell_v: float,
    noise_v: float,
    frozen: NDArray[np.bool_],
) -> tuple[float, float]:
    """The cell voltage through the predicted sigma points, in place: (innovation, NIS)."""
    v_mean = float(wm @ volt_sig)
    dz = volt_sig - v_mean
    s = float(wc @ (dz * dz)) + noise_v**2
    pxz = cross_covariance(wc, sig - x, dz)
    nu = cell_v - v_mean
    scalar_update(x, p, pxz, s, nu, frozen)
    return nu, nu * nu / s


def update_bms(
    x: NDArray[np.float64], p: NDArray[np.float64], at: StatePositions, bms: float, noise: float
) -> tuple[float, float]:
    """BMS SOC = SOC + its bias (where modelled) + white noise, in place: (innovation, NIS)."""
    i, j = at.soc, at.soc_bms_bias
    if j is None:
        pxz = p[:, i].copy()
        s = pxz[i] + noise * noise
        nu = bms - x[i]
    else:
        pxz = p[:, i] + p[:, j]
        s = pxz[i] + pxz[j] + noise * noise
        nu = bms - x[i] - x[j]
    scalar_update(x, p, pxz, s, nu)
    return nu, nu * nu / s
