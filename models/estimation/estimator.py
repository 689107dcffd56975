"""Kalman-corrected TECM: the 1 Hz loop's temperature and SOC estimate.

An unscented Kalman filter whose process model is one `Tecm.step` of all sigma points at
once (`process`), the predicted mean being the central sigma point; its state is the
cell's [SOC, U_RC1, U_RC2, T] plus what the configuration asks to learn (`layout`).
Measurements, each optional and each with its own noise: the cell voltage through the
unscented transform and the BMS SOC (`updates`), the quantised temperature sensor
(`temperature_update`).

`Estimator.step` never raises on bad input: a NaN measurement is left out of that tick's
update and counted, its age grows (`inputs`); a NaN current is held from the last valid one
for `current_hold_s` (then taken as zero), with the voltage update skipped and extra
process noise; a non-finite or non-positive dt skips the tick. `to_dict` / `from_dict`
carry the full state as plain JSON types (`persistence`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import Tecm
from packtherm.models.units import KELVIN

from . import persistence
from .config import EstimatorConfig
from .estimate import Estimate, build_estimate, not_initialised
from .guard import DivergenceGuard
from .initial import band_variance, set_temperature, start_state
from .inputs import ESTIMATOR_INPUTS, NAN, finite, plausible_ranges, screen
from .layout import StateLayout
from .process import ProcessModel
from .sensor import band_distance, band_of
from .temperature_update import TemperatureUpdate
from .trust import ModelTrust
from .unscented import SigmaPoints, ensure_spd
from .updates import update_bms, update_voltage, voltage_frozen

COUNTERS = (
    "ticks", "predicted", "skipped_ticks", "resets", "spd_repairs", "edge_updates",
    "band_updates", "implausible", "numeric_restarts", "flickers", "band_turned_soft",
    "model_widenings", "voltage_widenings", *(f"{k}_missing" for k in ESTIMATOR_INPUTS),
)  # fmt: skip
# variance floors, only to catch a degenerate P: an RC branch whose R vanishes (R2 at some
# SOC levels) has a truly tiny variance, which is no reason for a repair
_FLOORS = {"soc": 1e-14, "u_rc1_v": 1e-20, "u_rc2_v": 1e-20, "temp_k": 1e-12}


class Estimator:
    """TECM + unscented Kalman filter for one pack; call `step` once per tick."""

    def __init__(self, tecm: Tecm, config: EstimatorConfig | None = None):
        self.tecm = tecm
        self.config = cfg = config or EstimatorConfig()
        self.layout = lay = StateLayout.build(cfg, tecm.cooling_w_per_k > 0)
        self.at = at = lay.positions  # where each state sits in x
        n = lay.n
        self.counters = dict.fromkeys(COUNTERS, 0)
        self.ages_s = dict.fromkeys(ESTIMATOR_INPUTS, math.inf)
        self._sigma_points = SigmaPoints(n, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
        self._process = ProcessModel(tecm, cfg, at, n)
        self.trust = ModelTrust(cfg, at, self.counters)
        self._temperature = TemperatureUpdate(cfg, at, self.counters, self.trust)
        self._guard = DivergenceGuard(cfg.nis_window_ticks, cfg.nis_p, cfg.divergence_ticks)
        self._plausible = plausible_ranges(tecm, cfg)
        self._bands = [  # (position, lowest and highest value): SOC, each learned ln f
            (at.soc, 0.0, 1.0),
            *(
                (i, math.log(lo), math.log(hi))
                for i, lo, hi in (
                    (at.ln_r_scale, cfg.r_scale_min, cfg.r_scale_max),
                    (at.ln_cooling_scale, cfg.cooling_scale_min, cfg.cooling_scale_max),
                    (at.ln_capacity_scale, cfg.capacity_scale_min, cfg.capacity_scale_max),
                    (at.ln_heat_scale, cfg.heat_scale_min, cfg.heat_scale_max),
                )
                if i is not None
            ),
        ]
        self._floor = np.array([_FLOORS.get(name, 1e-14) for name in lay.names])
        self._frozen_bms_stale, self._frozen_bms_fresh = voltage_frozen(lay, cfg)
        self.x: NDArray[np.float64] = np.zeros(n)
        self.P: NDArray[np.float64] = np.eye(n)
        self.initialised = False
        self.current_end_a = 0.0  # cell current at the end of the last tick (the next start)
        self.current_valid_a = 0.0  # last valid cell current (held over a dropout)
        self.ambient_k = NAN
        self._last = self._estimate({}, 0.0)

    # ------------------------------------------------------------------ the 1 Hz entry point

    def step(
        self,
        dt_s: float,
        current_a: float,
        current_rms_a: float,
        voltage_v: float,
        temp_sensor_c: float,
        soc_bms_pct: float,
        ambient_c: float,
        cooling_w: float = 0.0,
    ) -> Estimate:
        """One tick with pack-level inputs (as the 1 Hz sampler gives them; NaN = stale).

        current_a: pack current at the end of the tick (discharge +); current_rms_a: its
        RMS over the tick; voltage_v: pack voltage; temp_sensor_c: the cell temperature
        sensor's reading; soc_bms_pct: the BMS's SOC; ambient_c: ambient or coolant;
        cooling_w: heat an active cooler took out of the pack over the tick (W, beyond hA).
        """
        cfg = self.config
        dt = finite(dt_s)
        if not dt > 0.0:
            self.counters["skipped_ticks"] += 1
            return self._last
        self.counters["ticks"] += 1
        values = (current_a, voltage_v, temp_sensor_c, soc_bms_pct, ambient_c)
        cur, volt, reading, soc_bms, amb = screen(
            values, self._plausible, dt, self.ages_s, self.counters
        )
        p = self.tecm.pack.parallel
        current_ok = cur == cur
        if current_ok:
            i1 = cur / p
            self.current_valid_a = i1
        elif self.ages_s["current_a"] <= cfg.current_hold_s:
            i1 = self.current_valid_a
        else:
            i1 = 0.0
        rms_seen = finite(current_rms_a)
        rms = rms_seen / p if rms_seen == rms_seen and current_ok else None
        if amb == amb:
            self.ambient_k = amb + KELVIN
        cell_v = volt / self.tecm.pack.series if volt == volt else NAN
        if reading == reading:  # kelvin from here on, the known offset taken off
            reading += KELVIN - cfg.sensor_offset_k
        self._temperature.watch_flicker(reading if cfg.use_temp_sensor else NAN, dt)
        self.trust.tick(dt)
        bms = soc_bms / 100.0 if soc_bms == soc_bms else NAN
        i_cell = i1 if current_ok else NAN

        if not self.initialised:
            self._try_initialise(i_cell, cell_v, reading, bms)
            return self._end_tick(i1, reading, {}, 0.0)
        removal = finite(cooling_w) / self.tecm.pack.cells
        removal = removal if removal == removal else 0.0  # an unknown cooling: none
        try:
            return self._filter_tick(dt, i1, rms, current_ok, cell_v, reading, bms, removal)
        except (np.linalg.LinAlgError, FloatingPointError, ValueError, ZeroDivisionError):
            # numerics that should not happen (a P beyond repair, a NaN from a corrupt
            # state): restart from this tick's measurements rather than raise into the loop
            self.counters["numeric_restarts"] += 1
            self.counters["resets"] += 1
            self._guard.clear()
            keep = bool(np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P)))
            if not self._try_initialise(i_cell, cell_v, reading, bms, keep=keep):
                self.initialised = False
            return self._end_tick(i1, reading, {}, 0.0)

    def _filter_tick(
        self, dt: float, i1: float, rms: float | None, current_ok: bool, cell_v: float,
        reading: float, bms: float, removal_w: float = 0.0,
    ) -> Estimate:  # fmt: skip
        """Predict, the updates this tick's measurements allow, guards; the estimate."""
        cfg = self.config
        innov: dict[str, float] = {}
        sp = self._sigma_points
        pred = self._process.predict(
            self._draw(), sp.wm, sp.wc, self.x, self.current_end_a, i1, dt, rms,
            self.ambient_k, not current_ok, removal_w,
        )  # fmt: skip
        moved_k = pred.x[self.at.sensed_temp_k] - self.x[self.at.sensed_temp_k]
        self.x, self.P = x, p = pred.x, pred.P
        nis, dof, voltage_nu, voltage_nis = 0.0, 0, NAN, None
        bms_fresh = cfg.use_soc_bms and self.ages_s["soc_bms_pct"] <= cfg.bms_soc_fresh_s
        if cfg.use_voltage and current_ok and cell_v == cell_v:
            frozen = self._frozen_bms_fresh if bms_fresh else self._frozen_bms_stale
            nu, nis_v = update_voltage(
                x, p, pred.sigma_points, sp.wm, sp.wc, pred.voltage_v, cell_v,
                cfg.voltage_noise_v, frozen,
            )  # fmt: skip
            innov["voltage_v"] = voltage_nu = nu
            voltage_nis = nis_v
            nis, dof = nis + nis_v, dof + 1
        if cfg.use_temp_sensor and reading == reading:
            nu, nis_t = self._temperature.update(x, p, reading, moved_k)
            innov["temp_k"] = nu
            nis, dof = nis + nis_t, dof + 1
        if cfg.use_soc_bms and bms == bms:
            nu, nis_b = update_bms(x, p, self.at, bms, cfg.soc_bms_noise)
            innov["soc"] = nu
            nis, dof = nis + nis_b, dof + 1
        self._constrain()
        if self._guard.add(nis, dof, voltage_nis):
            # the voltage alone, while a fresh BMS SOC vouches for the SOC (without one, a
            # wrong SOC shows in the voltage only, and the restart is what puts it right)
            voltage_only = (
                self.at.voltage_bias_v is not None and bms_fresh and self._guard.voltage_explains()
            )
            mean_nis = self._guard.voltage_nis_mean()
            self._guard.clear()
            if voltage_only:
                typical = mean_nis * cfg.voltage_noise_v**2  # ~ the window's mean nu^2 (S ~ noise)
                last = voltage_nu * voltage_nu if voltage_nu == voltage_nu else 0.0
                self._widen_voltage_bias(max(last, typical))
            else:
                self.counters["resets"] += 1
                self._try_initialise(i1 if current_ok else NAN, cell_v, reading, bms, keep=True)
        if not math.isfinite(float(self.x.sum()) + float(self.P.sum())):
            raise FloatingPointError("non-finite state")
        return self._end_tick(i1, reading, innov, nis)

    def _end_tick(self, i1: float, reading: float, innov: dict[str, float], nis: float):
        self.current_end_a = i1
        self._temperature.previous_reading_k = reading
        self._last = self._estimate(innov, nis)
        return self._last

    # ------------------------------------------------------------------ filter pieces

    def _draw(self) -> NDArray[np.float64]:
        """The sigma points of x, P (P repaired once if it will not factor)."""
        try:
            return self._sigma_points.draw(self.x, self.P)
        except np.linalg.LinAlgError:
            self.counters["spd_repairs"] += 1
            ensure_spd(self.P, self._floor)
            return self._sigma_points.draw(self.x, self.P)  # a second failure: step() restarts

    def _widen_voltage_bias(self, innovation2_v2: float) -> None:
        """The voltage alone has left its band (`DivergenceGuard.voltage_explains`): the
        cell file's voltage model is off, not the state. The voltage bias's variance grows
        by the innovation squared (this tick's, or the window's typical one if larger), so
        the bias takes up the model's error from the next update on, instead of the
        resistance factor (and, through a restart, the temperature: on a 3C charge of a
        slow-kinetics cell the restart had moved the estimate by 80 mK and the resistance
        factor by 18 %)."""
        i = self.at.voltage_bias_v
        assert i is not None
        self.P[i, i] += innovation2_v2
        self.counters["voltage_widenings"] += 1

    def _constrain(self) -> None:
        """SOC in [0, 1], factors in their band, P symmetric (repaired if it must be)."""
        x = self.x
        for i, lo, hi in self._bands:  # Python floats: numpy's scalars cost 3x as much here
            v = float(x[i])
            if v < lo:
                x[i] = lo
            elif v > hi:
                x[i] = hi
        p = self.P
        p += p.T
        p *= 0.5
        if not (p.diagonal() >= self._floor).all():
            self.counters["spd_repairs"] += 1
            ensure_spd(p, self._floor)

    # ------------------------------------------------------------------ initialisation

    def _try_initialise(
        self, i_cell: float, cell_v: float, reading_k: float, bms: float, keep: bool = False
    ) -> bool:
        """Start (or restart, keeping the learned factors) from this tick's measurements."""
        cfg, at = self.config, self.at
        started = start_state(
            self.tecm.cell, cfg, at, self.layout.n, i_cell, cell_v, reading_k, bms,
            self.ambient_k, self.x if keep else None,
        )  # fmt: skip
        if started is None:
            return False
        x, p, soaked = started
        self.x, self.P = x, p
        if soaked and cfg.use_temp_sensor and reading_k == reading_k:
            q = cfg.sensor_step_k
            low, high = band_of(reading_k, q) if q > 0 else (reading_k, reading_k)
            _, m, var = self._temperature.measured(x, p)
            var += cfg.sensor_noise_k**2
            if abs(band_distance(m, low, high)) > 4.0 * math.sqrt(var):  # not soaked after all
                j = at.sensor_offset_k
                t0 = reading_k - x[j] if j is not None else reading_k
                set_temperature(x, p, at, t0, band_variance(cfg), 0.01)
            else:  # the soaked prior, then what the first reading's band adds to it
                self._temperature.previous_reading_k = NAN
                self._temperature.update(x, p, reading_k)
        self._temperature.previous_reading_k = reading_k
        self.initialised = True
        return True

    def set_soc(self, soc: float, sigma: float) -> None:
        """Replace the SOC estimate (e.g. a persisted one after a long stop), uncorrelated."""
        i = self.at.soc
        self.x[i] = min(max(float(soc), 0.0), 1.0)
        self.P[i, :] = 0.0
        self.P[:, i] = 0.0
        self.P[i, i] = float(sigma) ** 2
        self._last = self._estimate({}, 0.0)

    # ------------------------------------------------------------------ output, persistence

    def _estimate(self, innov: dict[str, float], nis: float) -> Estimate:
        resets = self.counters["resets"]
        if not self.initialised:
            return not_initialised(self.ages_s, resets)
        consistency = (self.trust.nis_mean, self.trust.distrusted)
        return build_estimate(
            self.x, self.P, self.at, self.config.sensor_offset_k, innov, nis, self.ages_s,
            resets, consistency,
        )  # fmt: skip

    @property
    def estimate(self) -> Estimate:
        """The last tick's estimate."""
        return self._last

    def to_dict(self) -> dict[str, Any]:
        """The full state as plain JSON types (`persistence`)."""
        return persistence.to_dict(self, self._guard, self._temperature, self.trust)

    @classmethod
    def from_dict(cls, d: dict[str, Any], tecm: Tecm) -> Estimator:
        """Resume from `to_dict` output; the layout must match this TECM and config."""
        est = cls(tecm, persistence.config_of(d))
        persistence.load(est, d, est._guard, est._temperature, est.trust)
        est._last = est._estimate({}, 0.0)
        return est
