"""A charge the vehicle's schedule announces, and where it falls in a forecast's horizon.

A city bus charges at known termini on a known timetable; its route computer or the depot
knows a charge is coming minutes before the current flows. No forecast made from the
history alone can see it (the heat-average scenario holds the present mode's heat), so a
`ChargePlan` brings it in: the heat-form forecast heats at the planned charge's rate over
the seconds of the horizon it covers (`Forecaster.forecast(plan=...)`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


class ChargePlanError(ValueError):
    """A charge plan whose numbers cannot be a charge."""


@dataclass(frozen=True)
class ChargePlan:
    """A charge starting `start_in_s` after now (negative: started that long ago), lasting
    `duration_s`, at the pack current `current_a` (DESIGN's sign: discharge +, so a charge
    is negative)."""

    start_in_s: float
    duration_s: float
    current_a: float

    def __post_init__(self) -> None:
        for name in ("start_in_s", "duration_s", "current_a"):
            if not math.isfinite(getattr(self, name)):
                raise ChargePlanError(f"charge plan {name}={getattr(self, name)!r}: not a number")
        if self.duration_s <= 0.0:
            raise ChargePlanError(f"charge plan duration_s={self.duration_s!r}: must be > 0")
        if self.current_a >= 0.0:
            raise ChargePlanError(
                f"charge plan current_a={self.current_a!r}: a charge is negative (discharge +)"
            )

    @property
    def end_in_s(self) -> float:
        return self.start_in_s + self.duration_s

    def steps(self, horizon_s: int) -> NDArray[np.bool_]:
        """Which of the horizon's steps (step k ends k + 1 s after now) lie in the charge."""
        end_of_step = np.arange(1, horizon_s + 1, dtype=float)
        return (end_of_step > self.start_in_s) & (end_of_step - 1.0 < self.end_in_s)


@dataclass(frozen=True)
class ChargeWindow:
    """A charge on a timetable: from `start_s` to `end_s` (the drive's clock) at the pack
    current `current_a` (negative)."""

    start_s: float
    end_s: float
    current_a: float

    def plan_at(self, time_s: float, notice_s: float) -> ChargePlan | None:
        """The plan a vehicle knows at `time_s` if the timetable announces this charge
        `notice_s` before it starts (None before then, and once it has ended)."""
        if time_s < self.start_s - notice_s or time_s >= self.end_s:
            return None
        return ChargePlan(self.start_s - time_s, self.end_s - self.start_s, self.current_a)


def charge_windows(
    time_s: NDArray[np.float64],
    speed_kmh: NDArray[np.float64],
    current_a: NDArray[np.float64],
    min_duration_s: float = 60.0,
    standstill_kmh: float = 1.0,
) -> list[ChargeWindow]:
    """The charges of a drive log, as its timetable would list them: runs of standing
    still (below `standstill_kmh`) with a charging (negative) current lasting at least
    `min_duration_s`, each at its mean current."""
    t = np.asarray(time_s, dtype=float)
    on = (np.asarray(speed_kmh, dtype=float) < standstill_kmh) & (np.asarray(current_a) < 0.0)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
    windows = []
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # samples a .. b-1 charge
        end = t[b] if b < len(t) else t[-1] + (t[-1] - t[-2] if len(t) > 1 else 1.0)
        if end - t[a] >= min_duration_s:
            windows.append(ChargeWindow(float(t[a]), float(end), float(np.mean(current_a[a:b]))))
    return windows
