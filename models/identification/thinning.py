"""The samples the fits use: a log sampled faster than once a second is thinned.

Every sample at least `THIN_PERIOD_S` after the last one kept is kept, and the first and
last sample of every constant-current run (the current steps, from which R0 comes). Over
a constant current the TECM's exact step formulas give the same state whatever the
sampling, so the thinned scan is the same model; the fits see what a 1 Hz logger with
sharp edges records. A 10 Hz log identified without thinning took ten times as long for
no measurable gain.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..protocols.hppc_log import HppcLog
from .segments import segment_runs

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
