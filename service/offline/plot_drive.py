"""drive.png: speed, acceleration (aggressive samples marked), pack current, temperature."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

AGGRESSIVE_MPS2 = 1.0  # paper Table 3: |a| >= 1 m/s2 is aggressive for a bus
_DISTRICT_COLOURS = {"A": "#e8f4e8", "B": "#fff4e0", "C": "#fde8e8"}


def _spans(labels: NDArray[np.str_]) -> list[tuple[str, int, int]]:
    """Runs of equal labels as (label, first, last index)."""
    out: list[tuple[str, int, int]] = []
    start = 0
    for i in range(1, len(labels) + 1):
        if i == len(labels) or labels[i] != labels[start]:
            out.append((str(labels[start]), start, i - 1))
            start = i
    return out


def plot_drive(
    table: Mapping[str, NDArray[np.float64]],
    out_path: str | Path,
    title: str,
    districts: NDArray[np.str_] | None = None,
    charging: NDArray[np.bool_] | None = None,
) -> None:
    """Four stacked panels against time; districts shaded, charging highlighted."""
    t_min = table["time_s"] / 60.0
    fig, axes = plt.subplots(4, 1, figsize=(11, 9), sharex=True, constrained_layout=True)
    ax_v, ax_a, ax_i, ax_t = axes
    if districts is not None and districts.size and districts[0]:
        for name, i0, i1 in _spans(districts):
            for ax in axes:
                ax.axvspan(t_min[i0], t_min[i1], color=_DISTRICT_COLOURS.get(name, "#f0f0f0"), lw=0)
            ax_v.text(0.5 * (t_min[i0] + t_min[i1]), 1.0, f"district {name}", ha="center", va="bottom",
                      transform=ax_v.get_xaxis_transform(), fontsize=9)  # fmt: skip

    ax_v.plot(t_min, table["speed_kmh"], color="tab:blue", lw=1)
    ax_v.set_ylabel("speed (km/h)")

    a = table["accel_mps2"]
    hard = np.abs(a) >= AGGRESSIVE_MPS2
    ax_a.plot(t_min, a, color="0.4", lw=0.7, label="acceleration")
    ax_a.scatter(t_min[hard], a[hard], s=9, color="tab:red", zorder=3,
                 label=f"aggressive, |a| >= {AGGRESSIVE_MPS2:g} m/s² ({hard.mean():.1%} of samples)")  # fmt: skip
    for y in (AGGRESSIVE_MPS2, -AGGRESSIVE_MPS2):
        ax_a.axhline(y, color="tab:red", lw=0.6, ls="--")
    ax_a.set_ylabel("acceleration (m/s²)")
    ax_a.legend(loc="upper right", fontsize=8)

    ax_i.plot(
        t_min, table["current_a"], color="tab:purple", lw=0.8, label="pack current (discharge +)"
    )
    if charging is not None and charging.any():
        ax_i.fill_between(t_min, 0, table["current_a"], where=charging, color="tab:green", alpha=0.4,
                          label="opportunity charging")  # fmt: skip
    ax_i.axhline(0, color="k", lw=0.5)
    ax_i.set_ylabel("pack current (A)")
    ax_i.legend(loc="upper right", fontsize=8)

    ax_t.plot(t_min, table["temp_c"], color="tab:orange", lw=1.2, label="cell temperature (TECM)")
    ax_t.plot(t_min, table["ambient_c"], color="0.5", lw=1, ls="--", label="ambient")
    ax_t.set_ylabel("temperature (°C)")
    ax_t.set_xlabel("time (min)")
    ax_t.legend(loc="upper left", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.set_xlim(t_min[0], t_min[-1])
    fig.suptitle(title)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
