"""Offline evaluation: forecasts from every 10 s of a drive, scored against its own truth.

The drive is replayed tick by tick into an `InputHistory`, as the 1 Hz service would
fill it, and at every origin each forecaster makes its forecasts through the same
`Forecaster.forecast` the service calls (so `compute_s` is the onboard cost). Every
forecast of an origin starts from the same estimate, given by one argument, `start`: a
`StartSource` gives the temperature estimate of every tick (also the history's
temperature column) and the TECM state at an origin. Until the Kalman estimator is
merged that is `TruthStart`: the true temperature, and the state of an open-loop TECM run
over the drive with its temperature replaced by the truth. Switching to the estimator is
passing another `StartSource`.

Scores per forecaster, scenario and horizon h: the errors of the value predicted for
t + h against the logged temperature at t + h, over all origins t: max and mean |error|
(K), MSE (K^2), correlation R, and skill = 1 - MSE / MSE(persistence).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from packtherm.models.cell.params import CellParameters
from packtherm.models.cell.tecm import Tecm, TecmState
from packtherm.models.units import KELVIN

from .channels import I_CURRENT, I_SOC
from .dataset import Drive
from .forecaster import Forecaster, HeatFactors
from .history import InputHistory


class StartSource(Protocol):
    """Where every forecast of an origin starts: the estimate, and the TECM state."""

    temps_c: NDArray[np.float64]  # temperature estimate of every tick of the drive

    def tecm_state(self, n: int) -> TecmState: ...


class TruthStart:
    """The truth temperature; SOC and RC voltages from an open-loop TECM run over the drive."""

    def __init__(self, drive: Drive, cell: CellParameters) -> None:
        self.temps_c = np.asarray(drive.temp_c, dtype=float)
        tecm = Tecm(cell, drive.pack, drive.cooling_w_per_k)
        traj = tecm.simulate(
            drive.time_s - drive.time_s[0],
            drive.raw[:, I_CURRENT] / drive.pack.parallel,
            tecm.rest_state(float(drive.raw[0, I_SOC]), float(drive.temp_c[0])),
            drive.ambient_c + KELVIN,
        )
        self._traj = traj

    def tecm_state(self, n: int) -> TecmState:
        t = self._traj
        assert t.current_a is not None  # a simulate() profile carries its current
        return TecmState(
            float(t.soc[n]),
            float(t.u_rc1_v[n]),
            float(t.u_rc2_v[n]),
            float(self.temps_c[n]) + KELVIN,
            float(t.current_a[n]),
        )


@dataclass
class DriveForecasts:
    """All forecasts of one drive: origins, and per (model, scenario) the trajectories."""

    drive: Drive
    origins: NDArray[np.intp]
    horizon_s: int
    preds: dict[tuple[str, str], NDArray[np.float64]] = field(default_factory=dict)
    compute_s: dict[tuple[str, str], NDArray[np.float64]] = field(default_factory=dict)

    def truth(self, horizon_s: int) -> NDArray[np.float64]:
        return self.drive.temp_c[self.origins + horizon_s]

    def at(self, key: tuple[str, str], horizon_s: int) -> NDArray[np.float64]:
        return self.preds[key][:, horizon_s - 1]


def forecast_origins(n: int, horizon_s: int, every_s: int, first_s: int) -> NDArray[np.intp]:
    """Origins every `every_s` s from `first_s` whose whole horizon lies in the drive."""
    start = first_s + (-first_s) % every_s
    return np.arange(start, n - horizon_s, every_s, dtype=np.intp)


def evaluate_drive(
    drive: Drive,
    forecasters: Sequence[Forecaster],
    scenarios: Sequence[str],
    start: StartSource,
    horizon_s: int = 120,
    every_s: int = 10,
    first_s: int = 60,
    progress: Callable[[int], None] | None = None,
    factors: Callable[[int], HeatFactors] | None = None,
) -> DriveForecasts:
    """Replay `drive` and forecast from every origin with every forecaster and scenario.

    Persistence and trend take no scenario (recorded as '-'). `factors(n)`, if given, is
    what an estimator had learned of the cell by tick n (`Forecaster.forecast`'s factors).
    """
    n = len(drive)
    origins = forecast_origins(n, horizon_s, every_s, first_s)
    out = DriveForecasts(drive, origins, horizon_s)
    keys: list[tuple[Forecaster, str]] = []
    for fc in forecasters:
        for sc in ["-"] if fc.name in ("persistence", "trend") else scenarios:
            keys.append((fc, sc))
            out.preds[(fc.name, sc)] = np.empty((len(origins), horizon_s))
            out.compute_s[(fc.name, sc)] = np.empty(len(origins))
    capacity = max(fc.history_needed(horizon_s) for fc in forecasters)
    history = InputHistory(capacity)
    raw, temps = drive.raw, start.temps_c
    todo = iter(enumerate(origins))
    nxt = next(todo, None)
    for t in range(n):
        r = raw[t]
        history.push(r[0], r[1], r[2], r[3], r[4], r[5], r[6], temps[t])
        if nxt is None or nxt[1] != t:
            continue
        j = nxt[0]
        oracle = raw[t + 1 : t + 1 + horizon_s]
        state = start.tecm_state(t)
        learned = factors(t) if factors is not None else None
        for fc, sc in keys:
            f = fc.forecast(
                history,
                float(temps[t]),
                "heat-average" if sc == "-" else sc,
                horizon_s,
                oracle=oracle,
                tecm_state=state,
                factors=learned,
            )
            out.preds[(fc.name, sc)][j] = f.temps_c
            out.compute_s[(fc.name, sc)][j] = f.compute_s
        if progress:
            progress(j)
        nxt = next(todo, None)
    return out


def metrics(pred: NDArray[np.float64], truth: NDArray[np.float64], mse_persistence: float):
    """max/mean |error| (K), MSE (K^2), R, skill against persistence's MSE."""
    e = pred - truth
    mse = float(np.mean(e * e))
    r = float(np.corrcoef(pred, truth)[0, 1]) if np.std(pred) > 0 and np.std(truth) > 0 else None
    return {
        "max_abs_k": float(np.max(np.abs(e))),
        "mean_abs_k": float(np.mean(np.abs(e))),
        "mse_k2": mse,
        "r": r,
        "skill": 1.0 - mse / mse_persistence if mse_persistence > 0 else None,
    }


def score(runs: Sequence[DriveForecasts], horizons: Sequence[int]) -> dict[str, Any]:
    """Metrics per drive and pooled over all drives, per (model, scenario) and horizon."""

    def block(items: Sequence[DriveForecasts]) -> dict[str, Any]:
        res: dict[str, Any] = {}
        keys = list(items[0].preds)
        for h in horizons:
            truth = np.concatenate([d.truth(h) for d in items])
            pers = np.concatenate([d.at(("persistence", "-"), h) for d in items])
            mse_p = float(np.mean((pers - truth) ** 2))
            for key in keys:
                pred = np.concatenate([d.at(key, h) for d in items])
                m = metrics(pred, truth, mse_p)
                cs = np.concatenate([d.compute_s[key] for d in items])
                m["compute_s_median"] = float(np.median(cs))
                m["forecasts"] = len(pred)
                res.setdefault(f"{key[0]}|{key[1]}", {})[str(h)] = m
        return res

    out: dict[str, Any] = {"drives": {}, "overall": block(runs)}
    for d in runs:
        out["drives"][d.drive.name] = {
            "pack": str(d.drive.pack),
            "cooling_w_per_k": d.drive.cooling_w_per_k,
            "rise_k": d.drive.rise_k,
            "origins": len(d.origins),
            "info": {
                k: d.drive.info.get(k) for k in ("cycle", "driver", "ambient_c", "charging_s")
            },
            "scores": block([d]),
        }
    return out
