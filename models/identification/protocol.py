"""What protocol an HPPC log follows, detected from the log itself, and the samples the fits use.

`identify` takes logs from any lab: other pulse currents and durations, rests, SOC steps,
logging rates, with or without the logged end of a charge. Nothing is configured; what
the segmentation found is reported (`detect_protocol`), so a reader sees which protocol
the parameters came from (and whether the log was thinned for the fits: `thinning`).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from .log_fit import LogFits
from .thinning import THIN_PERIOD_S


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
