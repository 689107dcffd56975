"""Fit every SOC level of one HPPC log, in the order that gives each level its history.

1. Levels with a relaxation, the slow branch's history at their own R2 and tau2. A
   relaxation whose slow branch fits none of the pulses after it does not describe them
   (the end of charge of a physics LFP cell: its overvoltage at full charge is many times
   the discharge one), so that level is held like a flat rest (3.).
2. Again, with the history following the level above (`history_profile`).
3. Levels with a flat rest (the first one, in a log that opens with the rested full cell
   rather than the end of its charge) hold the slow branch of the nearest level with a
   relaxation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..protocols.hppc_log import HppcLog
from .level_fit import fit_level_robust, history_profile, relaxation_is_informative
from .level_types import FitSettings, HeldSlowBranch, LevelFit, LogArrays
from .segments import IdentificationError, Level, Run, find_levels, segment_runs
from .thinning import sample_period_s, thin_for_fit


@dataclass
class LogFits:
    """One log's levels and their fits (`log` is the log the fits saw: thinned if it was
    sampled faster than 1 Hz, `rows` its rows in the original, None for all)."""

    log: HppcLog
    temp_c: float  # grid temperature (the log's ambient)
    levels: list[Level]
    fits: list[LevelFit]
    loads: list[Run]
    skipped: list[str]
    runs: list[Run] = field(default_factory=list)
    rows: NDArray[np.int64] | None = None
    samples: int = 0  # in the original log
    sample_s: float = 0.0  # the original log's sampling period

    def data_row(self, index: int) -> int:
        """The CSV row (header = 1) of sample `index` of `log`."""
        return int(index if self.rows is None else self.rows[index]) + 2


def check_finite(log: HppcLog) -> None:
    """A NaN or infinite value is an `IdentificationError` naming row and column."""
    bad = log.first_non_finite()
    if bad is not None:
        raise IdentificationError(f"{log.name}: row {bad[0]}, column {bad[1]}: not finite")


def fit_log(log: HppcLog, settings: FitSettings) -> LogFits:
    """Segment the log and fit its levels (module docstring); errors name the log."""
    check_finite(log)
    samples, sample_s = len(log.time_s), sample_period_s(log.time_s)
    try:
        log, rows = thin_for_fit(log, settings.pulse_max_s)
        runs = segment_runs(log.time_s, log.current_a, settings.pulse_max_s)
    except IdentificationError as exc:
        raise IdentificationError(f"{log.name}: {exc}") from None
    if not any(r.kind == "rest" for r in runs):
        raise IdentificationError(
            f"{log.name}: column current_a: no rests (|current| never falls to zero)"
        )
    row_of = (lambda n: n + 2) if rows is None else (lambda n: int(rows[n]) + 2)
    levels, skipped = find_levels(runs, row_of)
    if not levels:
        raise IdentificationError(
            f"{log.name}: column current_a: no pulses (no current step of at most "
            f"{settings.pulse_max_s:g} s followed by a rest)"
        )
    arrays = LogArrays(log.time_s, log.current_a, log.voltage_v, log.soc_pct / 100.0, log.temp_c)
    informative = [relaxation_is_informative(log.voltage_v, lv) for lv in levels]
    if not any(informative):
        raise IdentificationError(
            f"{log.name}: column voltage_v: no rest before a pulse group shows a relaxation "
            "(tau2 cannot be identified)"
        )
    fits: dict[int, LevelFit] = {}
    why_held: dict[int, str] = {}
    for k, lv in enumerate(levels):  # 1.
        if informative[k]:
            fit = fit_level_robust(arrays, lv, settings)
            if all(p.problems for p in fit.pulses):
                why_held[k] = "the relaxation before the pulses fits none of them"
            else:
                fits[k] = fit
        else:
            why_held[k] = "flat rest before the pulses"
    if not fits:
        raise IdentificationError(
            f"{log.name}: column voltage_v: no relaxation before a pulse group describes "
            "its pulses (tau2 cannot be identified)"
        )
    for k, lv in enumerate(levels):  # 2.
        before = fits.get(k - 1)
        profile = history_profile(arrays.soc, lv, before) if k in fits and before else None
        if profile is not None:
            fits[k] = fit_level_robust(arrays, lv, settings, slow_profile=profile)
    fitted = sorted(fits)
    for k, lv in enumerate(levels):  # 3.
        if k in why_held:
            nf = fits[min(fitted, key=lambda j: abs(j - k))]
            held = HeldSlowBranch(
                tau2_s=nf.tau2_rest_s,
                c2_f=nf.tau2_rest_s / nf.r2_rest_ohm,
                tau_split_s=nf.tau_split_s,
            )
            fits[k] = fit_level_robust(arrays, lv, settings, held=held, tie_history=False)
            fits[k].problems.append(
                f"{why_held[k]}: tau2 and R2 taken from the level at SOC {nf.soc0:.3f}"
            )
    ambient = round(float(np.median(log.ambient_c)), 1)
    loads = [r for r in runs if r.kind == "load"]
    return LogFits(log, ambient, levels, [fits[k] for k in range(len(levels))], loads, skipped,
                   runs, rows, samples, sample_s)  # fmt: skip
