"""What protocol an HPPC log follows, detected from the log itself, and the samples the fits use.

`identify` takes logs from any lab: other pulse currents and durations, rests, SOC steps,
logging rates, with or without the logged end of a charge. Nothing is configured; what
the segmentation found is reported (`detect_protocol`), so a reader sees which protocol
the parameters came from.

A log sampled faster than once a second is thinned for the fits (`thin_for_fit`): every
sample at least `THIN_PERIOD_S` after the last one kept, and the first and last sample of
every constant-current run (the current steps, from which R0 comes). Over a constant
current the TECM's exact step formulas give the same state whatever the sampling, so the
thinned scan is the same model; the fits see what a 1 Hz logger with sharp edges records.
A 10 Hz log identified without thinning took ten times as long for no measurable gain.
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..protocols.hppc_log import HppcLog
from .segments import segment_runs

if TYPE_CHECKING:
    from .log_fit import LogFits

THIN_PERIOD_S = 1.0


def sample_period_s(time_s: NDArray[np.float64]) -> float:
    """The logging period: the median spacing of samples (edge pairs 1 ms apart aside)."""
    dt = np.diff(time_s)
    dt = dt[dt > 0.01] if np.any(dt > 0.01) else dt
    return float(np.median(dt)) if dt.size else 0.0


def thin_for_fit(log: HppcLog, pulse_max_s: float) -> tuple[HppcLog, NDArray[np.int64] | None]:
    """The log the fits use, and the kept rows of the original (None: all of them)."""
    if sample_period_s(log.time_s) >= THIN_PERIOD_S * (1.0 - 1e-6):
        return log, None
    runs = segment_runs(log.time_s, log.current_a, pulse_max_s)
    edge = np.zeros(len(log.time_s), dtype=bool)
    for r in runs:
        edge[r.start] = edge[r.stop - 1] = True
    t = log.time_s
    keep = []
    last = -np.inf
    for k in range(len(t)):
        if edge[k] or t[k] - last >= THIN_PERIOD_S - 1e-6:
            keep.append(k)
            last = t[k]
    rows = np.asarray(keep, dtype=np.int64)
    thinned = HppcLog(
        log.name, *(getattr(log, c)[rows] for c in
                    ("time_s", "current_a", "voltage_v", "temp_c", "ambient_c", "soc_pct"))
    )  # fmt: skip
    return thinned, rows


def detect_protocol(fits: LogFits, capacity_ah: float) -> dict[str, Any]:
    """The protocol of one log as the segmentation saw it (for the report)."""
    log, levels = fits.log, fits.levels
    pulses = [p for lv in levels for p, _ in lv.pulses]
    rests_after = [r for lv in levels for _, r in lv.pulses]
    relax = [lv.relax for lv in levels if lv.relax is not None]
    level_soc = [float(log.soc_pct[lv.pulses[0][0].start - 1]) / 100.0 for lv in levels]

    def rates(currents: list[float]) -> list[float]:
        return sorted({round(abs(c) / capacity_ah, 3) for c in currents})

    def median(xs: list[float]) -> float | None:
        return float(np.median(xs)) if xs else None

    first = levels[0] if levels else None
    if first is not None and first.load is not None and first.load.current_a < 0:
        start = "the logged end of a charge, then a relaxation"
    elif first is not None and first.relax is not None:
        start = "a rested cell (no logged charge before the first pulses)"
    else:
        start = "the first pulse"
    steps = [a - b for a, b in itertools.pairwise(level_soc)]
    return {
        "sample_s": fits.sample_s,
        "samples": fits.samples,
        "samples_fitted": len(log.time_s),
        "thinned": None
        if fits.rows is None
        else f"fitted on one sample every {THIN_PERIOD_S:g} s and both ends of every "
        "constant-current run",
        "starts_with": start,
        "levels": len(levels),
        "level_soc": [round(s, 4) for s in level_soc],
        "soc_step": median(steps),
        "discharge_pulse_c_rates": rates([p.current_a for p in pulses if p.current_a > 0]),
        "charge_pulse_c_rates": rates([p.current_a for p in pulses if p.current_a < 0]),
        "pulse_s": median([p.duration_s for p in pulses]),
        "pulse_rest_s": median([r.duration_s for r in rests_after]),
        "relaxation_s": median([r.duration_s for r in relax[1:]] or [r.duration_s for r in relax]),
        "soc_step_c_rates": rates([r.current_a for r in fits.loads if r.current_a > 0]),
    }
