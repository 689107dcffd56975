"""The filter's process model: every sigma point through one TECM step, and the process noise.

All sigma points go through one vectorised `Tecm.step_many` with the tick's start and end
current (and its RMS). Parameters (R, C, dOCV/dT) and the OCV's temperature are looked up
once at the mean state, not at each sigma point: otherwise the TECM's millivolt voltage
errors would be read as temperature. The predicted state is the central sigma point
(`central_transform`). Process noise, per tick of dt seconds, is a random walk of each
state plus terms that scale with what the tick moved (charge counted, heat made): a
capacity or heat error shows up in proportion to them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import Tecm

from .config import EstimatorConfig
from .layout import StatePositions
from .sensor import lag_step


@dataclass(frozen=True, slots=True)
class Prediction:
    """One predict: the state, its covariance, the sigma points after the step and each
    point's cell voltage at the end of the tick (with the voltage bias where modelled)."""

    x: NDArray[np.float64]
    P: NDArray[np.float64]
    sigma_points: NDArray[np.float64]
    voltage_v: NDArray[np.float64]
    heat_w: float  # the central point's heat this tick (per cell)


class ProcessModel:
    """TECM step of all sigma points plus process noise (module docstring)."""

    def __init__(self, tecm: Tecm, config: EstimatorConfig, at: StatePositions, n: int):
        self.tecm, self.config, self.at = tecm, config, at
        self._capacity_as = tecm.cell.capacity_ah * 3600.0
        self._thermal_mass_j_per_k = tecm.cell.thermal_mass_j_per_k
        self._q_diag = np.zeros(n)
        # the factors held as logarithms, exponentiated together (one exp for all)
        names = ("ln_r_scale", "ln_cooling_scale", "ln_capacity_scale", "ln_heat_scale")
        held = [getattr(at, name) for name in names]
        self._factor_cols = [i for i in held if i is not None]
        self._factor_slot = [None if i is None else self._factor_cols.index(i) for i in held]

    def predict(
        self,
        sig: NDArray[np.float64],
        wm: NDArray[np.float64],
        wc: NDArray[np.float64],
        x: NDArray[np.float64],
        current0_a: float,
        current1_a: float,
        dt: float,
        rms_a: float | None,
        ambient_k: float,
        current_unknown: bool,
        removal_w: float = 0.0,
    ) -> Prediction:
        """Step the sigma points `sig` (rows; modified in place) from state `x` over dt;
        `removal_w` is an active cooler's heat removal per cell (`Tecm.step`)."""
        cfg, at = self.config, self.at
        cell_t0 = sig[:, at.temp_k].copy() if at.sensor_temp_k is not None else None
        f = np.exp(sig[:, self._factor_cols]) if self._factor_cols else None
        r_scale, cooling_scale, capacity_scale, heat_scale = (
            1.0 if j is None or f is None else f[:, j] for j in self._factor_slot
        )
        amb = ambient_k if ambient_k == ambient_k else x[at.temp_k]
        res = self.tecm.step_many(
            sig[:, at.soc], sig[:, at.u_rc1_v], sig[:, at.u_rc2_v], sig[:, at.temp_k],
            current0_a, current1_a, dt, amb, rms_a, r_scale, cooling_scale,
            params_at=(min(max(x[at.soc], 0.0), 1.0), x[at.temp_k]), ocv_temp_k=x[at.temp_k],
            capacity_scale=capacity_scale, heat_scale=heat_scale, with_flags=False,
            removal_w=removal_w,
        )  # fmt: skip
        if cell_t0 is not None:
            its = at.sensor_temp_k
            sig[:, its] = lag_step(sig[:, its], cell_t0, res.temp_k, dt, cfg.sensor_lag_s)
        sig[:, at.soc] = res.soc
        sig[:, at.u_rc1_v] = res.u_rc1_v
        sig[:, at.u_rc2_v] = res.u_rc2_v
        sig[:, at.temp_k] = res.temp_k
        heat_w = float(res.heat_w[0])
        q = self._noise(dt, current0_a, current1_a, heat_w, current_unknown)
        if at.soc_bms_bias is not None:  # Gauss-Markov: b <- phi b, variance kept at sigma^2
            phi = math.exp(-dt / cfg.soc_bms_bias_tau_s)
            sig[:, at.soc_bms_bias] *= phi
            q[at.soc_bms_bias] = cfg.soc_bms_bias_sigma**2 * (1.0 - phi * phi)
        x1, p1 = central_transform(sig, wm, wc, q)
        volt = res.voltage_v
        if at.voltage_bias_v is not None:
            volt = volt + sig[:, at.voltage_bias_v]
        return Prediction(x1, p1, sig, volt, heat_w)

    def _noise(
        self, dt: float, i0: float, i1: float, heat_w: float, current_unknown: bool
    ) -> NDArray[np.float64]:
        """The process noise's variances this tick (module docstring)."""
        cfg, at, q = self.config, self.at, self._q_diag
        charge = abs(0.5 * (i0 + i1)) * dt / self._capacity_as
        heating = abs(heat_w) * dt / self._thermal_mass_j_per_k
        extra = 0.5 if current_unknown else 0.0  # a held current may be half wrong
        q[at.soc] = cfg.q_soc**2 * dt + (cfg.q_soc_rel**2 + extra**2) * charge * charge
        q[at.u_rc1_v] = q[at.u_rc2_v] = cfg.q_u_rc_v**2 * dt
        q[at.temp_k] = cfg.q_temp_k**2 * dt + (cfg.q_temp_rel**2 + extra**2) * heating * heating
        for i, sd in (
            (at.ln_r_scale, cfg.q_ln_r_scale),
            (at.ln_cooling_scale, cfg.q_ln_cooling_scale),
            (at.ln_capacity_scale, cfg.q_ln_capacity_scale),
            (at.ln_heat_scale, cfg.q_ln_heat_scale),
            (at.sensor_offset_k, cfg.q_sensor_offset_k),
            (at.voltage_bias_v, cfg.q_voltage_bias_v),
        ):
            if i is not None:
                q[i] = sd * sd * dt
        if at.sensor_temp_k is not None:  # a whisker, so the sensor never equals the cell
            q[at.sensor_temp_k] = 1e-10 * dt
        return q


def central_transform(sig, wm, wc, q_diag) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The predicted state is the central sigma point, the TECM stepped at the estimate
    itself; its covariance is the unscented one plus the squared distance of that point from
    the sigma points' mean (the spread about the point the estimate is, not about a mean it
    is not), plus the process noise `q_diag` on its diagonal.

    Why not the unscented mean: a factor held as its logarithm is skewed, and the mean over
    sigma points runs the TECM on the factor's average over its prior, not on its most
    probable value. With the cooling prior's sigma of 0.5 in ln c that is an hA about 15 %
    above the cell file's until readings say otherwise, and a nominal cell's estimate drifts
    away from an open loop that was right (measured: 15.0 against 2.4 mK RMSE on a cooled
    bus drive with a 1 degC sensor; 1.8 mK with the central point).
    """
    x_mean = wm @ sig  # filterpy's `unscented_transform`, without its checks and np.diag
    dev = sig - x_mean
    p_ut = (dev.T * wc) @ dev
    x = sig[0].copy()
    d = x - x_mean
    p_ut += d[:, None] * d
    p_ut.flat[:: len(x) + 1] += q_diag
    return x, p_ut
