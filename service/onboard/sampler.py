"""The 1 Hz sampler: decoded values in (any rate, any phase), one sample per second out.

Ticks are at `origin + k + phase_s` (k = 0, 1, ...), by default with the origin at the first
value's timestamp; tick k is labelled `origin + k` and summarises the values stamped in
(previous tick, tick]. `phase_s` (25 ms) keeps frames stamped exactly on the second (as
cyclic senders and log writers put them) inside their second even with a few ms of
jitter, so a replay read live over a bus samples like the log read from file.

Per input, a sample gives the value (the latest in the window, or its mean, per config),
its age (tick time minus the newest contributing timestamp), and a valid flag; for the
current also the RMS over the window, because the heat needs the mean of I^2, not the
square of the mean. A window with no new value holds the previous one while it is younger
than `stale_after_s`; after that the input is stale: value NaN, not valid, until a new value
arrives. A stretch where every input is stale is emitted once, not second by second, so a
gap in a log (or a garbage timestamp far ahead) cannot flood the output. When the
frames' clock steps back (the decoder's timeline reset), `shift` moves the windows with
it; `Sample.elapsed_s` counts on without a jump.

Closed samples are kept until `take()` hands them back, so whoever runs the loop ticks on
them in its own control flow (live and in replay alike). Not thread-safe: feed values,
advance time and take samples from one thread (or under one lock).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import can
import numpy as np
from numpy.typing import NDArray

from packtherm.drivers.can_decode import Decoder
from packtherm.drivers.signal_map import SignalSpec
from packtherm.models.vehicle_inputs import VEHICLE_INPUTS

PHASE_S = 0.025
CURRENT = "current_a"


@dataclass(frozen=True)
class Sample:
    """One 1 Hz sample; arrays are indexed like `Sampler.inputs`."""

    time_s: float  # label: origin + k, on the frames' clock
    elapsed_s: int  # k: whole seconds since the first window, continuous across clock steps
    value: NDArray[np.float64]  # NaN where not valid
    age_s: NDArray[np.float64]  # inf for an input never seen
    valid: NDArray[np.bool_]
    current_rms_a: float  # RMS of the current over the window (held like the value), or NaN


class Sampler:
    """Accumulates values per input and closes one window per second."""

    def __init__(
        self,
        signals: Mapping[str, SignalSpec],
        stale_after_s: float,
        inputs: tuple[str, ...] = VEHICLE_INPUTS,
        phase_s: float = PHASE_S,
        origin: float | None = None,
        origin_at: Callable[[float], float] | None = None,
    ) -> None:
        """`origin_at(t)`, if given, places the first window given the first time seen
        (the runner continues a resumed state's grid); by default that time itself."""
        self.inputs = inputs
        self.stale_after_s = float(stale_after_s)
        self._closed: list[Sample] = []
        self._phase = float(phase_s)
        n = len(inputs)
        self._mean = [
            signals[name].sample == "mean" if name in signals else False for name in inputs
        ]
        self._mapped = [name in signals for name in inputs]
        self._current = inputs.index(CURRENT) if CURRENT in signals else -1
        self._buf: list[list[float]] = [[] for _ in range(n)]
        self._last_t = [-math.inf] * n  # newest value's timestamp
        self._held = [math.nan] * n  # value of the last window that had data
        self._was_valid = [False] * n
        self._rms = math.nan
        self.stale_periods = dict.fromkeys(inputs, 0)
        self._origin = origin
        self._origin_at = origin_at
        self._k = 0
        self._end = -math.inf if origin is None else origin + self._phase

    def take(self) -> list[Sample]:
        """The samples closed since the last call, oldest first."""
        closed, self._closed = self._closed, []
        return closed

    def counters(self) -> dict[str, int]:
        """Health view: how often each input went stale."""
        return dict(self.stale_periods)

    def add(self, index: int, ts: float, value: float) -> None:
        """One used value (the decoder's sink). Timestamps must not go backwards."""
        if ts > self._end:
            self.advance(ts)
        self._buf[index].append(value)
        self._last_t[index] = ts

    def advance(self, t: float) -> None:
        """Close every window whose tick is before `t` (a value at `t` goes in the next one)."""
        if self._origin is None:
            self._origin = t if self._origin_at is None else self._origin_at(t)
            self._end = self._origin + self._phase
            if t <= self._end:
                return
        while t > self._end:
            any_valid = self._close()
            self._k += 1
            self._end = self._origin + self._k + self._phase
            if not any_valid and t > self._end:
                # everything stale: skip to the window holding t
                self._k = math.ceil(t - self._origin - self._phase)
                self._end = self._origin + self._k + self._phase

    def shift(self, old_s: float, new_s: float) -> None:
        """The frames' clock stepped from `old_s` to `new_s` (decoder's on_timeline_reset):
        move the windows and ages with it, so sampling goes on where it was."""
        delta = new_s - old_s
        if self._origin is not None:
            self._origin += delta
            self._end += delta
        self._last_t = [t + delta for t in self._last_t]

    def flush(self) -> None:
        """Close the open window (end of a log)."""
        if self._origin is not None and any(self._buf):
            self._close()
            self._k += 1
            self._end = self._origin + self._k + self._phase

    def _close(self) -> bool:
        # Python lists, one array each at the end: numpy item assignment costs ~100 ns
        tick = self._end
        held, last_t, was_valid = self._held, self._last_t, self._was_valid
        value: list[float] = []
        age: list[float] = []
        for i, buf in enumerate(self._buf):
            if buf:
                held[i] = sum(buf) / len(buf) if self._mean[i] else buf[-1]
                if i == self._current:
                    self._rms = math.sqrt(sum(x * x for x in buf) / len(buf))
                buf.clear()
            a = tick - last_t[i]
            ok = self._mapped[i] and a <= self.stale_after_s
            if not ok and was_valid[i]:
                self.stale_periods[self.inputs[i]] += 1
            was_valid[i] = ok
            age.append(a)
            value.append(held[i] if ok else math.nan)
        rms = self._rms if self._current >= 0 and was_valid[self._current] else math.nan
        arrays = np.array(value), np.array(age), np.array(was_valid)
        assert self._origin is not None  # set by the first advance(), before any window closes
        self._closed.append(Sample(self._origin + self._k, self._k, *arrays, rms))
        return any(was_valid)


def ingest(
    frames: Iterable[tuple[float, can.Message]], decoder: Decoder, sampler: Sampler
) -> list[Sample]:
    """Run a whole log through decoder and sampler: its samples, the last window closed."""
    decoder.run(frames)
    sampler.flush()
    return sampler.take()
