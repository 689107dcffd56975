"""estimate.png: truth, sensor, open loop and estimate with its 1-sigma band over time; the
learned resistance (and cooling) factor below."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from numpy.typing import NDArray


def plot_estimate(table: Mapping[str, NDArray[np.float64]], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = table["time_s"] / 60.0
    est, sd = table["temp_est_c"], table["temp_est_sigma_k"]
    fig, ax = plt.subplots(3, 1, figsize=(11, 8.5), sharex=True,
                           gridspec_kw={"height_ratios": [3, 1.3, 1.3]})  # fmt: skip
    a = ax[0]
    a.fill_between(t, est - sd, est + sd, color="C0", alpha=0.25, lw=0, label="estimate ±1σ")
    a.plot(t, table["temp_true_c"], "k", lw=1.2, label="truth (physics cell)")
    a.step(t, table["temp_sensor_c"], "C2", lw=0.9, where="post", label="sensor")
    a.plot(t, table["temp_open_loop_c"], "C1", lw=1, ls="--", label="open-loop TECM")
    a.plot(t, est, "C0", lw=1.1, label="estimate")
    a.set_ylabel("cell temperature (°C)")
    a.legend(fontsize=8, ncol=3)
    a = ax[1]
    a.axhline(0.0, color="0.6", lw=0.6)
    truth = table["temp_true_c"]
    a.plot(t, table["temp_open_loop_c"] - truth, "C1", lw=0.9, ls="--", label="open loop")
    a.plot(t, est - truth, "C0", lw=0.9, label="estimate")
    a.set_ylabel("error (K)")
    a.legend(fontsize=8)
    a = ax[2]
    a.plot(t, table["r_scale_est"], "C3", lw=1, label="resistance factor")
    cs = table["cooling_scale_est"]
    if np.nanmax(np.abs(cs - 1.0)) > 1e-9:
        a.plot(t, cs, "C4", lw=1, label="cooling factor")
    a.set_ylabel("learned factor")
    a.set_xlabel("time (min)")
    a.legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
