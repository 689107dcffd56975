"""cooling-<drive>.png: each controller's pack temperature (the limit drawn) and chiller power."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from packtherm.models.cooling.loop import Trace

_COLOURS = {"thermostat": "tab:red", "precool": "tab:blue", "oracle": "tab:green"}


def plot_cooling(
    traces: Mapping[str, Trace], limit_c: float, out_path: str | Path, title: str
) -> None:
    """Two panels against time: true temperature (and the limit), electric chiller power."""
    fig, (ax_t, ax_p) = plt.subplots(2, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    for name, tr in traces.items():
        colour = _COLOURS.get(name)
        t_min = tr.time_s / 60.0
        ax_t.plot(t_min, tr.temp_c, color=colour, lw=1.2, label=name)
        ax_p.plot(t_min, tr.electric_w / 1000.0, color=colour, lw=1.0, label=f"{name} electric")
        ax_p.plot(t_min, tr.delivered_w / 1000.0, color=colour, lw=0.8, ls=":",
                  label=f"{name} heat removed")  # fmt: skip
    ax_t.axhline(limit_c, color="k", ls="--", lw=1.0, label=f"limit {limit_c:g} °C")
    ax_t.set_ylabel("pack temperature, °C")
    ax_t.legend(loc="upper left", fontsize=8)
    ax_t.set_title(title)
    ax_t.grid(alpha=0.3)
    ax_p.set_ylabel("chiller, kW")
    ax_p.set_xlabel("time, min")
    ax_p.legend(loc="upper left", fontsize=7, ncol=3)
    ax_p.grid(alpha=0.3)
    fig.savefig(out_path, dpi=110)
    plt.close(fig)
