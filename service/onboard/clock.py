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
import time
from collections.abc import Callable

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


class SteadyTime:
    """A live bus's timestamps on one timeline that the wall clock's steps do not move.

    Frames are stamped on the wall clock (the kernel's receive time). When the wall clock
    steps (by more than `STEP_S` against the monotonic clock), frames stamped after the step
    are moved back onto the timeline the service started on, by the sum of the steps so far;
    a frame still stamped before the step (in a queue when it happened) is told apart by
    how far its stamp is from the wall clock now. So the sampler's windows and the decoder's
    order of frames go on as if nothing happened, and `to_wall` turns a window's time back
    into the wall clock's for the payloads (whose stamps then step, flagged by StampWatch).
    """

    def __init__(self, wall: Callable[[], float], mono: Callable[[], float] = time.monotonic):
        self.wall, self.mono = wall, mono
        self._offset = wall() - mono()  # wall minus monotonic, as of the last step
        self.shift = 0.0  # the wall clock's steps so far, s
        self._previous = 0.0  # the shift before the last step (for frames stamped before it)
        self.steps = 0

    def _check(self) -> None:
        offset = self.wall() - self.mono()
        step = offset - self._offset
        if abs(step) > STEP_S:
            self._previous, self.shift = self.shift, self.shift + step
            self.steps += 1
        self._offset = offset

    def frame(self, ts: float) -> float:
        """A frame's wall-clock stamp on the steady timeline."""
        self._check()
        if self.shift == self._previous:
            return ts - self.shift
        now = self.wall()
        before = abs(ts - (now - (self.shift - self._previous)))
        return ts - (self._previous if before < abs(ts - now) else self.shift)

    def now(self) -> float:
        """The wall clock now, on the steady timeline."""
        self._check()
        return self.wall() - self.shift

    def to_wall(self, t: float) -> float:
        """A steady-timeline time on the wall clock as it is now."""
        return t + self.shift
