"""One drive log through the estimator against physics truth: what `packtherm estimate` and
the benchmark run.

Truth is the log's `temp_c` and `soc_pct` (reference physics data). The estimator gets the
log's pack current, pack voltage and ambient, a temperature sensor made from the truth
(`signals.simulate_temp_sensor`) and a BMS SOC made from the truth
(`signals.simulate_bms_soc`), and a TECM of a possibly mis-set cell (`perturb_cell`, and
the cooling factor on hA). The open-loop TECM runs the same mis-set cell from the same
information the estimator starts from (its initial SOC and temperature, taken from the
first valid tick), so the comparison is fair: neither starts from the truth.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import PackLayout, Tecm
from packtherm.models.units import KELVIN

from .config import EstimatorConfig
from .estimator import Estimator
from .perturb import perturb_cell
from .signals import simulate_bms_soc, simulate_temp_sensor


@dataclass(frozen=True)
class SensorSpec:
    """The simulated cell temperature sensor (what CAN would carry)."""

    step_k: float = 1.0
    noise_k: float = 0.0
    lag_s: float = 0.0
    offset_k: float = 0.0
    dropouts_s: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True)
class BmsSpec:
    """The simulated BMS SOC signal: Gauss-Markov error, resolution."""

    error_sigma_pct: float = 0.5
    error_tau_s: float = 600.0
    resolution_pct: float = 0.5


@dataclass(frozen=True)
class Perturbation:
    """How the cell given to the estimator and the open loop is mis-set."""

    r: float = 1.0
    capacity: float = 1.0
    cooling: float = 1.0


@dataclass
class ReplayResult:
    table: dict[str, NDArray[np.float64]]
    report: dict[str, Any]
    final_state: dict[str, Any] = field(default_factory=dict)


COLUMNS = (
    "time_s", "temp_true_c", "temp_sensor_c", "temp_open_loop_c", "temp_est_c",
    "temp_est_sigma_k", "soc_true_pct", "soc_bms_pct", "soc_open_loop_pct", "soc_est_pct",
    "soc_est_sigma_pct", "r_scale_est", "cooling_scale_est", "capacity_scale_est",
    "heat_scale_est", "sensor_offset_est_k", "consistency_nis", "model_distrusted",
    "innovation_voltage_mv", "resets",
)  # fmt: skip


def replay_drive(
    log: Mapping[str, NDArray[np.float64]],
    cell: CellParameters,
    pack: PackLayout,
    cooling_w_per_k: float,
    config: EstimatorConfig,
    sensor: SensorSpec = SensorSpec(),
    bms: BmsSpec = BmsSpec(),
    perturb: Perturbation = Perturbation(),
    soc_start_error_pct: float = 0.0,
    seed: int = 0,
) -> ReplayResult:
    """Run the estimator and the open loop over one drive log; arrays and metrics."""
    t = np.asarray(log["time_s"], dtype=float)
    n = len(t)
    truth_t = np.asarray(log["temp_c"], dtype=float)
    truth_soc = np.asarray(log["soc_pct"], dtype=float)
    rng = np.random.default_rng(seed)
    reading = simulate_temp_sensor(
        t, truth_t, sensor.step_k, sensor.noise_k, sensor.lag_s, sensor.offset_k,
        sensor.dropouts_s, rng,
    )  # fmt: skip
    soc_bms = simulate_bms_soc(
        t, truth_soc, bms.error_sigma_pct, bms.error_tau_s, bms.resolution_pct, rng
    )
    model_cell = perturb_cell(cell, perturb.r, perturb.capacity)
    tecm = Tecm(model_cell, pack, cooling_w_per_k * perturb.cooling)
    est = Estimator(tecm, config)
    cur, volt, amb = (
        np.asarray(log[k], dtype=float) for k in ("current_a", "voltage_v", "ambient_c")
    )
    rms = log.get("current_rms_a")
    out = {k: np.full(n, np.nan) for k in COLUMNS}
    out["time_s"], out["temp_true_c"], out["temp_sensor_c"] = t, truth_t, reading
    out["soc_true_pct"], out["soc_bms_pct"] = truth_soc, soc_bms
    cost = []
    k0 = -1
    start = None
    perf = time.perf_counter
    for k in range(n):
        dt = float(t[k] - t[k - 1]) if k else 1.0
        r = float(rms[k]) if rms is not None else math.nan
        c0 = perf()
        e = est.step(dt, cur[k], r, volt[k], reading[k], soc_bms[k], amb[k])
        c1 = perf()
        if k0 >= 0:
            cost.append(c1 - c0)
        elif e.initialised:
            k0 = k
            if soc_start_error_pct:
                est.set_soc(e.soc + soc_start_error_pct / 100.0, config.soc_init_sigma)
                e = est.estimate
            start = (e.soc, e.temp_c)
        if e.initialised:
            out["temp_est_c"][k] = e.temp_c
            out["temp_est_sigma_k"][k] = e.temp_sigma_k
            out["soc_est_pct"][k] = 100.0 * e.soc
            out["soc_est_sigma_pct"][k] = 100.0 * e.soc_sigma
            out["r_scale_est"][k] = e.r_scale
            out["cooling_scale_est"][k] = e.cooling_scale
            out["capacity_scale_est"][k] = e.capacity_scale
            out["heat_scale_est"][k] = e.heat_scale
            out["consistency_nis"][k] = e.consistency_nis
            out["model_distrusted"][k] = float(e.model_distrusted)
            out["sensor_offset_est_k"][k] = e.sensor_offset_k
            out["innovation_voltage_mv"][k] = 1e3 * e.innovations.get("voltage_v", math.nan)
            out["resets"][k] = e.resets
    if start is not None and k0 < n - 1:
        traj = tecm.simulate(
            t[k0:],
            cur[k0:] / pack.parallel,
            tecm.rest_state(start[0], start[1]),
            amb[k0:] + KELVIN,
        )
        out["temp_open_loop_c"][k0:] = traj.temp_k - KELVIN
        out["soc_open_loop_pct"][k0:] = 100.0 * traj.soc
    report = _report(out, k0, est, cost, start)
    report["sensor"] = sensor.__dict__ | {"dropouts_s": [list(d) for d in sensor.dropouts_s]}
    report["bms_soc"] = bms.__dict__
    report["perturb"] = perturb.__dict__
    report["soc_start_error_pct"] = soc_start_error_pct
    report["model_cooling_w_per_k"] = tecm.cooling_w_per_k
    return ReplayResult(out, report, est.to_dict())


def _errors(err: NDArray[np.float64]) -> dict[str, float]:
    e = err[np.isfinite(err)]
    if not len(e):
        return {"rmse": math.nan, "mae": math.nan, "max": math.nan, "samples": 0}
    return {
        "rmse": float(np.sqrt(np.mean(e * e))),
        "mae": float(np.mean(np.abs(e))),
        "max": float(np.max(np.abs(e))),
        "samples": len(e),
    }


def _sigma_check(err: NDArray[np.float64], sigma: NDArray[np.float64]) -> dict[str, float]:
    """Is the reported 1-sigma honest? The share of samples whose error is beyond 2 and 3
    sigma (a Gaussian's: 0.046 and 0.0027) and the median |error| / sigma (0.67)."""
    ok = np.isfinite(err) & np.isfinite(sigma) & (sigma > 0)
    if not ok.any():
        return {"beyond_2_sigma": math.nan, "beyond_3_sigma": math.nan, "median_abs_z": math.nan}
    z = np.abs(err[ok]) / sigma[ok]
    return {
        "beyond_2_sigma": float(np.mean(z > 2.0)),
        "beyond_3_sigma": float(np.mean(z > 3.0)),
        "median_abs_z": float(np.median(z)),
    }


def time_to_within(time_s, err, limit) -> float:
    """Seconds from the first sample until |err| first comes within `limit` (NaN: never)."""
    good = np.nonzero(np.abs(err) <= limit)[0]
    return float(time_s[good[0]] - time_s[0]) if len(good) else math.nan


def time_to_stay_within(time_s, err, limit) -> float:
    """Seconds from the first sample after which |err| stays within `limit` (NaN: never)."""
    bad = np.nonzero(~(np.abs(err) <= limit))[0]
    if not len(bad):
        return 0.0
    last = bad[-1]
    return math.nan if last == len(err) - 1 else float(time_s[last + 1] - time_s[0])


def _report(out, k0: int, est: Estimator, cost: Sequence[float], start) -> dict[str, Any]:
    sl = slice(max(k0, 0), None)
    truth = out["temp_true_c"][sl]
    t = out["time_s"][sl]
    soc_err = out["soc_est_pct"][sl] - out["soc_true_pct"][sl]
    bms_err = out["soc_bms_pct"][sl] - out["soc_true_pct"][sl]
    e = est.estimate
    cost_us = np.asarray(cost) * 1e6
    return {
        "initialised_at_s": float(out["time_s"][k0]) if k0 >= 0 else None,
        "start": None if start is None else {"soc": start[0], "temp_c": start[1]},
        "start_temp_error_k": None if start is None else start[1] - float(truth[0]),
        "temperature_k": {
            "sensor": _errors(out["temp_sensor_c"][sl] - truth),
            "open_loop": _errors(out["temp_open_loop_c"][sl] - truth),
            "estimate": _errors(out["temp_est_c"][sl] - truth),
            "estimate_sigma_check": _sigma_check(
                out["temp_est_c"][sl] - truth, out["temp_est_sigma_k"][sl]
            ),
            "temp_rise_k": float(np.max(truth) - truth[0]),
        },
        "soc_pct": {
            "bms": _errors(bms_err),
            "open_loop": _errors(out["soc_open_loop_pct"][sl] - out["soc_true_pct"][sl]),
            "estimate": _errors(soc_err),
            "estimate_sigma_check": _sigma_check(soc_err, out["soc_est_sigma_pct"][sl]),
            "final_error": float(soc_err[-1]),
            "time_to_1pct_s": time_to_within(t, soc_err, 1.0),
            "time_to_stay_1pct_s": time_to_stay_within(t, soc_err, 1.0),
            "max_error_after_60s": float(np.nanmax(np.abs(soc_err[t - t[0] >= 60.0])))
            if t[-1] - t[0] >= 60.0
            else math.nan,
            "bms_max_error_after_60s": float(np.nanmax(np.abs(bms_err[t - t[0] >= 60.0])))
            if t[-1] - t[0] >= 60.0
            else math.nan,
        },
        "end": {
            "r_scale": e.r_scale,
            "r_scale_sigma": e.r_scale_sigma,
            "cooling_scale": e.cooling_scale,
            "cooling_scale_sigma": e.cooling_scale_sigma,
            "capacity_scale": e.capacity_scale,
            "capacity_scale_sigma": e.capacity_scale_sigma,
            "heat_scale": e.heat_scale,
            "heat_scale_sigma": e.heat_scale_sigma,
            "sensor_offset_k": e.sensor_offset_k,
        },
        "resets": est.counters["resets"],
        "counters": dict(est.counters),
        "cost_per_tick_us": {
            "median": float(np.median(cost_us)) if len(cost_us) else math.nan,
            "p90": float(np.percentile(cost_us, 90)) if len(cost_us) else math.nan,
            "ticks": len(cost_us),
        },
        "states": list(est.layout.names),
    }
