"""Writing what `packtherm evaluate` measured: forecasts.csv, report.md, figures.

forecasts.csv has one row per drive, origin, forecaster, scenario and horizon:
`drive,origin_s,time_s,model,scenario,horizon_s,temp_pred_c`, time_s being the instant
forecast (origin + horizon), whose truth is the drive's own temp_c at time_s.
The figures follow the paper's Figures 17 (a NARX forecast against the measured
temperature, and its error) and 18 (NARX against TECM), with the series of values
forecast `horizon` seconds ahead drawn at the instant they are for.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from packtherm.models.forecast.evaluation import DriveForecasts

PAPER_TABLE12 = {  # paper Table 12 and section 4.3 (bus cycle, 2 min ahead)
    "TECM": {"max_abs_k": 1.56, "mean_abs_k": 0.13, "mse_k2": 0.0124, "compute_s": 1.0},
    "ANN": {"max_abs_k": 1.20, "mean_abs_k": 0.11, "mse_k2": 0.0058, "compute_s": 0.2},
}


def write_forecasts_csv(
    path: Path, runs: Sequence[DriveForecasts], horizons: Sequence[int]
) -> None:
    with path.open("w") as f:
        f.write("drive,origin_s,time_s,model,scenario,horizon_s,temp_pred_c\n")
        for run in runs:
            t = run.drive.time_s
            for (model, scenario), preds in run.preds.items():
                for h in horizons:
                    for o, v in zip(run.origins, preds[:, h - 1], strict=True):
                        f.write(
                            f"{run.drive.name},{t[o]:.0f},{t[o + h]:.0f},{model},{scenario},{h},{v:.4f}\n"
                        )


def best_onboard(scores: dict[str, Any], model: str, horizon: int) -> str | None:
    """The non-oracle scenario of `model` with the lowest MSE in a score block."""
    best, best_mse = None, np.inf
    for key, by_h in scores.items():
        name, scenario = key.split("|")
        if name == model and scenario not in ("oracle", "-"):
            mse = by_h[str(horizon)]["mse_k2"]
            if mse < best_mse:
                best, best_mse = scenario, mse
    return best


def _fmt(v: float | None, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def score_table(scores: dict[str, Any], horizon: int) -> list[str]:
    lines = [
        "| forecaster | scenario | max [K] | mean [K] | MSE [K^2] | R | skill | ms/forecast |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, by_h in scores.items():
        m = by_h[str(horizon)]
        name, scenario = key.split("|")
        lines.append(
            f"| {name} | {scenario} | {m['max_abs_k']:.3f} | {m['mean_abs_k']:.4f} | "
            f"{m['mse_k2']:.5f} | {_fmt(m['r'], '.4f')} | {_fmt(m['skill'], '.3f')} | "
            f"{m['compute_s_median'] * 1e3:.3f} |"
        )
    return lines


def write_report_md(path: Path, report: dict[str, Any], horizons: Sequence[int]) -> None:
    lines = [
        "# Forecast evaluation",
        "",
        f"Model `{report['model']}`; forecasts every {report['every_s']} s from "
        f"{report['first_s']} s on; every forecast of an origin starts from: {report['start']}.",
        "Skill = 1 - MSE / MSE(persistence) at the same horizon and origins.",
        "",
    ]
    for h in horizons:
        lines += [f"## All drives, {h} s ahead", "", *score_table(report["overall"], h), ""]
    for name, d in report["drives"].items():
        lines += [
            f"## {name} ({d['pack']}, hA {d['cooling_w_per_k']:g} W/K, rise {d['rise_k']:.2f} K)",
            "",
        ]
        for h in horizons:
            lines += [f"{h} s ahead:", "", *score_table(d["scores"], h), ""]
    path.write_text("\n".join(lines) + "\n")


def plot_drive(path: Path, run: DriveForecasts, narx: str, horizon: int, scenario: str) -> None:
    """Figures 17-18 in one PNG: truth vs NARX and TECM-forward `horizon` s ahead, errors."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = run.drive
    tt = d.time_s[run.origins + horizon] / 60.0
    truth = run.truth(horizon)
    fig, ax = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True)
    ax[0].plot(d.time_s / 60.0, d.temp_c, "k", lw=1.2, label="reference (physics)")
    series = [
        ((narx, "oracle"), "C0", "-"),
        ((narx, scenario), "C1", "-"),
        (("tecm-forward", "oracle"), "C2", "--"),
        (("tecm-forward", scenario), "C3", "--"),
        (("persistence", "-"), "0.6", ":"),
    ]
    for key, color, ls in series:
        if key not in run.preds:
            continue
        pred = run.at(key, horizon)
        label = f"{key[0]} {key[1] if key[1] != '-' else ''}".strip()
        ax[0].plot(tt, pred, color=color, ls=ls, lw=1, label=label)
        target = ax[1] if key[0] != "tecm-forward" else ax[2]
        target.plot(tt, pred - truth, color=color, ls=ls, lw=0.9, label=label)
    ax[0].set_ylabel("temperature (C)")
    ax[0].set_title(f"{d.name}: forecasts {horizon} s ahead (at the instant forecast)")
    ax[1].set_ylabel("NARX error (K)")
    ax[2].set_ylabel("TECM-forward error (K)")
    ax[2].set_xlabel("time (min)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
