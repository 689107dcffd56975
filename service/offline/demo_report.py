"""What `packtherm demo` shows at the end: the summary lines and demo.png.

The forecast error is measured against the log's own later temperature: the forecast
made at tick t for t + 60 s and t + 120 s against the CAN temperature signal at that time
(the bundled DBC's 0.5 degC resolution, so about 0.14 K of it is the signal's rounding)
and against the estimate at that time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.service.onboard.pipeline import TickResult

HORIZONS_S = (60, 120)


@dataclass
class DemoRecord:
    """Per tick: time, the CAN temperature, the estimate, the advice scenario's forecast."""

    tick: list[int] = field(default_factory=list)
    sensor_c: list[float] = field(default_factory=list)
    estimate_c: list[float] = field(default_factory=list)
    forecast_c: list[np.ndarray | None] = field(default_factory=list)
    precool: list[bool] = field(default_factory=list)
    received: dict[str, int] = field(default_factory=dict)

    def add(self, r: TickResult) -> None:
        self.tick.append(r.tick)
        self.sensor_c.append(r.inputs.temp_c)
        self.estimate_c.append(r.estimate.temp_c if r.estimate.initialised else math.nan)
        first = next(iter(r.forecasts.values()), None)
        self.forecast_c.append(None if first is None else np.asarray(first.temps_c))
        self.precool.append(bool(r.advice is not None and r.advice.recommend))


def forecast_errors(rec: DemoRecord) -> dict[int, dict[str, float]]:
    """MAE (K) at each horizon, against the later CAN temperature and the later estimate."""
    sensor, est = np.asarray(rec.sensor_c), np.asarray(rec.estimate_c)
    out = {}
    for h in HORIZONS_S:
        vs_sensor, vs_est = [], []
        for k, f in enumerate(rec.forecast_c):
            if f is None or k + h >= len(sensor) or len(f) < h:
                continue
            if math.isfinite(sensor[k + h]):
                vs_sensor.append(abs(f[h - 1] - sensor[k + h]))
            if math.isfinite(est[k + h]):
                vs_est.append(abs(f[h - 1] - est[k + h]))
        out[h] = {
            "vs_can_temp_k": float(np.mean(vs_sensor)) if vs_sensor else math.nan,
            "vs_estimate_k": float(np.mean(vs_est)) if vs_est else math.nan,
            "forecasts": len(vs_est),
        }
    return out


def summarise(rec: DemoRecord, runner: Any, wall_s: float, missed: int, png: Path) -> list[str]:
    """The summary lines printed at the end of the demo."""
    est = np.asarray(rec.estimate_c)
    peak = float(np.nanmax(est)) if np.isfinite(est).any() else math.nan
    k_peak = int(np.nanargmax(est)) if np.isfinite(est).any() else 0
    events = sum(1 for a, b in zip([False, *rec.precool], rec.precool, strict=False) if b and not a)
    errors = forecast_errors(rec)
    st = runner.stats
    lines = [
        f"ticks {st.ticks} in {wall_s:.0f} s; published: "
        + ", ".join(f"{k} {v}" for k, v in sorted(st.published.items()))
        + f"; received by the subscriber: {rec.received.get('forecast', 0)} forecasts"
        + (f" ({missed} missed)" if missed else ""),
        f"peak estimate {peak:.2f} degC at {k_peak} s; pre-cool recommended {events} time(s), "
        f"{sum(rec.precool)} s in all (limit {runner.config.precool.limit_c:g} degC)",
    ]
    for h, e in errors.items():
        lines.append(
            f"forecast {h} s ahead ({e['forecasts']} forecasts): mean |error| "
            f"{e['vs_estimate_k']:.3f} K against the later estimate, {e['vs_can_temp_k']:.3f} K "
            "against the later CAN temperature (0.5 degC resolution)"
        )
    lines.append(f"plot: {png}")
    return lines


def write_plot(rec: DemoRecord, limit_c: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.asarray(rec.tick, dtype=float) / 60.0
    fig, ax = plt.subplots(figsize=(11, 5.5), constrained_layout=True)
    on = np.asarray(rec.precool)
    if on.any():
        ax.fill_between(t, 0, 1, where=on, transform=ax.get_xaxis_transform(), color="tab:blue",
                        alpha=0.12, lw=0, label="pre-cooling recommended")  # fmt: skip
    ax.step(t, rec.sensor_c, where="post", color="0.55", lw=0.8,
            label="CAN temperature (0.5 °C resolution)")  # fmt: skip
    ax.plot(t, rec.estimate_c, color="k", lw=1.3, label="estimate (Kalman-corrected TECM)")
    for k, f in enumerate(rec.forecast_c):
        if f is not None and k % 30 == 0:
            ax.plot(t[k] + np.arange(1, len(f) + 1) / 60.0, f, color="tab:red", lw=0.8, alpha=0.7,
                    label="120 s forecasts (every 30 s)" if k == 0 or not ax.lines[2:] else None)  # fmt: skip
    ax.axhline(
        limit_c, color="tab:blue", ls="--", lw=0.9, label=f"pre-cooling limit {limit_c:g} °C"
    )
    ax.set_xlabel("time since the start of the log (min)")
    ax.set_ylabel("cell temperature (°C)")
    ax.set_title(
        "packtherm demo: bundled bus trip, estimate, 2-minute forecasts, pre-cooling advice"
    )
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    unique = dict(zip(labels, handles, strict=True))
    ax.legend(unique.values(), unique.keys(), loc="upper left", fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
