"""Steps of the clock the payloads are stamped with, flagged rather than hidden.

Payloads carry the time of their tick on the frames' clock (the bus's timestamps live, a
log's own time in a replay). Ticks are one second apart, so consecutive stamps should
differ by the seconds ticked in between; when they do not by more than `STEP_S` the clock
itself stepped (an NTP or manual step of the wall clock, a log that jumps or goes back),
and the stamps of that tick's payloads carry `clock_step_s`, the step's size. The loop's
cadence does not depend on it: a live loop ticks on the monotonic clock.
"""

from __future__ import annotations

import math

STEP_S = 2.0  # more than a tick and the live loop's latency margin


class StampWatch:
    """Compares each published stamp with the previous one plus the seconds ticked since."""

    def __init__(self, last_stamp_s: float = math.nan) -> None:
        self.last_stamp_s = last_stamp_s
        self.steps = 0
        self.last_step_s: float | None = None
        self._ticked_s = 0.0

    def ticked(self, dt_s: float) -> None:
        """A tick of `dt_s` seconds ran (published or not)."""
        self._ticked_s += dt_s

    def check(self, stamp_s: float) -> float | None:
        """The step before this published stamp, if the clock stepped; else None."""
        expected = self.last_stamp_s + self._ticked_s
        self.last_stamp_s, self._ticked_s = stamp_s, 0.0
        if not math.isfinite(expected):
            return None
        step = stamp_s - expected
        if abs(step) <= STEP_S:
            return None
        self.steps += 1
        self.last_step_s = round(step, 3)
        return self.last_step_s

    def counters(self) -> dict[str, float | int | None]:
        return {"steps": self.steps, "last_step_s": self.last_step_s}
