"""Kalman-corrected TECM: the 1 Hz loop's temperature and SOC estimate.

An unscented Kalman filter whose process model is one `Tecm.step` of all sigma points at
once (`Tecm.step_many`) with the tick's end and RMS current, the predicted mean being the
central sigma point (`_central_transform`); its state is the cell's
[SOC, U_RC1, U_RC2, T] plus ln of a resistance factor, ln of a cooling factor (with
cooling), the sensor's temperature (a lagged sensor) and its offset (if it is learned):
see `layout.py`. Measurements, each optional and each with its own noise:

- cell voltage (pack voltage / series), through the unscented transform;
- the temperature sensor, linear in the state but quantised: a reading that changed by
  one step places the value at the band edge, one that did not confines it to the band
  (`sensor.py`);
- the BMS's own SOC, linear.

Parameters (R, C, dOCV/dT) and the OCV's temperature are looked up once at the mean
state, not at each sigma point: otherwise the TECM's millivolt voltage errors would be
read as temperature (the 1 Hz loop does not measure temperature through the voltage).

`Estimator.step` never raises on bad input: a NaN measurement is left out of that tick's
update and counted, its age grows; a NaN current is held from the last valid one for
`current_hold_s` (then taken as zero), with the voltage update skipped and extra process
noise; a non-finite or non-positive dt skips the tick. `to_dict` / `from_dict` carry the
full state (x, P, ages, counters, what the sensor read last) as plain JSON types.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.tecm import Tecm
from packtherm.models.units import KELVIN

from .config import EstimatorConfig
from .guard import DivergenceGuard
from .initial import is_at_rest, soc_from_ocv
from .layout import StateLayout
from .sensor import FlickerWatch, band_distance, band_of, band_site, lag_step
from .unscented import SigmaPoints, cross_covariance, ensure_spd, scalar_update, unscented_transform

SCHEMA = "packtherm.estimator-state/1"
INPUTS = ("current_a", "voltage_v", "temp_sensor_c", "soc_bms_pct", "ambient_c")
COUNTERS = (
    "ticks", "predicted", "skipped_ticks", "resets", "spd_repairs", "edge_updates",
    "band_updates", "implausible", "numeric_restarts", "flickers", "band_turned_soft",
    *(f"{k}_missing" for k in INPUTS),
)  # fmt: skip
_NAN = math.nan
# a soaked pack's sensor sits within ~1 mK of its cells, not exactly on them: a correlation
# of exactly 1 between the two leaves P singular until a reading arrives (found by the fuzz
# test: a soaked start with a lagging sensor and no reading yet)
_SOAK_LEAD_VAR_K2 = 1e-6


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


class Estimator:
    """TECM + unscented Kalman filter for one pack; call `step` once per tick."""

    def __init__(self, tecm: Tecm, config: EstimatorConfig | None = None):
        self.tecm = tecm
        self.config = cfg = config or EstimatorConfig()
        self.layout = lay = StateLayout.build(cfg, tecm.cooling_w_per_k > 0)
        self._n = n = lay.n
        self._i_r = lay.index("ln_r_scale")
        self._i_c = lay.index("ln_cooling_scale")
        self._i_q = lay.index("ln_capacity_scale")
        self._i_ts = lay.index("sensor_temp_k")
        self._i_off = lay.index("sensor_offset_k")
        self._i_meas = self._i_ts if self._i_ts is not None else 3  # what the sensor reads
        self._band_mode = cfg.band_mode
        self._flicker = FlickerWatch(cfg.sensor_step_k, cfg.flicker_window_s)
        self._sp = SigmaPoints(n, cfg.ukf_alpha, cfg.ukf_beta, cfg.ukf_kappa)
        self._guard = DivergenceGuard(cfg.nis_window_ticks, cfg.nis_p, cfg.divergence_ticks)
        self._q_as = tecm.cell.capacity_ah * 3600.0
        self._mc = tecm.cell.thermal_mass_j_per_k
        self._ln_r_band = (math.log(cfg.r_scale_min), math.log(cfg.r_scale_max))
        self._ln_c_band = (math.log(cfg.cooling_scale_min), math.log(cfg.cooling_scale_max))
        self._ln_q_band = (math.log(cfg.capacity_scale_min), math.log(cfg.capacity_scale_max))
        # variance floors, only to catch a degenerate P: an RC branch whose R vanishes (R2 at
        # some SOC levels) has a truly tiny variance, which is no reason for a repair
        floor = {"soc": 1e-14, "u_rc1_v": 1e-20, "u_rc2_v": 1e-20, "temp_k": 1e-12}
        self._floor = np.array([floor.get(name, 1e-14) for name in lay.names])
        self._q_diag = np.zeros(n)
        cell, pack = tecm.cell, tecm.pack
        i_max = cfg.max_current_c * cell.capacity_ah * pack.parallel
        self._plausible = (
            (-i_max, i_max),  # pack current
            (0.0, 2.0 * cell.voltage_max_v * pack.series),  # pack voltage
            (-60.0, 150.0),  # a cell temperature reading, degC
            (-10.0, 110.0),  # BMS SOC, %
            (-60.0, 100.0),  # ambient, degC
        )
        # The voltage corrects SOC, the RC branches and the resistance factor, not the
        # temperatures: TECM voltage errors of a millivolt would otherwise be read as heat.
        # Nor the capacity (learned from the BMS SOC against the coulomb count), nor SOC
        # while the BMS SOC is fresh (`bms_soc_fresh_s`).
        frozen = ["temp_k", "ln_cooling_scale", "sensor_temp_k", "sensor_offset_k"]
        frozen.append("ln_capacity_scale")
        if not cfg.voltage_corrects_rc:
            frozen += ["u_rc1_v", "u_rc2_v"]
        self._volt_frozen = np.array([name in frozen for name in lay.names])
        self._volt_frozen_soc = self._volt_frozen.copy()
        self._volt_frozen_soc[0] = True
        self._i_vb = lay.index("voltage_bias_v")
        self._i_bb = lay.index("soc_bms_bias")
        self.x: NDArray[np.float64] = np.zeros(n)
        self.P: NDArray[np.float64] = np.eye(n)
        self.initialised = False
        self.ages_s = dict.fromkeys(INPUTS, math.inf)
        self.counters = dict.fromkeys(COUNTERS, 0)
        self._i_end = 0.0  # cell current at the end of the last tick (the next one's start)
        self._i_valid = 0.0  # last valid cell current (held over a dropout)
        self._ambient_k = _NAN
        self._prev_reading = _NAN  # last tick's sensor reading, NaN if it had none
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
    ) -> Estimate:
        """One tick with pack-level inputs (as the 1 Hz sampler gives them; NaN = stale).

        current_a: pack current at the end of the tick (discharge +); current_rms_a: its
        RMS over the tick; voltage_v: pack voltage; temp_sensor_c: the cell temperature
        sensor's reading; soc_bms_pct: the BMS's SOC; ambient_c: ambient or coolant.
        """
        cfg = self.config
        dt = _finite(dt_s)
        if not dt > 0.0:
            self.counters["skipped_ticks"] += 1
            return self._last
        self.counters["ticks"] += 1
        values = (current_a, voltage_v, temp_sensor_c, soc_bms_pct, ambient_c)
        vals = [_finite(v) for v in values]
        for n, (lo, hi) in enumerate(self._plausible):
            v = vals[n]
            if v == v and not lo <= v <= hi:  # a physically impossible value is no measurement
                vals[n] = _NAN
                self.counters["implausible"] += 1
        for name, v in zip(INPUTS, vals, strict=True):
            if v == v:
                self.ages_s[name] = 0.0
            else:
                self.ages_s[name] += dt
                self.counters[f"{name}_missing"] += 1
        cur, volt, reading, soc_bms, amb = vals
        p = self.tecm.pack.parallel
        current_ok = cur == cur
        if current_ok:
            i1 = cur / p
            self._i_valid = i1
        elif self.ages_s["current_a"] <= cfg.current_hold_s:
            i1 = self._i_valid
        else:
            i1 = 0.0
        rms = _finite(current_rms_a)
        rms = rms / p if rms == rms and current_ok else None
        if amb == amb:
            self._ambient_k = amb + KELVIN
        cell_v = volt / self.tecm.pack.series if volt == volt else _NAN
        if reading == reading:  # kelvin from here on, the known offset taken off
            reading += KELVIN - cfg.sensor_offset_k
        self._watch_flicker(reading if cfg.use_temp_sensor else _NAN, dt)
        bms = soc_bms / 100.0 if soc_bms == soc_bms else _NAN

        if not self.initialised:
            self._try_initialise(i1 if current_ok else _NAN, cell_v, reading, bms)
            self._i_end = i1
            self._prev_reading = reading
            self._last = self._estimate({}, 0.0)
            return self._last

        try:
            return self._filter_tick(dt, i1, rms, current_ok, cell_v, reading, bms)
        except (np.linalg.LinAlgError, FloatingPointError, ValueError, ZeroDivisionError):
            # numerics that should not happen (a P beyond repair, a NaN from a corrupt
            # state): restart from this tick's measurements rather than raise into the loop
            self.counters["numeric_restarts"] += 1
            self.counters["resets"] += 1
            self._guard.clear()
            keep = bool(np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P)))
            i_cell = i1 if current_ok else _NAN
            if not self._try_initialise(i_cell, cell_v, reading, bms, keep=keep):
                self.initialised = False
            self._i_end, self._prev_reading = i1, reading
            self._last = self._estimate({}, 0.0)
            return self._last

    def _filter_tick(
        self, dt: float, i1: float, rms: float | None, current_ok: bool, cell_v: float,
        reading: float, bms: float,
    ) -> Estimate:  # fmt: skip
        """Predict, the updates this tick's measurements allow, guards; the estimate."""
        cfg = self.config
        innov: dict[str, float] = {}
        volt_pred = self._predict(dt, i1, rms, not current_ok)
        nis, dof = 0.0, 0
        if cfg.use_voltage and current_ok and cell_v == cell_v:
            e, dof_k = self._update_voltage(volt_pred, cell_v)
            innov["voltage_v"] = e[0]
            nis, dof = nis + e[1], dof + dof_k
        if cfg.use_temp_sensor and reading == reading:
            e, dof_k = self._update_temperature(reading)
            innov["temp_k"] = e[0]
            nis, dof = nis + e[1], dof + dof_k
        if cfg.use_soc_bms and bms == bms:
            e, dof_k = self._update_bms(bms)
            innov["soc"] = e[0]
            nis, dof = nis + e[1], dof + dof_k
        self._constrain()
        self._i_end = i1
        self._prev_reading = reading
        if self._guard.add(nis, dof):
            self.counters["resets"] += 1
            self._guard.clear()
            self._try_initialise(i1 if current_ok else _NAN, cell_v, reading, bms, keep=True)
        if not math.isfinite(float(self.x.sum()) + float(self.P.sum())):
            raise FloatingPointError("non-finite state")
        self._last = self._estimate(innov, nis)
        return self._last

    def _watch_flicker(self, reading_k: float, dt: float) -> None:
        """Count the sensor's flickers; `flicker_count` of them turn auto's edge update soft:
        it assumes a reading changes only when the value crosses an edge, and a sensor whose
        readings flicker has noise it was not told of (weigh its bands instead)."""
        if not self._flicker.observe(reading_k, dt):
            return
        self.counters["flickers"] += 1
        cfg = self.config
        if (
            cfg.band_update == "auto"
            and self._band_mode == "edge"
            and self.counters["flickers"] >= cfg.flicker_count
        ):
            self._band_mode = "soft"
            self.counters["band_turned_soft"] += 1

    # ------------------------------------------------------------------ filter pieces

    def _sigma_points(self) -> NDArray[np.float64]:
        try:
            return self._sp.draw(self.x, self.P)
        except np.linalg.LinAlgError:
            self.counters["spd_repairs"] += 1
            ensure_spd(self.P, self._floor)
            return self._sp.draw(self.x, self.P)  # a second failure: step() restarts

    def _predict(self, dt: float, i1: float, rms: float | None, current_unknown: bool):
        """Unscented predict through one TECM step; returns the sigma points' voltages."""
        cfg = self.config
        x = self.x
        sig = self._sigma_points()
        cell_t0 = sig[:, 3].copy() if self._i_ts is not None else None
        r_scale = np.exp(sig[:, self._i_r]) if self._i_r is not None else 1.0
        c_scale = np.exp(sig[:, self._i_c]) if self._i_c is not None else 1.0
        q_scale = np.exp(sig[:, self._i_q]) if self._i_q is not None else 1.0
        amb = self._ambient_k if self._ambient_k == self._ambient_k else x[3]
        res = self.tecm.step_many(
            sig[:, 0], sig[:, 1], sig[:, 2], sig[:, 3], self._i_end, i1, dt, amb, rms,
            r_scale, c_scale, params_at=(min(max(x[0], 0.0), 1.0), x[3]), ocv_temp_k=x[3],
            capacity_scale=q_scale,
        )  # fmt: skip
        if cell_t0 is not None:
            its = self._i_ts
            sig[:, its] = lag_step(sig[:, its], cell_t0, res.temp_k, dt, cfg.sensor_lag_s)
        sig[:, 0] = res.soc
        sig[:, 1] = res.u_rc1_v
        sig[:, 2] = res.u_rc2_v
        sig[:, 3] = res.temp_k
        q = self._q_diag
        charge = abs(0.5 * (self._i_end + i1)) * dt / self._q_as
        heating = abs(float(res.heat_w[0])) * dt / self._mc
        extra = 0.5 if current_unknown else 0.0  # a held current may be half wrong
        q[0] = cfg.q_soc**2 * dt + (cfg.q_soc_rel**2 + extra**2) * charge * charge
        q[1] = q[2] = cfg.q_u_rc_v**2 * dt
        q[3] = cfg.q_temp_k**2 * dt + (cfg.q_temp_rel**2 + extra**2) * heating * heating
        if self._i_r is not None:
            q[self._i_r] = cfg.q_ln_r_scale**2 * dt
        if self._i_c is not None:
            q[self._i_c] = cfg.q_ln_cooling_scale**2 * dt
        if self._i_q is not None:
            q[self._i_q] = cfg.q_ln_capacity_scale**2 * dt
        if self._i_ts is not None:
            q[self._i_ts] = 1e-10 * dt
        if self._i_off is not None:
            q[self._i_off] = cfg.q_sensor_offset_k**2 * dt
        if self._i_vb is not None:
            q[self._i_vb] = cfg.q_voltage_bias_v**2 * dt
        if self._i_bb is not None:  # Gauss-Markov: b <- phi b, variance kept at sigma^2
            phi = math.exp(-dt / cfg.soc_bms_bias_tau_s)
            sig[:, self._i_bb] *= phi
            q[self._i_bb] = cfg.soc_bms_bias_sigma**2 * (1.0 - phi * phi)
        self.x, self.P = _central_transform(sig, self._sp.wm, self._sp.wc, np.diag(q))
        self._sig = sig
        self.counters["predicted"] += 1
        return res.voltage_v if self._i_vb is None else res.voltage_v + sig[:, self._i_vb]

    def _update_voltage(self, volt_sig: NDArray[np.float64], cell_v: float):
        wm, wc = self._sp.wm, self._sp.wc
        v_mean = float(wm @ volt_sig)
        dz = volt_sig - v_mean
        s = float(wc @ (dz * dz)) + self.config.voltage_noise_v**2
        pxz = cross_covariance(wc, self._sig - self.x, dz)
        nu = cell_v - v_mean
        cfg = self.config
        bms_fresh = cfg.use_soc_bms and self.ages_s["soc_bms_pct"] <= cfg.bms_soc_fresh_s
        scalar_update(
            self.x, self.P, pxz, s, nu, self._volt_frozen_soc if bms_fresh else self._volt_frozen
        )
        return (nu, nu * nu / s), 1

    def _update_linear(self, i: int, z: float, r: float):
        pxz = self.P[:, i].copy()
        s = pxz[i] + r
        nu = z - self.x[i]
        scalar_update(self.x, self.P, pxz, s, nu)
        return (nu, nu * nu / s), 1

    def _update_bms(self, bms: float):
        """BMS SOC = SOC + its slowly wandering bias (if modelled) + white noise."""
        j = self._i_bb
        if j is None:
            return self._update_linear(0, bms, self.config.soc_bms_noise**2)
        pxz = self.P[:, 0] + self.P[:, j]
        s = pxz[0] + pxz[j] + self.config.soc_bms_noise**2
        nu = bms - self.x[0] - self.x[j]
        scalar_update(self.x, self.P, pxz, s, nu)
        return (nu, nu * nu / s), 1

    def _update_temperature(self, reading: float):
        """The sensor's update: at the band edge after a one-step change, else the band."""
        cfg = self.config
        i, j = self._i_meas, self._i_off
        pxz = self.P[:, i].copy()
        m = self.x[i]
        if j is not None:
            pxz += self.P[:, j]
            m += self.x[j]
        s2 = pxz[i] + (pxz[j] if j is not None else 0.0)
        noise2 = cfg.sensor_noise_k**2
        q = cfg.sensor_step_k
        if q <= 0.0:
            s = s2 + max(noise2, 1e-8)
            nu = reading - m
            scalar_update(self.x, self.P, pxz, s, nu)
            return (nu, nu * nu / s), 1
        prev = self._prev_reading
        edge_mode = self._band_mode == "edge"
        if edge_mode and prev == prev and abs(abs(reading - prev) - q) < 1e-6 * q:
            self.counters["edge_updates"] += 1
            s = s2 + noise2 + cfg.edge_sigma_k**2
            nu = 0.5 * (reading + prev) - m
            scalar_update(self.x, self.P, pxz, s, nu)
            return (nu, nu * nu / s), 1
        low, high = band_of(reading, q)
        d = band_distance(m, low, high)
        if edge_mode:
            if d != 0.0:  # the estimate has left the band: the value is at the edge it crossed
                self.counters["band_updates"] += 1
                s = s2 + noise2 + cfg.edge_sigma_k**2
                scalar_update(self.x, self.P, pxz, s, -d)
                return (-d, d * d / s), 1
            return (0.0, 0.0), 1
        g, h = band_site(m, low, high, max(math.sqrt(noise2), 1e-3 * q))
        if h * s2 < 1e-9:  # a reading that agrees with the estimate: nothing new
            return (0.0, 0.0), 1
        self.counters["band_updates"] += 1
        r = 1.0 / h  # the site as a pseudo-measurement z = m + g/H of variance 1/H
        nu = g * r
        s = s2 + r
        scalar_update(self.x, self.P, pxz, s, nu)
        return (nu, nu * nu / s), 1

    def _constrain(self) -> None:
        """SOC in [0, 1], factors in their band, P symmetric (repaired if it must be)."""
        x = self.x
        x[0] = min(max(x[0], 0.0), 1.0)
        if self._i_r is not None:
            x[self._i_r] = min(max(x[self._i_r], self._ln_r_band[0]), self._ln_r_band[1])
        if self._i_c is not None:
            x[self._i_c] = min(max(x[self._i_c], self._ln_c_band[0]), self._ln_c_band[1])
        if self._i_q is not None:
            x[self._i_q] = min(max(x[self._i_q], self._ln_q_band[0]), self._ln_q_band[1])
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
        cfg = self.config
        cell = self.tecm.cell
        at_rest = i_cell == i_cell and is_at_rest(i_cell, cell.capacity_ah, cfg.rest_current_c)
        amb_k = self._ambient_k
        soaked = at_rest and amb_k == amb_k
        use_reading = cfg.use_temp_sensor and reading_k == reading_k
        if not (use_reading or soaked):
            return False
        q = cfg.sensor_step_k
        band_var = q * q / 12.0 + cfg.sensor_noise_k**2
        t_guess_k = amb_k if soaked else reading_k
        if cfg.init_soc_from_bms and bms == bms:
            soc = min(max(bms, 0.0), 1.0)
            soc_var = cfg.soc_bms_noise**2 + cfg.soc_bms_bias_sigma**2
        elif cell_v == cell_v and i_cell == i_cell:
            soc, sd = soc_from_ocv(
                cell, cell_v, t_guess_k - KELVIN, i_cell, cfg.voltage_noise_v, cfg.soc_init_sigma
            )
            soc_var = sd * sd
        elif keep:
            soc, soc_var = float(self.x[0]), cfg.soc_init_sigma**2
        else:
            return False
        n = self._n
        x = np.zeros(n)
        p = np.zeros((n, n))
        x[0], p[0, 0] = soc, soc_var
        # relaxed at rest; under load anywhere between relaxed and settled (|I| R_k)
        i_abs = abs(i_cell) if i_cell == i_cell else 0.0
        (_, r1, r2, _, _), _ = cell.rc_at(soc, t_guess_k - KELVIN, i_abs)
        p[1, 1] = cfg.u_rc_init_sigma_v**2 + (i_abs * r1) ** 2
        p[2, 2] = cfg.u_rc_init_sigma_v**2 + (i_abs * r2) ** 2
        # (index, prior sigma, kept on a restart): the factors start with ln f = 0, at the
        # cell file's values (the estimate runs on the central point, `_central_transform`);
        # they and a learned sensor offset are what was learned and are kept on a restart,
        # the voltage and BMS biases are restarted with the rest of the state
        priors = (
            (self._i_r, cfg.r_scale_init_sigma, True),
            (self._i_c, cfg.cooling_scale_init_sigma, True),
            (self._i_q, cfg.capacity_scale_init_sigma, True),
            (self._i_off, cfg.sensor_offset_sigma_k, True),
            (self._i_vb, cfg.voltage_bias_sigma_v, False),
            (self._i_bb, cfg.soc_bms_bias_sigma, False),
        )
        for i, sd, kept in priors:
            if i is not None:
                x[i] = self.x[i] if keep and kept else 0.0
                p[i, i] = sd * sd
        if soaked:
            self._set_temperature(x, p, t_guess_k, cfg.soak_sigma_k**2, _SOAK_LEAD_VAR_K2)
        else:  # under load a lagging sensor may trail the cell by ~0.1 K
            self._set_temperature(x, p, t_guess_k, band_var, 0.01)
        self.x, self.P = x, p
        if soaked and use_reading:
            low, high = band_of(reading_k, q) if q > 0 else (reading_k, reading_k)
            i, j = self._i_meas, self._i_off
            m = x[i] + (x[j] if j is not None else 0.0)
            var = p[i, i] + (p[j, j] if j is not None else 0.0) + cfg.sensor_noise_k**2
            if abs(band_distance(m, low, high)) > 4.0 * math.sqrt(var):  # not soaked after all
                t0 = reading_k - x[j] if j is not None else reading_k
                self._set_temperature(x, p, t0, band_var, 0.01)
            else:  # the soaked prior, then what the first reading's band adds to it
                self._prev_reading = _NAN
                self._update_temperature(reading_k)
        self._prev_reading = reading_k
        self.initialised = True
        return True

    def _set_temperature(self, x, p, temp_k: float, var: float, lead_var: float = 0.0) -> None:
        """Cell (and sensor) temperature start: the sensor sits where the cell is, the cell
        ahead of a lagging sensor by up to `lead_var` (about 1 mK for a soaked pack)."""
        x[3], p[3, 3] = temp_k, var
        if self._i_ts is not None:
            its = self._i_ts
            x[its] = temp_k
            p[its, its] = var
            p[3, its] = p[its, 3] = var
            p[3, 3] = var + lead_var

    def set_soc(self, soc: float, sigma: float) -> None:
        """Replace the SOC estimate (e.g. a persisted one after a long stop), uncorrelated."""
        self.x[0] = min(max(float(soc), 0.0), 1.0)
        self.P[0, :] = 0.0
        self.P[:, 0] = 0.0
        self.P[0, 0] = float(sigma) ** 2
        self._last = self._estimate({}, 0.0)

    # ------------------------------------------------------------------ output, persistence

    def _estimate(self, innov: dict[str, float], nis: float) -> Estimate:
        x, p = self.x, self.P
        if not self.initialised:
            return Estimate(
                False, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN,
                _NAN,
                {}, dict(self.ages_s), self.counters["resets"], 0.0,
            )  # fmt: skip
        r, r_sd = _factor(x, p, self._i_r)
        c, c_sd = _factor(x, p, self._i_c)
        q, q_sd = _factor(x, p, self._i_q)
        off = float(x[self._i_off]) if self._i_off is not None else self.config.sensor_offset_k
        return Estimate(
            True,
            float(x[3]) - KELVIN,
            math.sqrt(p[3, 3]),
            float(x[0]),
            math.sqrt(p[0, 0]),
            float(x[1]),
            float(x[2]),
            r,
            r_sd,
            c,
            c_sd,
            q,
            q_sd,
            off,
            {k: float(innov.get(k, _NAN)) for k in ("voltage_v", "temp_k", "soc")},
            dict(self.ages_s),
            self.counters["resets"],
            float(nis),
        )

    @property
    def estimate(self) -> Estimate:
        """The last tick's estimate."""
        return self._last

    def to_dict(self) -> dict[str, Any]:
        """The full state as plain JSON types (infinite ages as None)."""
        return {
            "schema": SCHEMA,
            "states": list(self.layout.names),
            "initialised": self.initialised,
            "x": self.x.tolist(),
            "P": self.P.tolist(),
            "ages_s": {k: (None if math.isinf(v) else v) for k, v in self.ages_s.items()},
            "counters": dict(self.counters),
            "current_end_a": self._i_end,
            "current_valid_a": self._i_valid,
            "ambient_k": None if self._ambient_k != self._ambient_k else self._ambient_k,
            "previous_reading_k": (
                None if self._prev_reading != self._prev_reading else self._prev_reading
            ),
            "guard": self._guard.to_dict(),
            "band_update": self._band_mode,
            "flicker": self._flicker.to_dict(),
            "config": self.config.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any], tecm: Tecm) -> Estimator:
        """Resume from `to_dict` output; the layout must match this TECM and config."""
        if d.get("schema") != SCHEMA:
            raise ValueError(f"estimator state: schema must be {SCHEMA!r}, got {d.get('schema')!r}")
        est = cls(tecm, EstimatorConfig.from_dict(d["config"]))
        if list(est.layout.names) != list(d["states"]):
            raise ValueError(
                f"estimator state: states {d['states']} do not match {list(est.layout.names)}"
            )
        est.initialised = bool(d["initialised"])
        est.x = np.array(d["x"], dtype=float)
        est.P = np.array(d["P"], dtype=float)
        if est.x.shape != (est._n,) or est.P.shape != (est._n, est._n):
            raise ValueError("estimator state: x or P has the wrong shape")
        est.ages_s = {k: math.inf if v is None else float(v) for k, v in d["ages_s"].items()}
        est.counters = {k: int(d["counters"].get(k, 0)) for k in COUNTERS}
        est._i_end = float(d["current_end_a"])
        est._i_valid = float(d["current_valid_a"])
        est._ambient_k = _NAN if d["ambient_k"] is None else float(d["ambient_k"])
        prev = d["previous_reading_k"]
        est._prev_reading = _NAN if prev is None else float(prev)
        est._guard.load(d["guard"])
        if "flicker" in d:  # a state saved before the flicker watch starts it afresh
            if d["band_update"] not in ("edge", "soft"):
                raise ValueError(f"estimator state: band_update {d['band_update']!r}")
            est._band_mode = d["band_update"]
            est._flicker.load(d["flicker"])
        est._last = est._estimate({}, 0.0)
        return est


def _central_transform(sig, wm, wc, q) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The predicted state is the central sigma point, the TECM stepped at the estimate
    itself; its covariance is the unscented one plus the squared distance of that point from
    the sigma points' mean (the spread about the point the estimate is, not about a mean it
    is not).

    Why not the unscented mean: a factor held as its logarithm is skewed, and the mean over
    sigma points runs the TECM on the factor's average over its prior, not on its most
    probable value. With the cooling prior's sigma of 0.5 in ln c that is an hA about 15 %
    above the cell file's until readings say otherwise, and a nominal cell's estimate drifts
    away from an open loop that was right (measured: 15.0 against 2.4 mK RMSE on a cooled
    bus drive with a 1 degC sensor; 1.8 mK with the central point).
    """
    x_mean, p_ut = unscented_transform(sig, wm, wc, q)
    x = sig[0].copy()
    d = x - x_mean
    p_ut += d[:, None] * d
    return x, p_ut


def _finite(v: Any) -> float:
    """float(v) if it is a finite number, else NaN (never raises)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return _NAN
    return f if math.isfinite(f) else _NAN


def _factor(x, p, i: int | None) -> tuple[float, float]:
    """A factor held as its logarithm, ln f ~ N(m, v): exp(m), the value the estimate runs
    on (`_central_transform`; the median of f), and its 1-sigma; 1 where not learned."""
    if i is None:
        return 1.0, 0.0
    v = p[i, i]
    f = math.exp(x[i])
    return f, f * math.exp(0.5 * v) * math.sqrt(math.expm1(v))
