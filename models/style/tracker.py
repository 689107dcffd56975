"""Live driving-style signal for the 1 Hz loop: O(1) work and memory per tick.

Fed one acceleration sample per tick, the tracker keeps, for each trailing window
(default the last 60 s and 10 min), the share of aggressive samples (Table 3 bounds)
and the mean |a|, plus the current sample's label. It is the streaming form of
`packtherm.models.style.features.window_style`: at a uniform tick the two agree.

Windows count ticks: a window of W seconds holds the last round(W / tick_s) ticks. A tick
without a valid sample (NaN, e.g. a stale CAN signal) still takes its slot but counts
neither as aggressive nor in the mean, so the statistics are over the valid samples.

|a| is summed as an integer count of `resolution_mps2` (default 1 micro-m/s2), so the
running sums are exact: adding and removing samples for months does not drift.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from .features import AGGRESSIVE, BUS, StyleThresholds, style_of


@dataclass(frozen=True)
class WindowStyle:
    window_s: float
    samples: int  # valid samples in the window (fewer than the window while warming up)
    aggressive_share: float | None  # None while the window holds no valid sample
    mean_abs_accel_mps2: float | None


@dataclass(frozen=True)
class StyleState:
    label: str | None  # "aggressive" / "gentle" for the latest sample, None if it was invalid
    windows: tuple[WindowStyle, ...]


class StyleTracker:
    """Trailing-window style statistics, updated in O(number of windows) per tick."""

    def __init__(
        self,
        thresholds: StyleThresholds = BUS,
        tick_s: float = 1.0,
        windows_s: Sequence[float] = (60.0, 600.0),
        resolution_mps2: float = 1e-6,
    ) -> None:
        if not (math.isfinite(tick_s) and tick_s > 0):
            raise ValueError(f"tick must be > 0 s, got {tick_s!r}")
        if not (math.isfinite(resolution_mps2) and resolution_mps2 > 0):
            raise ValueError(f"resolution must be > 0 m/s2, got {resolution_mps2!r}")
        if not windows_s:
            raise ValueError("need at least one window")
        self.thresholds = thresholds
        self.tick_s = tick_s
        self.windows_s = tuple(float(w) for w in windows_s)
        self.resolution_mps2 = resolution_mps2
        self._ticks = []
        for w in self.windows_s:
            n = round(w / tick_s)
            if n < 1:
                raise ValueError(f"window {w!r} s is shorter than one tick ({tick_s!r} s)")
            self._ticks.append(n)
        size = max(self._ticks)
        # Ring buffers of the last `size` ticks; quantised |a| is -1 for an invalid tick.
        self._abs_q = [-1] * size
        self._aggressive = [False] * size
        self._count = 0
        self._sum_abs = [0] * len(self._ticks)
        self._n_aggressive = [0] * len(self._ticks)
        self._n_valid = [0] * len(self._ticks)
        self._label: str | None = None

    def update(self, accel_mps2: float) -> None:
        """Add one tick's acceleration (m/s2); NaN/inf marks the tick invalid."""
        size = len(self._abs_q)
        valid = math.isfinite(accel_mps2)
        self._label = style_of(accel_mps2, self.thresholds) if valid else None
        abs_q = round(abs(accel_mps2) / self.resolution_mps2) if valid else -1
        aggressive = self._label == AGGRESSIVE
        for k, n in enumerate(self._ticks):
            if self._count >= n:  # the tick n ticks ago leaves this window
                old = (self._count - n) % size
                if self._abs_q[old] >= 0:
                    self._sum_abs[k] -= self._abs_q[old]
                    self._n_valid[k] -= 1
                    self._n_aggressive[k] -= self._aggressive[old]
            if valid:
                self._sum_abs[k] += abs_q
                self._n_valid[k] += 1
                self._n_aggressive[k] += aggressive
        slot = self._count % size
        self._abs_q[slot] = abs_q
        self._aggressive[slot] = aggressive
        self._count += 1

    @property
    def label(self) -> str | None:
        return self._label

    def snapshot(self) -> StyleState:
        """The current statistics of every window."""
        windows = []
        for k, w in enumerate(self.windows_s):
            n = self._n_valid[k]
            windows.append(
                WindowStyle(
                    window_s=w,
                    samples=n,
                    aggressive_share=self._n_aggressive[k] / n if n else None,
                    mean_abs_accel_mps2=self._sum_abs[k] * self.resolution_mps2 / n if n else None,
                )
            )
        return StyleState(label=self._label, windows=tuple(windows))
