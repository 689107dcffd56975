"""HPPC segmentation: constant-current runs of a log, grouped into SOC levels.

Consecutive samples with the same current (within a tolerance) form a run; |I| below 1 %
of the largest current is a rest, an active run up to `pulse_max_s` long a pulse, a
longer one a load (the SOC step between levels). A level is the rest before a group of
pulses (the relaxation after the previous SOC step) plus those pulses, each with the rest
after it; it also knows the load its relaxation follows and where the slow RC branch was
last at rest before that load, which is the history the level fit simulates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

REST_FRACTION = 0.01  # |I| below this fraction of the largest |I| is a rest


class IdentificationError(ValueError):
    """HPPC data cannot be identified; the message names the column/row where it can."""


@dataclass(frozen=True)
class Run:
    """Samples [start, stop) at one constant current."""

    kind: str  # "rest", "pulse", "load"
    start: int
    stop: int
    current_a: float
    duration_s: float


@dataclass(frozen=True)
class Level:
    """One SOC level: the rest before its pulses (if any), the load (SOC step) that rest
    relaxes from (if any), and (pulse, rest after) pairs."""

    relax: Run | None
    pulses: tuple[tuple[Run, Run], ...]
    load: Run | None = None
    history_start: int = 0  # where the slow branch was last at rest before `load`

    @property
    def start(self) -> int:
        return self.relax.start if self.relax else self.pulses[0][0].start

    def history_samples(self) -> NDArray[np.int64]:
        """Samples from the one before `history_start` to the relaxation's first: their
        steps carry the slow branch from rest into the relaxation (needs `relax`)."""
        assert self.relax is not None
        return np.arange(max(self.history_start - 1, 0), self.relax.start + 1)

    @property
    def stop(self) -> int:
        return self.pulses[-1][1].stop


def segment_runs(
    time_s: NDArray[np.float64], current_a: NDArray[np.float64], pulse_max_s: float = 120.0
) -> list[Run]:
    """Split the log into constant-current runs and classify them."""
    i = np.asarray(current_a, dtype=float)
    t = np.asarray(time_s, dtype=float)
    i_max = float(np.max(np.abs(i))) if len(i) else 0.0
    if i_max == 0.0:
        raise IdentificationError("column current_a: no pulses (current is zero throughout)")
    tol = REST_FRACTION * i_max
    starts = [0]
    ref = i[0]
    for n in range(1, len(i)):
        if abs(i[n] - ref) > tol:
            starts.append(n)
            ref = i[n]
    bounds = [*starts, len(i)]
    runs = []
    for k in range(len(starts)):
        a, b = bounds[k], bounds[k + 1]
        end_t = t[b] if b < len(t) else t[b - 1]
        mean_i = float(np.mean(i[a:b]))
        dur = float(end_t - t[a])
        if abs(mean_i) <= tol:
            kind = "rest"
        elif dur <= pulse_max_s:
            kind = "pulse"
        else:
            kind = "load"
        runs.append(Run(kind, a, b, mean_i, dur))
    return runs


def find_levels(
    runs: list[Run], row_of: Callable[[int], int] = lambda n: n + 2
) -> tuple[list[Level], list[str]]:
    """Group runs into levels; pulses without a rest after them are listed as skipped
    (`row_of`: the data row of a sample, for the message)."""
    levels: list[Level] = []
    skipped: list[str] = []
    relax: Run | None = None
    load: Run | None = None  # the load the current `relax` follows
    history = 0  # first sample since the slow branch was at rest (before that load)
    group: list[tuple[Run, Run]] = []
    for k, run in enumerate(runs):
        nxt = runs[k + 1] if k + 1 < len(runs) else None
        if run.kind == "pulse":
            if nxt is not None and nxt.kind == "rest":
                group.append((run, nxt))
            else:
                skipped.append(f"pulse at data row {row_of(run.start)} has no rest after it")
        elif run.kind == "rest":
            if group and group[-1][1] is run:
                continue
            if group:
                levels.append(Level(relax, tuple(group), load, history))
                group = []
            load = runs[k - 1] if k > 0 and runs[k - 1].kind == "load" else None
            relax = run
        else:  # load: its slow-branch history starts at the pulses before it, if any
            next_history = group[0][0].start if group else run.start
            if group:
                levels.append(Level(relax, tuple(group), load, history))
                group = []
            relax = load = None
            history = next_history
    if group:
        levels.append(Level(relax, tuple(group), load, history))
    return levels, skipped
